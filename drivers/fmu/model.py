"""``FmuModel``: one FMU instance on fmpy, with fast typed access and errors a user can act on.

It loads FMI 2.0 and FMI 3.0 FMUs, co-simulation (``FMU2Slave``/``FMU3Slave``, the FMU steps itself) or
model exchange (``FMU2Model``/``FMU3Model`` integrated by fmpy's ``ForwardEuler`` or ``CVodeSolver``)::

    m = FmuModel(fmu_path("dc_motor"), start_values={"R": 2.5})
    m.initialize(0.0)
    io_in, io_out = m.block(["V"]), m.block(["omega", "i"])     # cached value references and buffers
    io_in.set([12.0]); m.do_step(0.0, 1e-3); omega, i = io_out.get()
    m.close()

Every FMI call's status is checked: anything worse than a warning (discard, error, fatal), and any
failure to load or instantiate, raises :class:`FmuError` (a :class:`hil.node.NodeError`, so a run stops
with exit code 3) whose message names the FMU file, the FMI call, the simulated time, and the log lines
the FMU reported through its logger callback (errors arrive there even with ``fmi_logging`` off).

The hot path (:meth:`Block.set`, :meth:`Block.get`, :meth:`FmuModel.do_step`) calls the FMU's C functions
directly with preallocated ctypes arrays, so a step costs one foreign call per operation and no
per-call array construction (fmpy's ``setReal``/``getReal`` build two ctypes arrays per call).
"""

from __future__ import annotations

import itertools
import math
import os
import shutil
import tempfile
import weakref
import zipfile
from collections import deque
from ctypes import POINTER, byref, c_bool, c_char_p, c_double, c_float, c_int, c_int32, c_int64, c_uint, c_uint32, c_void_p
from typing import Any, Iterable, NamedTuple, Sequence

from hil.node import NodeError

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]

#: FMI type name -> kind of access ("real", "int", "bool", "str").
_KIND = {
    "Real": "real", "Float64": "real", "Float32": "f32",
    "Integer": "int", "Enumeration": "int", "Int8": "int", "UInt8": "int", "Int16": "int", "UInt16": "int",
    "Int32": "int", "UInt32": "int", "Int64": "int", "UInt64": "int",
    "Boolean": "bool", "String": "str",
}


_MODELS: "weakref.WeakValueDictionary[int, FmuModel]" = weakref.WeakValueDictionary()
_KEYS = itertools.count(1)
_LOGGER2: Any = None


def _fmi2_logger() -> Any:
    """The one FMI 2 logger of the process (see ``FmuModel._instantiate``); created on first use."""
    global _LOGGER2
    if _LOGGER2 is None:
        from fmpy import fmi2
        from fmpy.fmi1 import printLogMessage

        def dispatch(env, instance, status, category, message):
            model = _MODELS.get(env) if env else None
            if model is None:
                printLogMessage(env, instance, status, category, message)
            else:
                model._on_log(status, category, message)

        _LOGGER2 = fmi2.fmi2CallbackLoggerTYPE(dispatch)
    return _LOGGER2


class FmuError(NodeError):
    """An FMU failed: which file, which call, at what simulated time, and what the FMU logged."""

    def __init__(self, path: str, call: str, message: str, *, time: float | None = None,
                 status: int | None = None, log: Sequence[str] = ()):
        self.path, self.call, self.time, self.status, self.log = path, call, time, status, list(log)
        where = f" at t = {time:.9g} s" if time is not None else ""
        text = f"FMU {path}: {call} {message}{where}"
        if self.log:
            text += "\n  FMU log:\n" + "\n".join(f"    {line}" for line in self.log)
        super().__init__(text)


class Variable(NamedTuple):
    """A model variable as the model description declares it."""

    name: str
    type: str          # FMI type name: Real, Integer, Boolean, String, Enumeration / Float64, Int32, ...
    causality: str     # input, output, parameter, calculatedParameter, local, independent, ...
    variability: str   # constant, fixed, tunable, discrete, continuous
    unit: str
    start: Any
    description: str
    vr: int
    initial: str | None

    @property
    def kind(self) -> str:
        return _KIND.get(self.type, "real")

    @property
    def tunable(self) -> bool:
        return self.causality in ("parameter", "input") and self.variability == "tunable"


def read_variables(md: Any) -> dict[str, Variable]:
    """name -> :class:`Variable`, from an fmpy ``ModelDescription``."""
    out: dict[str, Variable] = {}
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None and getattr(v.declaredType, "unit", None) else "")
        out[v.name] = Variable(v.name, v.type, v.causality or "local", v.variability or "continuous", unit or "",
                               _parse_start(v.type, v.start), v.description or "", v.valueReference, v.initial)
    return out


def _parse_start(type_: str, start: Any) -> Any:
    if start is None or not isinstance(start, str):
        return start
    kind = _KIND.get(type_, "real")
    try:
        if kind == "real":
            return float(start)
        if kind == "int":
            return int(start)
        if kind == "bool":
            return start.strip().lower() in ("true", "1")
    except ValueError:
        return start
    return start


def load_model_description(path: str) -> Any:
    """fmpy's model description of ``path``; a missing or malformed file raises :class:`FmuError`."""
    from fmpy import read_model_description

    if not os.path.isfile(path):
        raise FmuError(path, "open", "failed: no such file")
    if not zipfile.is_zipfile(path):
        raise FmuError(path, "open", "failed: not an FMU (an FMU is a zip archive with a modelDescription.xml)")
    try:
        return read_model_description(path, validate=False)
    except Exception as exc:  # fmpy raises bare Exceptions, lxml errors, KeyErrors...
        raise FmuError(path, "read_model_description", f"failed: not a valid FMU ({exc})") from None


class Block:
    """A fixed list of variables of one FMU with their value references and buffers cached: the hot path.

    ``set(values)`` writes them in one FMI call per type; ``get()`` reads them into a list (all variables
    of a block are usually Real: then it is exactly one ``fmi2SetReal``/``fmi2GetReal`` call).
    """

    __slots__ = ("names", "_model", "_groups", "_single", "_n")

    def __init__(self, model: "FmuModel", names: Sequence[str]):
        self.names = tuple(names)
        self._model = model
        self._n = len(self.names)
        by_kind: dict[tuple[str, str], list[int]] = {}
        for i, name in enumerate(self.names):
            v = model.variable(name)
            tname = v.type if (model._fmi3 and v.kind == "int") else "Int32"
            by_kind.setdefault((v.kind, tname), []).append(i)
        # (kind, positions in the block, vr array, value buffer, n, FMI type name)
        self._groups = []
        for (kind, tname), pos in by_kind.items():
            vrs = (c_uint * len(pos))(*(model.variables[self.names[i]].vr for i in pos))
            buf = (model._ctype(kind, self.names[pos[0]]) * len(pos))()
            self._groups.append((kind, pos, vrs, buf, len(pos), tname))
        self._single = self._groups[0] if len(self._groups) == 1 and self._groups[0][0] == "real" else None

    def set(self, values: Sequence[Any]) -> None:
        m = self._model
        g = self._single
        if g is not None:
            buf = g[3]
            buf[:] = values
            st = m._set_real(m._c, g[2], g[4], buf, g[4]) if m._fmi3 else m._set_real(m._c, g[2], g[4], buf)
            if st > 1:
                m._fail(m._set_real_name, st)
            return
        for kind, pos, vrs, buf, n, tname in self._groups:
            if kind == "str":
                buf[:] = [None if values[i] is None else str(values[i]).encode() for i in pos]
            elif kind == "bool":
                buf[:] = [bool(values[i]) for i in pos]
            elif kind == "int":
                buf[:] = [int(values[i]) for i in pos]
            elif kind == "f32":
                buf[:] = [float(values[i]) for i in pos]
            else:
                buf[:] = [float(values[i]) for i in pos]
            m._call_set(kind, vrs, n, buf, tname)

    def get(self) -> list[Any]:
        m = self._model
        g = self._single
        if g is not None:
            buf = g[3]
            st = m._get_real(m._c, g[2], g[4], buf, g[4]) if m._fmi3 else m._get_real(m._c, g[2], g[4], buf)
            if st > 1:
                m._fail(m._get_real_name, st)
            return buf[:]
        out: list[Any] = [None] * self._n
        for kind, pos, vrs, buf, n, tname in self._groups:
            m._call_get(kind, vrs, n, buf, tname)
            vals = buf[:]
            for j, i in enumerate(pos):
                v = vals[j]
                out[i] = bool(v) if kind == "bool" else (v.decode() if kind == "str" and v is not None else v)
        return out


class _NoInput:
    """The ``input`` that fmpy's solvers call back: our inputs are held constant over a communication step."""

    def apply(self, *args: Any, **kwargs: Any) -> None:
        pass


class FmuModel:
    """One FMU instance. See the module docstring.

    Parameters: ``path`` of the ``.fmu``; ``instance_name``; ``start_values`` (name -> value) applied
    right after instantiation (parameters and inputs) and in initialization mode (the others), and again
    after :meth:`reset`; ``fmi_logging`` turns on the FMU's debug logging (all categories); ``kind``
    ``"cs"`` or ``"me"`` (default: co-simulation when the FMU has it); ``solver`` (``"cvode"`` or
    ``"euler"``) and ``solver_step`` (Euler step, default the communication step) for model exchange;
    ``tolerance`` for model exchange and ``setupExperiment``.
    """

    def __init__(self, path: str | os.PathLike, *, instance_name: str = "fmu",
                 start_values: dict[str, Any] | None = None, fmi_logging: bool = False,
                 kind: str | None = None, solver: str = "cvode", solver_step: float | None = None,
                 tolerance: float | None = None, log_lines: int = 50):
        self.path = str(path)
        self.instance_name = instance_name
        self.start_values = dict(start_values or {})
        self.fmi_logging = fmi_logging
        self.tolerance = tolerance
        self.time: float | None = None
        #: The FMU's log lines, "[STATUS] category: message", the most recent ``log_lines``.
        self.log: deque[str] = deque(maxlen=log_lines)
        self._unzipdir: str | None = None
        self._fmu: Any = None
        self._c: Any = None
        self._blocks: dict[tuple[str, ...], Block] = {}
        self._initialized = False
        self._closed = False

        self.md = md = load_model_description(self.path)
        self.fmi_version: str = md.fmiVersion
        self._fmi3 = md.fmiVersion.startswith("3")
        if not (md.fmiVersion == "2.0" or self._fmi3):
            raise FmuError(self.path, "open", f"failed: FMI {md.fmiVersion} is not supported (FMI 2.0 and 3.0 are)")
        self.kinds = [k for k, part in (("cs", md.coSimulation), ("me", md.modelExchange)) if part is not None]
        if kind is None:
            kind = self.kinds[0] if self.kinds else "cs"
        if kind not in self.kinds:
            raise FmuError(self.path, "open", f"failed: the FMU has no {kind.upper()} interface "
                                              f"(it has {', '.join(k.upper() for k in self.kinds) or 'none'})")
        self.kind = kind
        self.variables: dict[str, Variable] = read_variables(md)
        self.model_identifier = (md.coSimulation if kind == "cs" else md.modelExchange).modelIdentifier
        solver = solver.lower()
        if solver not in ("cvode", "euler"):
            raise FmuError(self.path, "open", f"failed: unknown solver {solver!r} (cvode or euler)")
        self.solver_name, self.solver_step = solver, solver_step
        for name in self.start_values:
            self.variable(name)
        self._load()
        self._apply_start(instantiated=True)

    # -- loading -------------------------------------------------------------------------------------
    def _load(self) -> None:
        from fmpy import extract

        try:
            self._unzipdir = extract(self.path, tempfile.mkdtemp(prefix="hil-fmu-"))
        except Exception as exc:
            raise FmuError(self.path, "extract", f"failed: {exc}") from None
        md = self.md
        kw = dict(guid=md.guid, unzipDirectory=self._unzipdir, modelIdentifier=self.model_identifier,
                  instanceName=self.instance_name)
        try:
            if self._fmi3:
                from fmpy import fmi3

                cls = fmi3.FMU3Slave if self.kind == "cs" else fmi3.FMU3Model
                self._fmu = cls(**kw)
            else:
                from fmpy import fmi2

                cls = fmi2.FMU2Slave if self.kind == "cs" else fmi2.FMU2Model
                self._fmu = cls(**kw)
        except Exception as exc:
            self._cleanup()
            raise FmuError(self.path, "load", f"failed: {exc}") from None
        self._instantiate()
        f = self._fmu._functions
        p = "fmi3" if self._fmi3 else "fmi2"
        self._set_real_name, self._get_real_name = (f"{p}SetFloat64", f"{p}GetFloat64") if self._fmi3 \
            else ("fmi2SetReal", "fmi2GetReal")
        self._set_real, self._get_real = f[self._set_real_name], f[self._get_real_name]
        if self.kind == "cs":
            self._do_step_fn = f[f"{p}DoStep"]
            if self._fmi3:
                self._ev, self._term, self._early, self._last = c_bool(), c_bool(), c_bool(), c_double()
                self._ev_p, self._term_p = byref(self._ev), byref(self._term)
                self._early_p, self._last_p = byref(self._early), byref(self._last)

    def _instantiate(self) -> None:
        fmu = self._fmu
        try:
            if self._fmi3:
                from fmpy import fmi3

                def log3(env, status, category, message):
                    self._on_log(status, category, message)

                self._log_cb = log3
                if self.kind == "cs":
                    fmu.instantiate(loggingOn=self.fmi_logging, logMessage=log3)
                else:
                    fmu.instantiate(loggingOn=self.fmi_logging, logMessage=log3)
                _ = fmi3
            else:
                from fmpy import calloc, free, fmi2
                from fmpy.logging import addLoggerProxy

                cb = fmi2.fmi2CallbackFunctions()
                cb.logger = _fmi2_logger()
                cb.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(calloc)
                cb.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(free)
                self._log_key = next(_KEYS)
                _MODELS[self._log_key] = self
                cb.componentEnvironment = self._log_key
                # fmpy's proxy formats the variadic message in C, then calls the logger it was given. It
                # keeps that logger in one process-wide slot, so every instance (and fmpy's own default
                # callbacks) must share one permanent logger: ``_fmi2_logger`` dispatches on the
                # componentEnvironment and prints, like fmpy, for instances that are not ours.
                addLoggerProxy(byref(cb))
                self._callbacks = cb
                fmu.instantiate(callbacks=cb, loggingOn=self.fmi_logging)
        except Exception as exc:
            self._cleanup()
            raise FmuError(self.path, "instantiate", f"failed: {exc}", log=self.log) from None
        self._c = fmu.component
        if self.fmi_logging:
            cats = [c[0] if isinstance(c, tuple) else str(c) for c in (self.md.logCategories or [])]
            if cats:
                self._check("setDebugLogging", lambda: fmu.setDebugLogging(True, cats))

    def _on_log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        label = _STATUS[status].upper() if 0 <= status < len(_STATUS) else str(status)
        cat = category.decode(errors="replace") if category else ""
        msg = message.decode(errors="replace") if message else ""
        self.log.append(f"[{label}] {cat}: {msg}" if cat else f"[{label}] {msg}")

    # -- errors --------------------------------------------------------------------------------------
    def _fail(self, call: str, status: int) -> None:
        label = _STATUS[status] if 0 <= status < len(_STATUS) else f"illegal status {status}"
        raise FmuError(self.path, call, f"returned {label}", time=self.time, status=status, log=self.log)

    def _check(self, call: str, fn: Any) -> Any:
        """Run one of fmpy's wrappers (which raise ``FMICallException``) and turn failures into FmuError."""
        from fmpy.fmi1 import FMICallException

        try:
            return fn()
        except FMICallException as exc:
            self._fail(exc.function, exc.status)
        except FmuError:
            raise
        except Exception as exc:
            raise FmuError(self.path, call, f"failed: {exc}", time=self.time, log=self.log) from None

    # -- variables -----------------------------------------------------------------------------------
    def variable(self, name: str) -> Variable:
        try:
            return self.variables[name]
        except KeyError:
            raise FmuError(self.path, "lookup", f"failed: no variable {name!r} "
                                                f"(it has {', '.join(self.variables)})") from None

    def names(self, causality: str) -> list[str]:
        """Variables of one causality, in model-description order (e.g. ``names("input")``)."""
        return [n for n, v in self.variables.items() if v.causality == causality]

    def _ctype(self, kind: str, name: str) -> Any:
        if kind == "real":
            return c_double
        if kind == "f32":
            return c_float
        if kind == "bool":
            return c_bool if self._fmi3 else c_int
        if kind == "str":
            return c_char_p
        if not self._fmi3:
            return c_int
        t = self.variables[name].type
        return {"Int64": c_int64, "UInt64": c_int64, "UInt32": c_uint32}.get(t, c_int32)

    def _fn(self, kind: str, op: str, type_name: str) -> tuple[str, Any]:
        if self._fmi3:
            t = {"real": "Float64", "f32": "Float32", "bool": "Boolean", "str": "String"}.get(kind, type_name)
            if kind == "int" and type_name == "Enumeration":
                t = "Int64"
            name = f"fmi3{op}{t}"
        else:
            name = "fmi2" + op + {"real": "Real", "int": "Integer", "bool": "Boolean", "str": "String"}[kind]
        return name, self._fmu._functions[name]

    def _call_set(self, kind: str, vrs: Any, n: int, buf: Any, type_name: str = "Int32") -> None:
        name, fn = self._fn(kind, "Set", type_name)
        st = fn(self._c, vrs, n, buf, n) if self._fmi3 else fn(self._c, vrs, n, buf)
        if st > 1:
            self._fail(name, st)

    def _call_get(self, kind: str, vrs: Any, n: int, buf: Any, type_name: str = "Int32") -> None:
        name, fn = self._fn(kind, "Get", type_name)
        st = fn(self._c, vrs, n, buf, n) if self._fmi3 else fn(self._c, vrs, n, buf)
        if st > 1:
            self._fail(name, st)

    def block(self, names: Iterable[str]) -> Block:
        """A cached :class:`Block` for these variables (the hot path)."""
        key = tuple(names)
        b = self._blocks.get(key)
        if b is None:
            b = self._blocks[key] = Block(self, key)
        return b

    def set(self, name: str, value: Any) -> None:
        self.block((name,)).set((value,))

    def get(self, name: str) -> Any:
        return self.block((name,)).get()[0]

    def set_many(self, names: Sequence[str], values: Sequence[Any]) -> None:
        self.block(names).set(values)

    def get_many(self, names: Sequence[str]) -> list[Any]:
        return self.block(names).get()

    def _apply_start(self, *, instantiated: bool) -> None:
        """Start values: parameters and inputs (and exact/approx ones) after instantiation, the rest in init mode."""
        for name, value in self.start_values.items():
            v = self.variables[name]
            early = v.causality in ("input", "parameter") or (v.variability != "constant" and v.initial in ("approx", "exact"))
            if early == instantiated:
                self.set(name, value)

    # -- lifecycle -----------------------------------------------------------------------------------
    def initialize(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        """Set up the experiment and leave initialization mode; outputs then hold their values at ``start_time``."""
        fmu = self._fmu
        self.time = float(start_time)
        if self._fmi3:
            self._check("fmi3EnterInitializationMode",
                        lambda: fmu.enterInitializationMode(tolerance=self.tolerance, startTime=self.time, stopTime=stop_time))
            self._apply_start(instantiated=False)
            self._check("fmi3ExitInitializationMode", fmu.exitInitializationMode)
            if self.kind == "me":
                self._me_event_iteration(first=True)
                self._check("fmi3EnterContinuousTimeMode", fmu.enterContinuousTimeMode)
        else:
            self._check("fmi2SetupExperiment",
                        lambda: fmu.setupExperiment(tolerance=self.tolerance, startTime=self.time, stopTime=stop_time))
            self._check("fmi2EnterInitializationMode", fmu.enterInitializationMode)
            self._apply_start(instantiated=False)
            self._check("fmi2ExitInitializationMode", fmu.exitInitializationMode)
            if self.kind == "me":
                self._me_event_iteration(first=True)
                self._check("fmi2EnterContinuousTimeMode", fmu.enterContinuousTimeMode)
        if self.kind == "me":
            self._me_setup()
        self._initialized = True

    def do_step(self, t: float, h: float) -> None:
        """Advance the FMU from communication point ``t`` by ``h`` (inputs held constant over the step)."""
        self.time = t
        if self.kind == "me":
            self._me_step(t, h)
            return
        if self._fmi3:
            st = self._do_step_fn(self._c, t, h, True, self._ev_p, self._term_p, self._early_p, self._last_p)
            if st > 1:
                self._fail("fmi3DoStep", st)
            if self._term.value:
                raise FmuError(self.path, "fmi3DoStep", "requested termination", time=t, log=self.log)
            if self._early.value:
                raise FmuError(self.path, "fmi3DoStep", f"returned early at t = {self._last.value:.9g} s "
                                                        "(early return is not supported)", time=t, log=self.log)
        else:
            st = self._do_step_fn(self._c, t, h, 1)
            if st > 1:
                self._fail("fmi2DoStep", st)
        self.time = t + h

    def reset(self) -> None:
        """Back to the instantiated state with the start values applied; call :meth:`initialize` again."""
        name = "fmi3Reset" if self._fmi3 else "fmi2Reset"
        self._check(name, self._fmu.reset)
        self._initialized = False
        self.time = None
        self._apply_start(instantiated=True)

    def get_state(self) -> Any:
        return self._check("getFMUState", self._fmu.getFMUState if self._fmi3 else self._fmu.getFMUstate)

    def set_state(self, state: Any) -> None:
        self._check("setFMUState", lambda: (self._fmu.setFMUState if self._fmi3 else self._fmu.setFMUstate)(state))

    def terminate(self) -> None:
        if self._initialized and self._fmu is not None:
            self._initialized = False
            self._check("terminate", self._fmu.terminate)

    def close(self) -> None:
        """Terminate (if initialized), free the instance, unload the library, delete the extracted files.

        Never raises (an error while terminating a failed instance is ignored)."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._initialized:
                self._initialized = False
                try:
                    self._fmu.terminate()
                except Exception:
                    pass
            self._solver = None
            if self._fmu is not None and self._c is not None:
                try:
                    self._fmu.freeInstance()
                except Exception:
                    pass
        finally:
            self._fmu = self._c = None
            self._cleanup()

    def _cleanup(self) -> None:
        if self._unzipdir is not None:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            self._unzipdir = None

    def __enter__(self) -> "FmuModel":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass

    # -- model exchange ------------------------------------------------------------------------------
    def _me_event_iteration(self, first: bool = False) -> None:
        fmu = self._fmu
        needed, terminate = True, False
        while needed and not terminate:
            if self._fmi3:
                r = self._check("fmi3UpdateDiscreteStates", fmu.updateDiscreteStates)
            else:
                r = self._check("fmi2NewDiscreteStates", fmu.newDiscreteStates)
            needed, terminate = r[0], r[1]
            self._next_event = r[5] if r[4] else math.inf
        if terminate:
            raise FmuError(self.path, "event update", "requested termination", time=self.time, log=self.log)

    def _me_setup(self) -> None:
        fmu, md = self._fmu, self.md
        args = dict(nx=md.numberOfContinuousStates, nz=md.numberOfEventIndicators,
                    get_x=fmu.getContinuousStates, set_x=fmu.setContinuousStates,
                    get_dx=fmu.getContinuousStateDerivatives if self._fmi3 else fmu.getDerivatives,
                    get_z=fmu.getEventIndicators, input=_NoInput())
        from fmpy.simulation import ForwardEuler

        if self.solver_name == "euler":
            self._solver = ForwardEuler(**args)
        else:
            from fmpy.sundials import CVodeSolver

            self._solver = CVodeSolver(get_nominals=fmu.getNominalsOfContinuousStates, set_time=fmu.setTime,
                                       startTime=self.time, relativeTolerance=self.tolerance or 1e-5, **args)
        self._need_completed = bool(md.modelExchange.needsCompletedIntegratorStep)

    def _me_step(self, t: float, h: float) -> None:
        fmu, solver = self._fmu, self._solver
        t_end = t + h
        # The inputs may have changed at t (a discontinuity of the right-hand side): restart the solver.
        self._check("reset solver", lambda: solver.reset(t))
        max_h = self.solver_step if (self.solver_name == "euler" and self.solver_step) else h
        eps = 1e-12 * max(1.0, abs(t_end))
        time = t
        while time < t_end - eps:
            t_next = min(t_end, time + max_h, self._next_event)
            if t_end - t_next < eps:
                t_next = t_end
            state_event, _, time = self._check("solver step", lambda: solver.step(time, t_next))
            self._check("setTime", lambda: fmu.setTime(time))
            self.time = time
            step_event = False
            if self._need_completed:
                step_event, terminate = self._check("completedIntegratorStep", fmu.completedIntegratorStep)
                if terminate:
                    raise FmuError(self.path, "completedIntegratorStep", "requested termination",
                                   time=time, log=self.log)
            time_event = abs(time - self._next_event) <= eps
            if state_event or step_event or time_event:
                self._check("enterEventMode", fmu.enterEventMode)
                self._me_event_iteration()
                self._check("enterContinuousTimeMode", fmu.enterContinuousTimeMode)
                self._check("reset solver", lambda: solver.reset(time))
        self.time = t_end
