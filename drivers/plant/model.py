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
variables at an event, and the solver keeps its state across communication steps (see ``exchange.py``).

The hot path (:meth:`Block.set`, :meth:`Block.get`, :meth:`FmuModel.do_step`) calls the FMU's C functions
with preallocated ctypes arrays and every argument bound (``calls.py``; compiled, straight through the
function pointers), so a step costs one foreign call per operation and no per-call array construction
(fmpy's ``setReal``/``getReal`` build two ctypes arrays per call).
"""

from __future__ import annotations

import os
import shutil
from collections import deque
from ctypes import byref, c_bool, c_double, c_int
from typing import Any, Callable, Iterable, Sequence

from .block import Block
from .calls import StepCall, values_call
from .description import INTERFACE_NAMES, binary_platforms, interfaces, load_model_description, this_platform
from .errors import STATUS as _STATUS
from .errors import ZIP_ERRORS, FmuError, FmuTerminated
from .events import EventMode
from .exchange import MeIntegrator
from .loading import check_library, extract, instantiate2, instantiate3, open_fmu
from .seed import with_run_seed
from .variables import Variable, read_variables, value_problem

# (the model's public names, importable from here as before the split)
__all__ = ["FmuModel", "FmuError", "FmuTerminated", "Block", "Variable", "ZIP_ERRORS", "binary_platforms",
           "interfaces", "load_model_description", "read_variables", "this_platform", "value_problem"]


class FmuModel:
    """One FMU instance. See the module docstring.

    Parameters: ``path`` of the ``.fmu``; ``instance_name``; ``start_values`` (name -> value) applied
    right after instantiation (parameters and inputs) and in initialization mode (the others), and again
    after :meth:`reset`; ``fmi_logging`` turns on the FMU's debug logging (all categories); ``kind``
    ``"cs"`` or ``"me"`` (default: co-simulation when the FMU has it); ``solver`` (``"cvode"`` or
    ``"euler"``) and ``solver_step`` (Euler step, default the communication step) for model exchange;
    ``tolerance`` for model exchange and ``setupExperiment``; ``log_sink``, a list that receives every line
    the FMU logs as ``(status, category, message)`` (``log`` keeps only the most recent ``log_lines``);
    ``seed``, the run's seed for an FMU that declares an integer parameter ``seed`` the start values do not
    set (``seed.py``; None: the FMU's own start value).

    Its parts: ``block.Block`` (cached get/set), ``loading`` (unpack, check, instantiate),
    ``exchange.MeIntegrator`` (model exchange), ``events.EventMode`` (FMI 3.0 clocks, :attr:`events`).
    """

    def __init__(self, path: str | os.PathLike, *, instance_name: str = "fmu",
                 start_values: dict[str, Any] | None = None, fmi_logging: bool = False,
                 kind: str | None = None, solver: str = "cvode", solver_step: float | None = None,
                 tolerance: float | None = None, log_lines: int = 50,
                 log_sink: list[tuple[int, str, str]] | None = None, seed: int | None = None):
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
        self._events: EventMode | None = None
        self._me: MeIntegrator | None = None
        self._blocks: dict[tuple[str, ...], Block] = {}
        self._initialized = False
        self._closed = False
        self.md = load_model_description(self.path)
        self._describe(kind)
        self.start_values = with_run_seed(self.variables, self.start_values, seed)
        solver = solver.lower()
        if solver not in ("cvode", "euler"):
            raise FmuError(self.path, "open", f"failed: unknown solver {solver!r} (cvode or euler)")
        #: Model exchange: the solver and its event handling (None in co-simulation).
        self._me = MeIntegrator(self, solver, solver_step) if self.kind == "me" else None
        for name in self.start_values:
            self.variable(name)
        self._load()
        self._apply_start(instantiated=True)

    def _describe(self, kind: str | None) -> None:
        """What the model description says this instance is: FMI version, interface, variables, clocks."""
        md = self.md
        self.fmi_version: str = md.fmiVersion
        self._fmi3 = md.fmiVersion.startswith("3")
        if not (md.fmiVersion == "2.0" or self._fmi3):
            raise FmuError(self.path, "open", f"failed: FMI {md.fmiVersion} is not supported (FMI 2.0 and 3.0 are)")
        self.kinds = interfaces(md)
        if kind is None:
            kind = self.kinds[0] if self.kinds else "cs"
        if kind not in self.kinds:
            has = ", ".join(INTERFACE_NAMES[k] for k in self.kinds) or "no interface at all"
            raise FmuError(self.path, "open", f"failed: the FMU has no {INTERFACE_NAMES[kind]} interface "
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

    # -- loading -------------------------------------------------------------------------------------
    def _load(self) -> None:
        self._unzipdir = extract(self.path)
        try:
            check_library(self.path, self._unzipdir, self.md, self.model_identifier)
            self._fmu = open_fmu(self.path, self.md, self.kind, self._unzipdir, self.model_identifier,
                                 self.instance_name)
        except FmuError:
            self._cleanup()
            raise
        self._instantiate()
        if self.kind == "cs":  # (the step as a bound call: calls.py; FMI 3, its out-arguments read after it)
            if self._fmi3:
                self._ev, self._term, self._early, self._last = c_bool(), c_bool(), c_bool(), c_double()
                self._step = StepCall(self._raw("fmi3DoStep"), self._c, (self._ev, self._term, self._early, self._last))
            else:
                self._step = StepCall(self._raw("fmi2DoStep"), self._c)

    def _instantiate(self) -> None:
        fmu = self._fmu
        try:
            if self._fmi3:
                self._keep = instantiate3(fmu, self.kind, logging=self.fmi_logging, event_mode=self.event_mode,
                                          on_log=self._on_log, on_clock_update=self._clock_update)
            else:
                self._keep = instantiate2(fmu, logging=self.fmi_logging, on_log=self._on_log)
        except Exception as exc:
            self._cleanup()
            raise FmuError(self.path, "instantiate", f"failed: {exc}", log=self.log) from None
        self._c = fmu.component
        if self.fmi_logging:
            cats = [getattr(c, "name", c) for c in (self.md.logCategories or [])]  # fmpy's Category objects
            if cats:
                self._check("setDebugLogging", lambda: fmu.setDebugLogging(True, cats))

    def _clock_update(self) -> None:
        self.clock_updated = True

    def _raw(self, name: str) -> Any:
        """The FMU's C function ``name`` without fmpy's argtypes (its arguments bound by ``_bound_args``)."""
        fn = self._fmu.dll[name]  # (a new function object: fmpy's own keeps its argtypes)
        fn.restype = c_int
        return fn

    def _values_call(self, name: str, vrs: Any, n: int, buf: Any) -> Callable[[], int]:
        """``name`` (an FMI get/set of scalars) of ``n`` value references ``vrs`` into or from ``buf``, bound."""
        return values_call(self._raw(name), self._c, vrs, n, buf, self._fmi3)

    def _closed_error(self) -> FmuError:
        return FmuError(self.path, "get/set", "the FMU instance is closed", time=self.time)


    @property
    def events(self) -> EventMode:
        """FMI 3.0 clocks and event mode of this instance (see ``events.py``)."""
        if self._events is None:
            self._events = EventMode(self)
        return self._events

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
                self.events.update_discrete_states()
                self.events.enter_step_mode()
        else:
            self._check("fmi2SetupExperiment",
                        lambda: fmu.setupExperiment(tolerance=self.tolerance, startTime=self.time, stopTime=stop_time))
            self._check("fmi2EnterInitializationMode", fmu.enterInitializationMode)
            self._apply_start(instantiated=False)
            self._check("fmi2ExitInitializationMode", fmu.exitInitializationMode)
        if self._me is not None:
            self._me.leave_event_mode()
            self._me.setup()
        self._initialized = True

    def do_step(self, t: float, h: float) -> None:
        """Advance the FMU from communication point ``t`` by ``h`` (inputs held constant over the step).

        Raises :class:`FmuTerminated` when the FMU asks to end the simulation (``self.time`` is then the
        time it reached), :class:`FmuError` when it fails."""
        self.time = t
        if self._me is not None:
            self._me.step(t, h)
            return
        if self._fmi3:
            if self._c is None:
                raise self._closed_error()
            st = self._step.call(t, h)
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
            if self._c is None:
                raise self._closed_error()
            st = self._step.call(t, h)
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
        if self._me is None or not block.discrete or not self._initialized:
            block.set(values)
            return
        self._me.set_at_event(block, values)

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
            if self._me is not None:
                self._me.close()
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

