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
the FMU reported through its logger callback (errors arrive there even with ``fmi_logging`` off). A
library that does not load names the platforms the FMU has. An FMU's own request to end the simulation
raises :class:`FmuTerminated` instead: a normal end, not a fault.

Every FMI 3.0 type has its C buffer (Int8 ... UInt64; Enumeration through the Int64 API; Binary as bytes),
array variables take and give lists, and a value that does not fit its variable's type, range or size
raises :class:`FmuError` naming the variable. In model exchange :meth:`FmuModel.set_inputs` sets discrete
variables at an event, and the solver keeps its state across communication steps (see ``_me_step``).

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
import zlib
from collections import deque
from ctypes import (POINTER, byref, c_bool, c_char_p, c_double, c_float, c_int, c_int8, c_int16, c_int32, c_int64,
                    c_size_t, c_uint, c_uint8, c_uint16, c_uint32, c_uint64, c_void_p, cast, string_at)
from functools import partial
from typing import Any, Iterable, NamedTuple, Sequence

from hil.node import NodeError

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]

#: FMI type name -> kind of value ("real", "f32", "int", "bool", "str", "bin").
_KIND = {
    "Real": "real", "Float64": "real", "Float32": "f32",
    "Integer": "int", "Enumeration": "int", "Int8": "int", "UInt8": "int", "Int16": "int", "UInt16": "int",
    "Int32": "int", "UInt32": "int", "Int64": "int", "UInt64": "int",
    "Boolean": "bool", "String": "str", "Binary": "bin",
}

#: FMI 3.0 type -> (C type of one element, range of an integer type). Enumerations use the Int64 API.
_C3: dict[str, tuple[Any, tuple[int, int] | None]] = {
    "Float64": (c_double, None), "Float32": (c_float, None),
    "Int8": (c_int8, (-2**7, 2**7 - 1)), "UInt8": (c_uint8, (0, 2**8 - 1)),
    "Int16": (c_int16, (-2**15, 2**15 - 1)), "UInt16": (c_uint16, (0, 2**16 - 1)),
    "Int32": (c_int32, (-2**31, 2**31 - 1)), "UInt32": (c_uint32, (0, 2**32 - 1)),
    "Int64": (c_int64, (-2**63, 2**63 - 1)), "UInt64": (c_uint64, (0, 2**64 - 1)),
    "Boolean": (c_bool, None), "String": (c_char_p, None), "Binary": (POINTER(c_uint8), None),
}
#: FMI 2.0 type -> (C type, range); Enumerations use the Integer API.
_C2: dict[str, tuple[Any, tuple[int, int] | None]] = {
    "Real": (c_double, None), "Integer": (c_int, (-2**31, 2**31 - 1)), "Boolean": (c_int, None),
    "String": (c_char_p, None),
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
        if self.log:  # one line, as every run-time error is printed (a newline would show as an escape)
            text += "; FMU log: " + " | ".join(" ".join(line.split()) for line in self.log)
        super().__init__(text)


class FmuTerminated(Exception):
    """The FMU asked to end the simulation (``terminateSimulation``, or fmi2DoStep's discard with the
    ``fmi2Terminated`` status): a normal end of the model's simulation, not a fault."""

    def __init__(self, path: str, time: float):
        self.path, self.time = path, time
        super().__init__(f"FMU {path} requested the end of the simulation at t = {time:.9g} s")


class Variable(NamedTuple):
    """A model variable as the model description declares it."""

    name: str
    type: str          # FMI type name: Real, Integer, Boolean, String, Enumeration / Float64, Int32, ...
    causality: str     # input, output, parameter, calculatedParameter, local, independent, ...
    variability: str   # constant, fixed, tunable, discrete, continuous
    unit: str
    start: Any         # a list for an array variable, bytes for a Binary
    description: str
    vr: int
    initial: str | None
    size: int = 1      # number of elements: 1 for a scalar, the product of the dimensions for an array
    dims: tuple[str, ...] = ()  # an array's dimensions as declared: "3", or "n = 3" (a structural parameter)

    @property
    def kind(self) -> str:
        return _KIND.get(self.type, "real")

    @property
    def is_array(self) -> bool:
        return self.size != 1

    @property
    def discrete(self) -> bool:
        """Changes only at events: FMI forbids setting it in continuous-time mode (model exchange)."""
        return self.variability != "continuous" or self.kind not in ("real", "f32")

    @property
    def tunable(self) -> bool:
        return self.causality in ("parameter", "input") and self.variability == "tunable"

    @property
    def settable_in_run(self) -> bool:
        """An input (of any variability) or a tunable parameter: may change while the model runs."""
        return self.causality == "input" or self.tunable


def read_variables(md: Any) -> dict[str, Variable]:
    """name -> :class:`Variable`, from an fmpy ``ModelDescription``."""
    out: dict[str, Variable] = {}
    by_vr = {v.valueReference: v for v in md.modelVariables}
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None and getattr(v.declaredType, "unit", None) else "")
        size = 1
        shape: list[str] = []
        for d in getattr(v, "dimensions", None) or ():
            if d.start is not None:
                size *= int(d.start)
                shape.append(str(int(d.start)))
            else:  # sized by a structural parameter
                n = int(_parse_start("Int64", by_vr[d.valueReference].start))
                size *= n
                shape.append(f"{by_vr[d.valueReference].name} = {n}")
        dims = bool(getattr(v, "dimensions", None))
        out[v.name] = Variable(v.name, v.type, v.causality or "local", v.variability or "continuous", unit or "",
                               _parse_start(v.type, v.start, array=dims), v.description or "", v.valueReference,
                               v.initial, size, tuple(shape))
    return out


def _parse_start(type_: str, start: Any, array: bool = False) -> Any:
    if start is None or not isinstance(start, str):
        return start
    kind = _KIND.get(type_, "real")
    if array and kind not in ("str", "bin"):
        return [_parse_start(type_, s) for s in start.split()]
    try:
        if kind in ("real", "f32"):
            return float(start)
        if kind == "int":
            return int(start)
        if kind == "bool":
            return start.strip().lower() in ("true", "1")
        if kind == "bin":
            return bytes.fromhex(start)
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


def interfaces(md: Any) -> list[str]:
    """The interfaces an FMU offers: ``cs``, ``me``, ``se`` (FMI 3.0 scheduled execution)."""
    return [k for k, part in (("cs", md.coSimulation), ("me", md.modelExchange),
                              ("se", getattr(md, "scheduledExecution", None))) if part is not None]


_INTERFACE_NAMES = {"cs": "co-simulation (cs)", "me": "model exchange (me)", "se": "scheduled execution"}


def binary_platforms(path: str) -> list[str]:
    """The platforms an FMU carries a binary for (``binaries/<platform>/``), and ``sources`` if it has them."""
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
    found = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2
                    and not n.endswith("/")})
    if any(n.startswith("sources/") and not n.endswith("/") for n in names):
        found.append("sources")
    return found


def this_platform(md: Any) -> str:
    """The platform folder an FMU needs for this machine (``linux64``; FMI 3.0: ``x86_64-linux``)."""
    import fmpy

    return fmpy.platform_tuple if md.fmiVersion.startswith("3") else fmpy.platform


def _to_int(x: Any, bounds: tuple[int, int] | None) -> int:
    if isinstance(x, bool) or isinstance(x, int):
        i = int(x)
    elif isinstance(x, float) and x.is_integer():
        i = int(x)
    else:
        raise ValueError(f"{x!r} is not an integer")
    if bounds is not None and not bounds[0] <= i <= bounds[1]:
        raise ValueError(f"{x!r} is out of range ({bounds[0]} to {bounds[1]})")
    return i


def _binary(x: Any) -> bytes:
    if isinstance(x, (bytes, bytearray)):
        return bytes(x)
    if isinstance(x, str):
        return bytes.fromhex(x)  # as in a model description
    raise ValueError(f"{x!r} is not bytes or a hex string")


def value_problem(v: Variable, value: Any) -> str | None:
    """Why ``value`` cannot be the start value of ``v`` (None when it can): its type, size and range."""
    kind = v.kind
    items = value if isinstance(value, list) else [value]
    if v.is_array != isinstance(value, list) and kind not in ("str", "bin"):
        return (f"{v.name} is an array of {v.size}: give a list" if v.is_array
                else f"{v.name} is a scalar {v.type}, got a list")
    if v.is_array and len(items) != v.size:
        return f"{v.name} has {v.size} elements, got {len(items)}"
    for x in items:
        if kind in ("real", "f32") and (isinstance(x, bool) or not isinstance(x, (int, float))):
            return f"{v.type} takes a number, got {x!r}"
        if kind == "int":
            bounds = (_C3.get(v.type) or _C2.get(v.type) or (None, None))[1]
            try:
                _to_int(x, bounds)
            except ValueError as exc:
                return f"{v.type} takes an integer: {exc}"
        if kind == "bool" and not isinstance(x, bool):
            return f"Boolean takes true or false, got {x!r}"
        if kind == "str" and not isinstance(x, str):
            return f"String takes a string, got {x!r}"
        if kind == "bin":
            try:
                bytes.fromhex(x) if isinstance(x, str) else None
            except ValueError:
                return f"Binary takes a hex string (like 'ff00'), got {x!r}"
            if not isinstance(x, str):
                return f"Binary takes a hex string (like 'ff00'), got {x!r}"
    return None


class Block:
    """A fixed list of variables of one FMU with their value references and buffers cached: the hot path.

    ``set(values)`` writes them in one FMI call per type; ``get()`` reads them into a list (all variables
    of a block are usually scalar reals: then it is exactly one ``fmi2SetReal``/``fmi2GetReal`` call).
    An array variable takes and gives a list of its elements; a Binary takes bytes (or a hex string).
    Values that do not fit the variable's type raise :class:`FmuError` naming the variable.
    """

    __slots__ = ("names", "discrete", "_model", "_groups", "_single", "_plain", "_n", "_keep", "_set_call", "_get_call", "_view")

    def __init__(self, model: "FmuModel", names: Sequence[str]):
        self.names = tuple(names)
        self._model = model
        self._n = len(self.names)
        self._keep: list[Any] = []
        variables = [model.variable(name) for name in self.names]
        #: Whether any of the variables may only change at an event.
        self.discrete = any(v.discrete for v in variables)
        by_type: dict[str, list[int]] = {}
        for i, v in enumerate(variables):
            by_type.setdefault(model._api_type(v), []).append(i)
        # (API type, positions in the block, vr array, value buffer, n refs, n values, sizes, set fn, get fn,
        #  range, kind, binary sizes buffer)
        self._groups = []
        for api, pos in by_type.items():
            ctype, bounds = (_C3 if model._fmi3 else _C2)[api]
            sizes = tuple(variables[i].size for i in pos)
            vrs = (c_uint * len(pos))(*(variables[i].vr for i in pos))
            buf = (ctype * sum(sizes))()
            lens = (c_size_t * sum(sizes))() if api == "Binary" else None
            p = "fmi3" if model._fmi3 else "fmi2"
            self._groups.append((api, pos, vrs, buf, len(pos), sum(sizes), sizes, f"{p}Set{api}", f"{p}Get{api}",
                                 bounds, variables[pos[0]].kind, lens))
        g = self._groups[0] if len(self._groups) == 1 else None
        self._single = g if g is not None and g[0] in ("Real", "Float64") and g[5] == g[4] else None
        #: Scalars of one numeric type (a block of Booleans, say): ``get`` is one call and the buffer's values.
        self._plain = g if g is not None and g[5] == g[4] and g[10] in ("int", "bool", "real", "f32") else None
        # Their FMI calls with every argument bound, as the C functions take them (the instance pointer, the
        # value references, the count as size_t, the buffer): without the per-call conversions of fmpy's
        # argtypes (0.4 instead of 1.3 µs a call, measured), the hot path's only cost that is not the model's.
        self._set_call = self._get_call = self._view = None
        if self._plain is not None:
            # the buffer read as Python values in one C call (a ctypes array makes them one by one)
            self._view = memoryview(g[3]).cast("B").cast(type(g[3])._type_._type_)
            args = model._bound_args(g[2], g[4], g[3])
            self._get_call = partial(model._raw(g[8]), *args)
            if g is self._single:
                self._set_call = partial(model._raw(g[7]), *args)

    def _fail(self, call: str, status: int, pos: Sequence[int]) -> None:
        self._model._fail(f"{call}({', '.join(self.names[i] for i in pos)})", status)

    def set(self, values: Sequence[Any]) -> None:
        m = self._model
        g = self._single
        if g is not None:
            buf = g[3]
            try:
                buf[:] = values
            except TypeError:
                raise self._value_error(values) from None
            if m._c is None:
                raise m._closed_error()
            st = self._set_call()
            if st > 1:
                self._fail(g[7], st, g[1])
            return
        for api, pos, vrs, buf, n, nv, sizes, set_name, _, bounds, kind, lens in self._groups:
            flat: list[Any] = []
            for i, size in zip(pos, sizes):
                v = m.variables[self.names[i]]
                x = values[i]
                try:
                    items = list(x) if size != 1 or isinstance(x, (list, tuple)) else [x]
                    if len(items) != size:
                        raise ValueError(f"it has {size} element(s), got {len(items)}")
                    if kind == "int":
                        items = [_to_int(e, bounds) for e in items]
                    elif kind in ("real", "f32"):
                        items = [float(e) for e in items]
                    elif kind == "bool":
                        items = [bool(e) for e in items]
                    elif kind == "str":
                        items = [None if e is None else str(e).encode() for e in items]
                    else:
                        items = [_binary(e) for e in items]
                except (TypeError, ValueError) as exc:
                    raise FmuError(m.path, f"set {v.name}", f"failed: {v.type} variable {v.name!r}: {exc}",
                                   time=m.time) from None
                flat += items
            if api == "Binary":
                self._keep = [(c_uint8 * max(1, len(b))).from_buffer_copy(b.ljust(1, b"\0")) for b in flat]
                for j, (b, arr) in enumerate(zip(flat, self._keep)):
                    buf[j] = cast(arr, POINTER(c_uint8))
                    lens[j] = len(b)
                fn = m._fmu._functions[set_name]
                st = fn(m._c, vrs, n, lens, buf, nv)
            else:
                buf[:] = flat
                fn = m._fmu._functions[set_name]
                st = fn(m._c, vrs, n, buf, nv) if m._fmi3 else fn(m._c, vrs, n, buf)
            if st > 1:
                self._fail(set_name, st, pos)

    def _value_error(self, values: Sequence[Any]) -> FmuError:
        m = self._model
        bad = next((n for n, x in zip(self.names, values) if not isinstance(x, (int, float))), self.names[0])
        return FmuError(m.path, f"set {bad}", f"failed: {m.variables[bad].type} variable {bad!r} takes a number, "
                                              f"got {values[self.names.index(bad)]!r}", time=m.time)

    def get(self) -> list[Any]:
        m = self._model
        g = self._plain
        if g is not None:
            if m._c is None:
                raise m._closed_error()
            st = self._get_call()
            if st > 1:
                self._fail(g[8], st, g[1])
            values = self._view.tolist()
            return list(map(bool, values)) if g[10] == "bool" else values
        out: list[Any] = [None] * self._n
        for api, pos, vrs, buf, n, nv, sizes, _, get_name, _, kind, lens in self._groups:
            fn = m._fmu._functions[get_name]
            if api == "Binary":
                st = fn(m._c, vrs, n, lens, buf, nv)
            else:
                st = fn(m._c, vrs, n, buf, nv) if m._fmi3 else fn(m._c, vrs, n, buf)
            if st > 1:
                self._fail(get_name, st, pos)
            if api == "Binary":
                vals: list[Any] = [string_at(buf[j], lens[j]) if buf[j] else b"" for j in range(nv)]
            else:
                vals = buf[:]
                if kind == "bool":
                    vals = [bool(x) for x in vals]
                elif kind == "str":
                    vals = [x.decode() if x is not None else None for x in vals]
            at = 0
            for i, size in zip(pos, sizes):
                out[i] = vals[at] if size == 1 else vals[at:at + size]
                at += size
        return out


#: What reading a damaged zip member raises: a CRC mismatch (BadZipFile), corrupt deflate data (zlib.error),
#: a member cut short (EOFError).
ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError)


def _zip_error(exc: Exception) -> str:
    """A zip failure as one line: ``Bad CRC-32 for file 'x'`` means the archive is corrupt."""
    text = str(exc) or type(exc).__name__
    if isinstance(exc, ZIP_ERRORS):
        return f"the archive is corrupt ({text})"
    return text


def _cvode_set_stop_time() -> Any:
    """SUNDIALS' ``CVodeSetStopTime`` from the library fmpy loaded (fmpy does not bind it)."""
    from fmpy.sundials.libraries import sundials_cvode
    from fmpy.sundials.sundials_types import sunrealtype

    fn = sundials_cvode.CVodeSetStopTime
    fn.argtypes, fn.restype = [c_void_p, sunrealtype], c_int
    return fn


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
    ``tolerance`` for model exchange and ``setupExperiment``; ``log_sink``, a list that receives every line
    the FMU logs as ``(status, category, message)`` (``log`` keeps only the most recent ``log_lines``).
    """

    def __init__(self, path: str | os.PathLike, *, instance_name: str = "fmu",
                 start_values: dict[str, Any] | None = None, fmi_logging: bool = False,
                 kind: str | None = None, solver: str = "cvode", solver_step: float | None = None,
                 tolerance: float | None = None, log_lines: int = 50,
                 log_sink: list[tuple[int, str, str]] | None = None):
        self.path = str(path)
        self.instance_name = instance_name
        self.start_values = dict(start_values or {})
        self.fmi_logging = fmi_logging
        self.tolerance = tolerance
        self.time: float | None = None
        #: The FMU's log lines, "[STATUS] category: message", the most recent ``log_lines``.
        self.log: deque[str] = deque(maxlen=log_lines)
        #: Every log line as ``(status, category, message)`` when a list is given (the node records them).
        self.log_sink: list[tuple[int, str, str]] | None = log_sink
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
        self.kinds = interfaces(md)
        if kind is None:
            kind = self.kinds[0] if self.kinds else "cs"
        if kind not in self.kinds:
            has = ", ".join(_INTERFACE_NAMES[k] for k in interfaces(md)) or "no interface at all"
            raise FmuError(self.path, "open", f"failed: the FMU has no {_INTERFACE_NAMES[kind]} interface "
                                              f"(it has {has}; hil runs co-simulation and model exchange)")
        self.kind = kind
        self.variables: dict[str, Variable] = read_variables(md)
        part = {"cs": md.coSimulation, "me": md.modelExchange, "se": getattr(md, "scheduledExecution", None)}[kind]
        self.model_identifier = part.modelIdentifier
        from .clocks import read_clocks

        #: FMI 3.0 clocks by name (see ``clocks.py``); co-simulation with clocks runs in event mode.
        self.clocks = read_clocks(self.path) if self._fmi3 else {}
        self.event_mode = kind == "cs" and bool(self.clocks)
        if self.event_mode and not getattr(md.coSimulation, "hasEventMode", False):
            raise FmuError(self.path, "open", "failed: it has clocks but its co-simulation interface has no event "
                                              "mode (hasEventMode), which clocks need")
        self.clock_updated = False  # scheduled execution: the FMU called clockUpdate since this was reset
        self.event_needed = False   # co-simulation in event mode: the last doStep asked for event handling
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

        self._unzipdir = tempfile.mkdtemp(prefix="hil-fmu-")
        try:
            extract(self.path, self._unzipdir)
        except Exception as exc:  # e.g. zipfile.BadZipFile "Bad CRC-32 for file ..."
            self._cleanup()  # no partly extracted folder left behind
            raise FmuError(self.path, "extract", f"failed: {_zip_error(exc)}") from None
        lib = os.path.join(self._unzipdir, "binaries", this_platform(self.md),
                           self.model_identifier + {"nt": ".dll", "posix": ".so"}.get(os.name, ".so"))
        if os.path.isfile(lib):
            from .binary import load_problem

            # a bad library must not load here: it could kill the process
            problem = load_problem(lib, name=f"{self.path}:{self._member(lib)}")
            if problem is not None:
                error = FmuError(self.path, "load", f"failed: its binary {self._member(lib)} does not load here: "
                                                    f"{problem}; the FMU has: {', '.join(binary_platforms(self.path))}")
                self._cleanup()
                raise error
        md = self.md
        kw = dict(guid=md.guid, unzipDirectory=self._unzipdir, modelIdentifier=self.model_identifier,
                  instanceName=self.instance_name)
        cwd = os.getcwd()
        try:
            if self._fmi3:
                from fmpy import fmi3

                cls = {"cs": fmi3.FMU3Slave, "me": fmi3.FMU3Model, "se": fmi3.FMU3ScheduledExecution}[self.kind]
                self._fmu = cls(**kw)
            else:
                from fmpy import fmi2

                cls = fmi2.FMU2Slave if self.kind == "cs" else fmi2.FMU2Model
                self._fmu = cls(**kw)
        except Exception as exc:
            error = self._load_error(exc)  # (before the cleanup: it names paths inside the extracted folder)
            self._cleanup()
            raise error from None
        finally:
            os.chdir(cwd)  # fmpy enters the binaries folder to load the library and stays there when that fails
        self._instantiate()
        f = self._fmu._functions
        p = "fmi3" if self._fmi3 else "fmi2"
        if self.kind == "cs":
            self._do_step_fn = f[f"{p}DoStep"]
            if self._fmi3:
                self._ev, self._term, self._early, self._last = c_bool(), c_bool(), c_bool(), c_double()
                self._ev_p, self._term_p = byref(self._ev), byref(self._term)
                self._early_p, self._last_p = byref(self._early), byref(self._last)

    def _raw(self, name: str) -> Any:
        """The FMU's C function ``name`` without fmpy's argtypes (its arguments bound by ``_bound_args``)."""
        fn = self._fmu.dll[name]  # (a new function object: fmpy's own keeps its argtypes)
        fn.restype = c_int
        return fn

    def _bound_args(self, vrs: Any, n: int, buf: Any) -> tuple:
        """``(instance, vr[], nvr, values[])`` (FMI 3: ``..., nValues``) as C types, for a call through ``_raw``."""
        count = c_size_t(n)
        return (c_void_p(self._c), vrs, count, buf, count) if self._fmi3 else (c_void_p(self._c), vrs, count, buf)

    def _closed_error(self) -> FmuError:
        return FmuError(self.path, "get/set", "the FMU instance is closed", time=self.time)

    def _load_error(self, exc: Exception) -> FmuError:
        """Why the FMU's library did not load, naming the file and the platforms the FMU has."""
        platform = this_platform(self.md)
        has = binary_platforms(self.path)
        lib = f"binaries/{platform}/{self.model_identifier}{'.dll' if os.name == 'nt' else '.so'}"
        if platform not in has:
            why = f"it has no binary for this platform ({platform})"
        else:
            detail = str(exc)
            if self._unzipdir:  # name the file inside the FMU, not the extracted (soon deleted) copy
                detail = detail.replace(self._unzipdir + os.sep, f"{self.path}:").replace(self._unzipdir, self.path)
            why = f"its binary {lib} does not load here ({detail.strip()})"
        return FmuError(self.path, "load", f"failed: {why}; the FMU has: {', '.join(has) or 'no binaries'}")

    def _member(self, extracted: str) -> str:
        """The name inside the FMU of an extracted file (``binaries/linux64/m.so``)."""
        return os.path.relpath(extracted, self._unzipdir).replace(os.sep, "/")

    def _instantiate(self) -> None:
        fmu = self._fmu
        try:
            if self._fmi3:
                from fmpy import fmi3

                def log3(env, status, category, message):
                    self._on_log(status, category, message)

                self._log_cb = log3
                if self.kind == "cs":
                    fmu.instantiate(loggingOn=self.fmi_logging, logMessage=log3, eventModeUsed=self.event_mode)
                elif self.kind == "se":
                    self._instantiate_se(log3)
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
            cats = [getattr(c, "name", c) for c in (self.md.logCategories or [])]  # fmpy's Category objects
            if cats:
                self._check("setDebugLogging", lambda: fmu.setDebugLogging(True, cats))

    def _instantiate_se(self, log3: Any) -> None:
        """fmpy's ``FMU3ScheduledExecution.instantiate`` with a clockUpdate callback that is heard (fmpy's
        is a no-op): the FMU calls it when an output clock ticks or a countdown interval is set."""
        from fmpy import fmi3

        fmu = self._fmu

        def clock_update(env):
            self.clock_updated = True

        def noop(env):
            pass

        fmu.logMessage = fmi3.fmi3LogMessageCallback(log3)
        fmu.clockUpdate = fmi3.fmi3ClockUpdateCallback(clock_update)
        fmu.lockPreemption = fmi3.fmi3LockPreemptionCallback(noop)
        fmu.unlockPreemption = fmi3.fmi3UnlockPreemptionCallback(noop)
        resources = os.path.join(fmu.unzipDirectory, "resources") + os.path.sep
        fmu.component = fmu.fmi3InstantiateScheduledExecution(
            fmu.instanceName.encode(), fmu.guid.encode(), resources.encode(), fmi3.fmi3Boolean(False),
            fmi3.fmi3Boolean(self.fmi_logging), fmi3.fmi3InstanceEnvironment(), fmu.logMessage, fmu.clockUpdate,
            fmu.lockPreemption, fmu.unlockPreemption)
        if not fmu.component:
            raise RuntimeError("fmi3InstantiateScheduledExecution returned NULL")

    # -- clocks and event mode (FMI 3.0; the algorithm is ``clocked.ClockDriver``'s) -------------------
    def _clock_calls(self) -> Any:
        """The C functions of event mode with their arguments preallocated (a step with an event makes
        several of these calls: without fmpy's wrappers and per-call arrays they cost a foreign call each)."""
        calls = getattr(self, "_clock_c", None)
        if calls is None:
            flags = [c_bool() for _ in range(5)]
            nxt = c_double()
            calls = self._clock_c = {
                "enter": partial(self._raw("fmi3EnterEventMode"), c_void_p(self._c)),
                "step": partial(self._raw("fmi3EnterStepMode"), c_void_p(self._c)),
                "update": partial(self._raw("fmi3UpdateDiscreteStates"), c_void_p(self._c), *map(byref, flags), byref(nxt)),
                "flags": flags, "next": nxt, "arrays": {}}
        return calls

    def enter_event_mode(self) -> None:
        st = self._clock_calls()["enter"]()
        if st > 1:
            self._fail("fmi3EnterEventMode", st)

    def enter_step_mode(self) -> None:
        st = self._clock_calls()["step"]()
        if st > 1:
            self._fail("fmi3EnterStepMode", st)

    def update_discrete_states(self) -> None:
        """The event iteration (``fmi3UpdateDiscreteStates`` until it settles); may raise FmuTerminated."""
        calls = self._clock_calls()
        needed, terminate, _, _, defined = calls["flags"]
        needed.value = True
        while needed.value:
            st = calls["update"]()
            if st > 1:
                self._fail("fmi3UpdateDiscreteStates", st)
            if terminate.value:
                self._terminated(self.time)
        self._next_event = calls["next"].value if defined.value else math.inf

    def _vr_array(self, vrs: Sequence[int], kind: str) -> tuple:
        """Cached (value references, values) arrays for a clock call over ``vrs``."""
        from fmpy.fmi3 import fmi3Clock, fmi3ValueReference

        arrays = self._clock_calls()["arrays"]
        key = (kind, tuple(vrs))
        got = arrays.get(key)
        if got is None:
            n = len(vrs)
            refs, values = (fmi3ValueReference * n)(*vrs), (fmi3Clock * n)(*([True] * n))
            fn = self._raw("fmi3SetClock" if kind == "set" else "fmi3GetClock")
            got = arrays[key] = (partial(fn, c_void_p(self._c), refs, c_size_t(n), values), values)
        return got

    def binary_io(self, name: str) -> tuple[Any, Any]:
        """``(set, get)`` of one scalar Binary variable with its buffers prepared (an LS-BUS terminal's
        Rx_Data / Tx_Data, each event): ``set(data: bytes)``, ``get() -> bytes``."""
        from fmpy.fmi3 import fmi3ValueReference

        v = self.variable(name)
        vr = (fmi3ValueReference * 1)(v.vr)
        size, ptr = (c_size_t * 1)(), (POINTER(c_uint8) * 1)()
        one, inst = c_size_t(1), c_void_p(self._c)
        setter = partial(self._raw("fmi3SetBinary"), inst, vr, one, size, ptr, one)
        getter = partial(self._raw("fmi3GetBinary"), inst, vr, one, size, ptr, one)
        keep: list[Any] = []

        def set_(data: bytes) -> None:
            buf = (c_uint8 * max(1, len(data))).from_buffer_copy(data.ljust(1, b"\0"))
            keep[:] = [buf]  # (alive until the next set: the FMU may read it later than the call)
            ptr[0] = cast(buf, POINTER(c_uint8))
            size[0] = len(data)
            st = setter()
            if st > 1:
                self._fail(f"fmi3SetBinary({name})", st)

        def get() -> bytes:
            st = getter()
            if st > 1:
                self._fail(f"fmi3GetBinary({name})", st)
            return string_at(ptr[0], size[0]) if ptr[0] and size[0] else b""

        return set_, get

    def set_clocks(self, vrs: Sequence[int]) -> None:
        """Tick these input clocks (event mode)."""
        call, _ = self._vr_array(vrs, "set")
        st = call()
        if st > 1:
            self._fail("fmi3SetClock(" + ", ".join(self._clock_names(vrs)) + ")", st)

    def get_clocks(self, vrs: Sequence[int]) -> list[bool]:
        """Which of these output clocks ticked (reading an output clock resets it)."""
        call, out = self._vr_array(vrs, "get")
        st = call()
        if st > 1:
            self._fail("fmi3GetClock(" + ", ".join(self._clock_names(vrs)) + ")", st)
        return out[:]

    def get_intervals(self, vrs: Sequence[int]) -> list[tuple[float, int]]:
        """``(interval s, qualifier)`` of these clocks: 0 not yet known, 1 unchanged, 2 changed."""
        from fmpy.fmi3 import fmi3Float64, fmi3IntervalQualifier, fmi3ValueReference

        n = len(vrs)
        iv, q = (fmi3Float64 * n)(), (fmi3IntervalQualifier * n)()
        st = self._fmu._functions["fmi3GetIntervalDecimal"](self._c, (fmi3ValueReference * n)(*vrs), n, iv, q)
        if st > 1:
            self._fail("fmi3GetIntervalDecimal(" + ", ".join(self._clock_names(vrs)) + ")", st)
        return [(iv[k], int(q[k])) for k in range(n)]

    def get_shifts(self, vrs: Sequence[int]) -> list[float]:
        from fmpy.fmi3 import fmi3Float64, fmi3ValueReference

        n = len(vrs)
        out = (fmi3Float64 * n)()
        st = self._fmu._functions["fmi3GetShiftDecimal"](self._c, (fmi3ValueReference * n)(*vrs), n, out)
        if st > 1:
            self._fail("fmi3GetShiftDecimal(" + ", ".join(self._clock_names(vrs)) + ")", st)
        return list(out)

    def activate(self, vr: int, t: float) -> None:
        """Scheduled execution: run the model partition of input clock ``vr`` at ``t``."""
        self.time = t
        st = self._fmu._functions["fmi3ActivateModelPartition"](self._c, vr, t)
        if st > 1:
            self._fail(f"fmi3ActivateModelPartition({', '.join(self._clock_names([vr]))})", st)

    def _clock_names(self, vrs: Sequence[int]) -> list[str]:
        names = {c.vr: n for n, c in self.clocks.items()}
        return [names.get(v, str(v)) for v in vrs]

    def _on_log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        label = _STATUS[status].upper() if 0 <= status < len(_STATUS) else str(status)
        cat = category.decode(errors="replace") if category else ""
        msg = message.decode(errors="replace").rstrip() if message else ""
        line = f"[{label}] {cat}: {msg}" if cat else f"[{label}] {msg}"
        self.log.append(line)
        if self.log_sink is not None:
            self.log_sink.append((status, cat, msg))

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

    def _api_type(self, v: Variable) -> str:
        """The FMI type whose get/set functions serve ``v`` (enumerations use Int64 / Integer)."""
        if self._fmi3:
            return "Int64" if v.type == "Enumeration" else v.type
        return "Integer" if v.type == "Enumeration" else v.type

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
    def initialize(self, start_time: float = 0.0, stop_time: float | None = None, *, stay_in_event_mode: bool = False) -> None:
        """Set up the experiment and leave initialization mode; outputs then hold their values at ``start_time``.

        Co-simulation with clocks (``event_mode``) leaves initialization into event mode: the event iteration
        runs and the FMU enters step mode, unless ``stay_in_event_mode`` (the caller ticks the clocks due at
        the start first). Scheduled execution leaves it into clock activation mode."""
        fmu = self._fmu
        self.time = float(start_time)
        if self._fmi3:
            self._check("fmi3EnterInitializationMode",
                        lambda: fmu.enterInitializationMode(tolerance=self.tolerance, startTime=self.time, stopTime=stop_time))
            self._apply_start(instantiated=False)
            self._check("fmi3ExitInitializationMode", fmu.exitInitializationMode)
            if self.event_mode and not stay_in_event_mode:
                self._initialized = True
                self.update_discrete_states()
                self.enter_step_mode()
            if self.kind == "me":
                self._me_event_iteration()
                self._check("fmi3EnterContinuousTimeMode", fmu.enterContinuousTimeMode)
        else:
            self._check("fmi2SetupExperiment",
                        lambda: fmu.setupExperiment(tolerance=self.tolerance, startTime=self.time, stopTime=stop_time))
            self._check("fmi2EnterInitializationMode", fmu.enterInitializationMode)
            self._apply_start(instantiated=False)
            self._check("fmi2ExitInitializationMode", fmu.exitInitializationMode)
            if self.kind == "me":
                self._me_event_iteration()
                self._check("fmi2EnterContinuousTimeMode", fmu.enterContinuousTimeMode)
        if self.kind == "me":
            self._me_setup()
        self._initialized = True

    def do_step(self, t: float, h: float) -> None:
        """Advance the FMU from communication point ``t`` by ``h`` (inputs held constant over the step).

        Raises :class:`FmuTerminated` when the FMU asks to end the simulation (``self.time`` is then the
        time it reached), :class:`FmuError` when it fails."""
        self.time = t
        if self.kind == "me":
            self._me_step(t, h)
            return
        if self._fmi3:
            st = self._do_step_fn(self._c, t, h, True, self._ev_p, self._term_p, self._early_p, self._last_p)
            if st > 1:
                self._fail("fmi3DoStep", st)
            if self._term.value:
                self._terminated(self._last.value)
            if self._ev.value:
                self.event_needed = True  # (event mode: the caller enters it at t + h)
            if self._early.value:
                raise FmuError(self.path, "fmi3DoStep", f"returned early at t = {self._last.value:.9g} s "
                                                        "(early return is not supported)", time=t, log=self.log)
        else:
            st = self._do_step_fn(self._c, t, h, 1)
            if st == 2 and self._fmi2_terminated():
                self._terminated(self._fmi2_last_time(t))
            if st > 1:
                self._fail("fmi2DoStep", st)
        self.time = t + h

    def _fmi2_terminated(self) -> bool:
        """fmi2DoStep returned discard: did the slave end the simulation (``fmi2Terminated``)?"""
        flag = c_int(0)
        st = self._fmu._functions["fmi2GetBooleanStatus"](self._c, 3, byref(flag))  # 3: fmi2Terminated
        return st == 0 and bool(flag.value)

    def _fmi2_last_time(self, t: float) -> float:
        last = c_double(t)
        self._fmu._functions["fmi2GetRealStatus"](self._c, 2, byref(last))  # 2: fmi2LastSuccessfulTime
        return last.value

    def _terminated(self, time: float) -> None:
        self.time = time
        self.log.append(f"[OK] the FMU requested the end of the simulation at t = {time:.9g} s")
        raise FmuTerminated(self.path, time)

    def set_inputs(self, names: Sequence[str], values: Sequence[Any]) -> None:
        """Set inputs (or tunable parameters) while the model runs, as FMI allows: in model exchange, a change
        of a discrete variable happens at an event (event mode, the event iteration, then the solver
        restarts); continuous ones are set directly. May raise :class:`FmuTerminated`."""
        block = self.block(names)
        if self.kind != "me" or not block.discrete or not self._initialized:
            block.set(values)
            return
        fmu = self._fmu
        p = "fmi3" if self._fmi3 else "fmi2"
        self._check(f"{p}EnterEventMode", fmu.enterEventMode)
        block.set(values)
        self._me_event_iteration()
        self._check(f"{p}EnterContinuousTimeMode", fmu.enterContinuousTimeMode)
        self._restart_solver = True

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
    def _me_event_iteration(self) -> None:
        """In event mode: update the discrete states until they settle; the FMU may ask to terminate."""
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
            self._terminated(self.time)

    def _me_setup(self) -> None:
        fmu, md = self._fmu, self.md
        args = dict(nx=md.numberOfContinuousStates, nz=md.numberOfEventIndicators,
                    get_x=fmu.getContinuousStates, set_x=fmu.setContinuousStates,
                    get_dx=fmu.getContinuousStateDerivatives if self._fmi3 else fmu.getDerivatives,
                    get_z=fmu.getEventIndicators, input=_NoInput())
        from fmpy.simulation import ForwardEuler

        if self.solver_name == "euler":
            self._solver = ForwardEuler(**args)
            self._stop_at = None
        else:
            from fmpy.sundials import CVodeSolver

            self._solver = CVodeSolver(get_nominals=fmu.getNominalsOfContinuousStates, set_time=fmu.setTime,
                                       startTime=self.time, relativeTolerance=self.tolerance or 1e-5, **args)
            self._stop_at = _cvode_set_stop_time()
        self._need_completed = bool(md.modelExchange.needsCompletedIntegratorStep)
        self._restart_solver = False

    def _me_step(self, t: float, h: float) -> None:
        """Integrate over [t, t + h]. The solver keeps its state (step size, history) from one communication
        step to the next, as a solver does over one long simulation; it restarts only after an event (a
        state, time or step event, or a discrete input set at an event by :meth:`set_inputs`)."""
        fmu, solver = self._fmu, self._solver
        t_end = t + h
        if self._restart_solver:
            self._check("reset solver", lambda: solver.reset(t))
            self._restart_solver = False
        if self._stop_at is not None:  # never step past t_end: the inputs may change there
            self._stop_at(solver.cvode_mem, t_end)
        max_h = self.solver_step if (self.solver_name == "euler" and self.solver_step) else h
        eps = 1e-12 * max(1.0, abs(t_end))
        time = t
        while time < t_end - eps:
            t_next = min(t_end, time + max_h, self._next_event)
            if t_end - t_next < eps:
                t_next = t_end
            state_event, roots, time = self._check("solver step", lambda: solver.step(time, t_next))
            if self._stop_at is not None:  # CVode's return at the stop time is no event: only a root is
                state_event = bool(roots.any())
            self._check("setTime", lambda: fmu.setTime(time))
            self.time = time
            step_event = False
            if self._need_completed:
                step_event, terminate = self._check("completedIntegratorStep", fmu.completedIntegratorStep)
                if terminate:
                    self._terminated(time)
            time_event = abs(time - self._next_event) <= eps
            if state_event or step_event or time_event:
                self._check("enterEventMode", fmu.enterEventMode)
                self._me_event_iteration()
                self._check("enterContinuousTimeMode", fmu.enterContinuousTimeMode)
                self._check("reset solver", lambda: solver.reset(time))
        self.time = t_end
