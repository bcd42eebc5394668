"""Loading an FMU on fmpy: unpack it, check its library before it is loaded, open fmpy's wrapper, instantiate.

Each step that fails raises :class:`FmuError` naming the FMU and the cause (a corrupt archive, a library for
another machine, an instantiation that returned NULL), never a crash: the library is probed in a child
process first (``binary.load_problem``), since a truncated one can kill the process that loads it.
"""

from __future__ import annotations

import itertools
import os
import shutil
import tempfile
import weakref
from ctypes import byref
from typing import Any, Callable

from .description import binary_platforms, this_platform
from .errors import FmuError, zip_error

#: ``on_log(status, category, message)``, called with the FMU's log lines (bytes, as the C callback gets them).
OnLog = Callable[[int, "bytes | None", "bytes | None"], None]


#: What loading an FMU never reads (its C sources, its documentation): not unpacked (x3d: 5 of its 7 files).
_NOT_LOADED = ("sources/", "documentation/")


def _loaded(name: str) -> bool:
    return not name.startswith(_NOT_LOADED)


def extract(path: str) -> str:
    """The FMU unpacked into a new temporary folder (what loading it reads: its binaries, resources and model
    description); a damaged archive leaves no partly extracted folder."""
    from fmpy import extract as unzip

    folder = tempfile.mkdtemp(prefix="hil-fmu-")
    try:
        unzip(path, folder, include=_loaded)
    except Exception as exc:  # e.g. zipfile.BadZipFile "Bad CRC-32 for file ..."
        shutil.rmtree(folder, ignore_errors=True)
        raise FmuError(path, "extract", f"failed: {zip_error(exc)}") from None
    return folder


def _suffix() -> str:
    return {"nt": ".dll", "posix": ".so"}.get(os.name, ".so")


def _member(unzipdir: str, extracted: str) -> str:
    """The name inside the FMU of an extracted file (``binaries/linux64/m.so``)."""
    return os.path.relpath(extracted, unzipdir).replace(os.sep, "/")


def check_library(path: str, unzipdir: str, md: Any, model_identifier: str) -> None:
    """A library that would not load here (truncated, corrupt, another machine type) is an FmuError before
    anything loads it: it could kill the process."""
    lib = os.path.join(unzipdir, "binaries", this_platform(md), model_identifier + _suffix())
    if not os.path.isfile(lib):
        return  # (fmpy's load names the missing file: see load_error)
    from .binary import load_problem

    problem = load_problem(lib, name=f"{path}:{_member(unzipdir, lib)}")
    if problem is not None:
        raise FmuError(path, "load", f"failed: its binary {_member(unzipdir, lib)} does not load here: "
                                     f"{problem}; the FMU has: {', '.join(binary_platforms(path))}")


def open_fmu(path: str, md: Any, kind: str, unzipdir: str, model_identifier: str, instance_name: str) -> Any:
    """fmpy's wrapper of the interface ``kind`` (``cs``, ``me``, ``se``), its library loaded, not instantiated."""
    kw = dict(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=model_identifier, instanceName=instance_name)
    cwd = os.getcwd()
    try:
        if md.fmiVersion.startswith("3"):
            from fmpy import fmi3

            return {"cs": fmi3.FMU3Slave, "me": fmi3.FMU3Model, "se": fmi3.FMU3ScheduledExecution}[kind](**kw)
        from fmpy import fmi2

        return (fmi2.FMU2Slave if kind == "cs" else fmi2.FMU2Model)(**kw)
    except Exception as exc:
        raise load_error(path, md, model_identifier, unzipdir, exc) from None
    finally:
        os.chdir(cwd)  # fmpy enters the binaries folder to load the library and stays there when that fails


def load_error(path: str, md: Any, model_identifier: str, unzipdir: str | None, exc: Exception) -> FmuError:
    """Why the FMU's library did not load, naming the file and the platforms the FMU has."""
    platform = this_platform(md)
    has = binary_platforms(path)
    lib = f"binaries/{platform}/{model_identifier}{'.dll' if os.name == 'nt' else '.so'}"
    if platform not in has:
        why = f"it has no binary for this platform ({platform})"
    else:
        detail = str(exc)
        if unzipdir:  # name the file inside the FMU, not the extracted (soon deleted) copy
            detail = detail.replace(unzipdir + os.sep, f"{path}:").replace(unzipdir, path)
        why = f"its binary {lib} does not load here ({detail.strip()})"
    return FmuError(path, "load", f"failed: {why}; the FMU has: {', '.join(has) or 'no binaries'}")


# -- instantiation -------------------------------------------------------------------------------------------
def instantiate3(fmu: Any, kind: str, *, logging: bool, event_mode: bool, on_log: OnLog,
                 on_clock_update: Callable[[], None]) -> Any:
    """Instantiate an FMI 3.0 FMU; returns the log callback (which must stay alive as long as the instance)."""

    def log3(env, status, category, message):
        on_log(status, category, message)

    if kind == "cs":
        fmu.instantiate(loggingOn=logging, logMessage=log3, eventModeUsed=event_mode)
    elif kind == "se":
        _instantiate_se(fmu, log3, logging, on_clock_update)
    else:
        fmu.instantiate(loggingOn=logging, logMessage=log3)
    return log3


def _instantiate_se(fmu: Any, log3: Any, logging: bool, on_clock_update: Callable[[], None]) -> None:
    """fmpy's ``FMU3ScheduledExecution.instantiate`` with a clockUpdate callback that is heard (fmpy's
    is a no-op): the FMU calls it when an output clock ticks or a countdown interval is set."""
    from fmpy import fmi3

    def clock_update(env):
        on_clock_update()

    def noop(env):
        pass

    fmu.logMessage = fmi3.fmi3LogMessageCallback(log3)
    fmu.clockUpdate = fmi3.fmi3ClockUpdateCallback(clock_update)
    fmu.lockPreemption = fmi3.fmi3LockPreemptionCallback(noop)
    fmu.unlockPreemption = fmi3.fmi3UnlockPreemptionCallback(noop)
    resources = os.path.join(fmu.unzipDirectory, "resources") + os.path.sep
    fmu.component = fmu.fmi3InstantiateScheduledExecution(
        fmu.instanceName.encode(), fmu.guid.encode(), resources.encode(), fmi3.fmi3Boolean(False),
        fmi3.fmi3Boolean(logging), fmi3.fmi3InstanceEnvironment(), fmu.logMessage, fmu.clockUpdate,
        fmu.lockPreemption, fmu.unlockPreemption)
    if not fmu.component:
        raise RuntimeError("fmi3InstantiateScheduledExecution returned NULL")


class _Listener:
    """What the process-wide FMI 2 logger calls back: one per instance, found by its componentEnvironment.
    It holds its instance's ``on_log`` weakly: the instance holds it, and no cycle delays the instance's end."""

    __slots__ = ("_on_log", "__weakref__")

    def __init__(self, on_log: OnLog):
        self._on_log = weakref.WeakMethod(on_log) if hasattr(on_log, "__self__") else (lambda: on_log)

    def on_log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        fn = self._on_log()
        if fn is not None:
            fn(status, category, message)


_LISTENERS: "weakref.WeakValueDictionary[int, _Listener]" = weakref.WeakValueDictionary()
_KEYS = itertools.count(1)
_LOGGER2: Any = None


def _fmi2_logger() -> Any:
    """The one FMI 2 logger of the process (see :func:`instantiate2`); created on first use."""
    global _LOGGER2
    if _LOGGER2 is None:
        from fmpy import fmi2
        from fmpy.fmi1 import printLogMessage

        def dispatch(env, instance, status, category, message):
            listener = _LISTENERS.get(env) if env else None
            if listener is None:
                printLogMessage(env, instance, status, category, message)
            else:
                listener.on_log(status, category, message)

        _LOGGER2 = fmi2.fmi2CallbackLoggerTYPE(dispatch)
    return _LOGGER2


def instantiate2(fmu: Any, *, logging: bool, on_log: OnLog) -> tuple[Any, ...]:
    """Instantiate an FMI 2.0 FMU; returns what must stay alive as long as the instance (its callbacks).

    fmpy's proxy formats the variadic message in C, then calls the logger it was given. It keeps that
    logger in one process-wide slot, so every instance (and fmpy's own default callbacks) must share one
    permanent logger: ``_fmi2_logger`` dispatches on the componentEnvironment and prints, like fmpy, for
    instances that are not ours."""
    from fmpy import calloc, free, fmi2
    from fmpy.logging import addLoggerProxy

    cb = fmi2.fmi2CallbackFunctions()
    cb.logger = _fmi2_logger()
    cb.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(free)
    key, listener = next(_KEYS), _Listener(on_log)
    _LISTENERS[key] = listener
    cb.componentEnvironment = key
    addLoggerProxy(byref(cb))
    fmu.instantiate(callbacks=cb, loggingOn=logging)
    return cb, listener
