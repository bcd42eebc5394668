"""``fmu`` node: a plant model (an FMI 2.0/3.0 FMU, co-simulation or model exchange) as a node.

Parameters (``FmuNode.Params``)::

    - name: plant
      type: fmu
      period: 1ms
      params:
        fmu: dc_motor                 # a .fmu path (relative to the scenario folder) or a built-in plant name
        # device: plant               # ...or a rig device `plant: {fmu: path.fmu}` (overrides fmu: unless emulated)
        parameters: {R: 2.0, J: 0.005} # FMU parameters, set before initialization
        start_values: {omega_start: 1} # any other start values (inputs, initial states)
        step_size: 100us              # FMU communication step (default: the period; must divide it)
        inputs: [V]                   # variables exposed as input ports (default: every input)
        outputs: [omega, i]           # variables exposed as output ports (default: every output)
        # interface: se               # cs, me or se (FMI 3.0 scheduled execution)
        # clock_ticks: {trigger: [5ms]}  # FMI 3.0: ticks of a triggered input clock

FMI 3.0 clocks (``clocked.ClockDriver``): co-simulation in event mode or scheduled execution; a port per
triggered input clock (a sample ticks it) and per output clock (its tick count, at the step it ticked);
clocked inputs are set only when their clock ticks. See docs/guide.md, "FMI 3.0 clocks and event mode".

Ports: one port per variable, named after the variable (its unit from the model description): a
``Scalar`` for a scalar, a ``Vector`` for an FMI 3.0 array. Integer, Enumeration and Boolean values travel
as floats (exact up to 2^53; an integer input fed a value out of its type's range is an error naming the
variable, never a silent wrap). String and Binary variables are no ports (they are left out of the default
outputs); set them with ``start_values`` or change them from the timeline (``param: {plant.label: x}``).
A Binary value is given as a hex string, as in a model description; an array as a list.

Inputs are set only when they change. In model exchange a change of a discrete input (Integer, Boolean,
String, Enumeration, a Real of variability ``discrete``) or of a tunable parameter happens at an event, as
FMI requires: event mode, the event iteration, and the solver restarts; continuous inputs are set in
continuous-time mode, and the solver keeps its state across communication steps.

When the FMU asks to end the simulation (``terminateSimulation``, or fmi2DoStep's discard with the
``fmi2Terminated`` status), that is the normal end of the model: the node logs it, stops stepping the FMU
and holds its outputs at their final values until the run ends. It is no fault.

Stepping semantics (sampled data, like every other node). The inputs visible at a step ``t_k`` are
held over ``[t_k, t_k+1)`` (zero-order hold) and the outputs published at ``t_k`` are the FMU's state
**at** ``t_k``. At the step at ``t_k`` the node

1. advances the FMU from the previous step ``t_k-1`` to ``t_k`` with the inputs set then
   (``(t_k - t_k-1) / step_size`` calls of ``do_step``; none at the first step);
2. publishes the outputs at ``t_k`` (at the first step: the values after initialization);
3. applies due tunable-parameter changes, then sets the inputs visible at ``t_k`` (published by their
   sources strictly before ``t_k``); an input that never received a sample keeps the FMU's start value.

This is "publish the state at t, then step to t + period", with the step deferred to the next call, so
the node needs no knowledge of its period and never steps past the end of the run. An output stamped
``t`` never depends on an input visible at ``t``: an input change first shows in the outputs one period
later — the behaviour of a sampled plant, and exactly what ``fmpy.simulate_fmu`` does (it records the
outputs at ``t``, then applies the inputs at ``t`` and steps). A timeline signal set at ``t0`` is visible
to the node from its step at ``t0 + period`` (sampled-data visibility), so the node's recording equals
``simulate_fmu`` with the input change at ``t0 + period``.

The FMU's default experiment: its ``startTime`` is the FMU's time at the run's start (``start_time:``
overrides it; ``hil fmu info`` shows it), its ``tolerance`` the default ``tolerance:``. Its ``stopTime`` and
``stepSize`` are suggestions the scenario decides instead: the run lasts the scenario's ``duration``, the
FMU steps at ``step_size`` (default the node's period).

In model exchange the same holds: the output published at the step where an input changes is the state
reached with the old input; fmpy's ``simulate_fmu`` records an input event's time twice, before and after
the event, so its row just after the change shows the new input's effect where hil's sample at that time
shows the value just before (the next sample, one period later, agrees with fmpy's).

An integer parameter named ``seed`` follows the run: unless ``parameters`` or ``start_values`` set it, it is
the first draw of the node's ``ctx.rng`` (the run seed and the node's name), so an FMU's own noise differs
from seed to seed and is the same in every layout (``hil.drivers.plant.seed``).

Tunable parameters change at run time from the timeline: ``param: {plant.parameters: {R: 3.0}}``
(only the names given change; each must be declared ``tunable`` by the FMU). ``set_param("R", 3.0)``
with a variable's own name works too, for callers that bypass the scenario loader.
"""

from __future__ import annotations

from typing import Any, Literal

from hil.bus.schemas import Scalar, Vector
from hil.drivers.plant.clocks import read_clocks
from hil.drivers.plant.model import FmuError, FmuModel, FmuTerminated, load_model_description, read_variables, value_problem
from hil.drivers.plant.resolve import resolve_fmu
from hil.drivers.plant.seed import fmu_seed
from hil.node import Node, NodeError, Params
from hil.time.duration import Duration, to_ns

from .clock_ports import ClockPorts
from .validate import FmuParamsCheck

#: A start value: a number, a bool, a string (String, or Binary as hex), or a list (an array variable).
StartValue = float | int | bool | str | list[float | int | bool]


class FmuNode(Node):
    """A plant model: an FMU's inputs and outputs as ports, stepped at the node's period."""

    class Params(Params):
        #: The FMU: a .fmu path (relative to the scenario) or a built-in plant name (``dc_motor``, ``x3d``...).
        fmu: str | None = None
        #: Or a rig device of kind ``fmu``; its path wins unless the device is ``emulated``.
        device: str | None = None
        #: FMU parameters (causality ``parameter``) set before initialization; on the timeline, tunable ones.
        parameters: dict[str, StartValue] = {}
        #: Other start values (inputs, initial states), set before initialization.
        start_values: dict[str, StartValue] = {}
        #: FMU communication step; default the node's period, which it must divide.
        step_size: Duration | None = None
        #: Variables exposed as input / output ports (default: every input / output but String and Binary).
        inputs: list[str] | None = None
        outputs: list[str] | None = None
        #: ``cs`` or ``me`` (default: co-simulation when the FMU offers it).
        interface: Literal["cs", "me", "se"] | None = None
        #: FMI 3.0 triggered input clocks ticked at these times (besides a sample on their port).
        clock_ticks: dict[str, list[Duration]] = {}
        #: FMI-LS-BUS: the FMU's CAN bus terminals on rig CAN devices, terminal -> device ({CanChannel: can0}).
        bus: dict[str, str] = {}
        #: Model exchange: ``cvode`` or ``euler``, and the Euler step (default: the communication step).
        solver: Literal["cvode", "euler"] = "cvode"
        solver_step: Duration | None = None
        #: Relative tolerance (model exchange, and what the FMU is told); default: its default experiment's.
        tolerance: float | None = None
        #: The FMU's time at the run's start, in seconds; default: its default experiment's startTime, else 0.
        start_time: float | None = None
        #: Turn on the FMU's debug logging: its lines go to the node's ``log`` channel (recorded, and listed in
        #: the report) as well as into error messages.
        fmi_logging: bool = False

    def __init__(self, name, params=None, ctx=None):
        super().__init__(name, params, ctx)
        self.model: FmuModel | None = None

    @classmethod
    def devices_for(cls, params) -> dict[str, str]:
        """Its ``device`` (an FMU) and the CAN devices its FMI-LS-BUS terminals are on (``bus``)."""
        return {**({params.device: "fmu"} if params.device is not None else {}), **dict.fromkeys(params.bus.values(), "can")}

    # -- setup ---------------------------------------------------------------------------------------
    def _fmu_file(self) -> str:
        p = self.params
        if p.device is not None:
            dev = self.device(p.device, "fmu")
            if dev.path is not None:
                return resolve_fmu(dev.path, self.ctx)
            if p.fmu is None:
                raise NodeError(f"node {self.name!r}: device {p.device!r} is emulated: give the model as fmu:")
        if p.fmu is None:
            raise NodeError(f"node {self.name!r}: give fmu: (a .fmu path or a built-in plant name) or device:")
        return resolve_fmu(p.fmu, self.ctx)

    def setup(self) -> None:
        """Ports from the model description alone (the FMU is instantiated in :meth:`open`). Validation runs
        this, so a wrong file, interface, variable name or start value is a scenario error with its place
        (the checks: ``validate.py``; clocks and bus terminals: ``clock_ports.py``)."""
        p = self.params
        self.fmu_file = self._fmu_file()
        md = load_model_description(self.fmu_file)
        self._experiment(md)
        variables = self.variables = read_variables(md)
        self._clocks = read_clocks(self.fmu_file) if md.fmiVersion.startswith("3") else {}
        check = FmuParamsCheck(self.name, self.fmu_file, variables)
        self._kind = check.interface(md, p.interface, self._clocks)
        check.start_values(p)
        ins, outs = check.ports(p)
        check.step_size(p.step_size, getattr(self.ctx, "period_ns", 0))
        self._in_names, self._out_names = ins, outs
        try:
            self._in_ports = [self.input(n, Vector if variables[n].is_array else Scalar, unit=variables[n].unit) for n in ins]
            self._out_ports = [self.output(n, Vector if variables[n].is_array else Scalar, unit=variables[n].unit) for n in outs]
        except ValueError as exc:
            raise NodeError(f"node {self.name!r}: {exc}") from None
        clk = self._clock_ports = ClockPorts(self, md, self._clocks, ins)
        # (the hot path's view of them)
        self._links, self._clocked = clk.links, clk.clocked
        self._clock_in_ports, self._clock_out_ports = clk.in_ports, clk.out_ports
        self._in_arrays = [variables[n].is_array for n in ins]
        self._out_arrays = [variables[n].is_array for n in outs]
        self._u: list = [None] * len(ins)
        self._pending_params: dict[str, Any] = {}
        self._ended_at: float | None = None
        self._held: list[Any] = []

    def _experiment(self, md: Any) -> None:
        """The FMU's default experiment: its start time and tolerance, unless the node's parameters say."""
        p, de = self.params, md.defaultExperiment
        self._start_s = p.start_time if p.start_time is not None else float(getattr(de, "startTime", None) or 0.0)
        self._tolerance = p.tolerance if p.tolerance is not None else (
            float(de.tolerance) if de is not None and de.tolerance is not None else None)

    def open(self) -> None:
        p = self.params
        # The FMU's log lines, recorded on the node's log channel at the next step (FMU errors are in the
        # messages of the errors they cause; with fmi_logging every line is recorded).
        self._fmu_log: list[tuple[int, str, str]] | None = [] if p.fmi_logging else None
        try:
            self.model = FmuModel(self.fmu_file, instance_name=self.name,
                                  start_values={**p.start_values, **p.parameters}, fmi_logging=p.fmi_logging,
                                  kind=p.interface, solver=p.solver,
                                  solver_step=to_ns(p.solver_step) / 1e9 if p.solver_step is not None else None,
                                  tolerance=self._tolerance, log_sink=self._fmu_log, seed=fmu_seed(self.ctx))
        except FmuError as exc:
            raise NodeError(f"node {self.name!r}: {exc}") from None
        self._out_block = self.model.block(self._out_names)

    def start(self, t_ns: int) -> None:
        m = self.model
        assert m is not None
        self._h_ns = to_ns(self.params.step_size) if self.params.step_size is not None else None
        if self._h_ns is not None and self._h_ns <= 0:
            raise NodeError(f"node {self.name!r}: step_size must be positive")
        self._t_ns = t_ns
        self._driver = self._clock_ports.start(m, self._h_ns)
        try:
            if self._driver is not None:
                m.initialize(self._fmu_time(t_ns), stay_in_event_mode=True)
                self._driver.start(t_ns, self._fmu_time(t_ns))
                return
            m.initialize(self._fmu_time(t_ns))
        except FmuTerminated as end:
            self._end(end)
        except FmuError as exc:
            raise NodeError(f"node {self.name!r}: {exc}") from None

    # -- hot path ------------------------------------------------------------------------------------
    def step(self, t_ns: int) -> None:
        try:
            self._step(t_ns)
        finally:
            if self._fmu_log:
                self._record_log()

    def _step(self, t_ns: int) -> None:
        if self._ended_at is not None:
            self._publish(self._held)
            return
        try:
            advanced = t_ns > self._t_ns
            if advanced:
                if self._links:  # the bus's operations tick Rx_Clock at t, in the event that ends the interval
                    self._clock_ports.bus_in(t_ns)
                # The interval since the previous step, with the inputs set then (zero-order hold).
                self._advance(self._t_ns, t_ns)
            self._publish(self._out_block.get())
            if self._pending_params:
                self._apply_params()
            if self._clock_out_ports:
                self._clock_ports.publish_ticks()
            self._set_inputs()
            if self._clock_in_ports:
                self._clock_ports.tick_inputs(t_ns)
            if self._links:
                self._clock_ports.send(t_ns, advanced)
        except FmuTerminated as end:
            self._end(end)
            self._publish(self._held)  # (a no-op when the outputs were published already this step)
        except FmuError as exc:
            raise NodeError(f"node {self.name!r}: {exc}") from None

    def _set_inputs(self) -> None:
        """The inputs visible now into the FMU: only values that changed (in model exchange a discrete one
        costs an event); clocked ones wait for their clock's tick."""
        changed: list[int] = []
        u = self._u
        i = 0
        for port in self._in_ports:
            if port.fresh:
                x = port.msg.values if self._in_arrays[i] else port.msg.value
                if x != u[i]:
                    u[i] = x
                    changed.append(i)
            i += 1
        if self._clocked and changed:
            changed = self._clock_ports.hold_clocked(self._in_names, changed, u)
        if changed:
            names = self._in_names if len(changed) == len(u) else [self._in_names[k] for k in changed]
            self.model.set_inputs(names, u if len(changed) == len(u) else [u[k] for k in changed])

    _LEVELS = ("info", "warning", "warning", "error", "error", "info")  # by FMI status: ok ... pending

    def _record_log(self) -> None:
        """The FMU's log lines of this step (and, at the first step, of instantiation and initialization) on
        the ``log`` channel, stamped with the step's time."""
        lines, self._fmu_log[:] = list(self._fmu_log), []
        for status, cat, msg in lines:
            level = self._LEVELS[status] if 0 <= status < len(self._LEVELS) else "error"
            self.log(f"FMU {cat}: {msg}" if cat else f"FMU: {msg}", level)

    def _publish(self, vals: list[Any]) -> None:
        if self._out_published == self.now_ns:
            return
        self._out_published = self.now_ns
        for port, is_array, v in zip(self._out_ports, self._out_arrays, vals):
            port.publish(Vector(values=[float(x) for x in v]) if is_array else Scalar(value=float(v)))

    _out_published: int | None = None

    def _end(self, end: FmuTerminated) -> None:
        """The FMU ended its simulation: hold the outputs it has now (at the time it reached)."""
        m = self.model
        assert m is not None
        self._ended_at = end.time
        try:
            self._held = self._out_block.get()
            m.terminate()
        except FmuError as exc:
            raise NodeError(f"node {self.name!r}: {exc}") from None
        self.log(f"{self.fmu_file} requested the end of its simulation at t = {end.time:.9g} s; "
                 "its outputs hold their final values until the run ends")

    def _advance(self, t0: int, t1: int) -> None:
        m, h_ns = self.model, self._h_ns
        if self._driver is not None:
            self._driver.advance(t1)
            self._t_ns = t1
            return
        span = t1 - t0
        if h_ns is None or h_ns == span:
            self._t_ns = t1
            m.do_step(self._fmu_time(t0), span / 1e9)
        else:
            n, rest = divmod(span, h_ns)
            if rest:
                raise NodeError(f"node {self.name!r}: step_size {h_ns} ns does not divide the interval "
                                f"{span} ns between steps at t = {t0 / 1e9:.9g} s (make it divide the period)")
            h = h_ns / 1e9
            self._t_ns = t1
            for k in range(n):
                m.do_step(self._fmu_time(t0 + k * h_ns), h)

    def _fmu_time(self, t_ns: int) -> float:
        """The FMU's time at the run's ``t_ns`` (its default experiment may start elsewhere than 0)."""
        return t_ns / 1e9 + self._start_s if self._start_s else t_ns / 1e9

    def stop(self) -> None:
        if self.model is not None:
            self.model.close()
            self.model = None

    # -- timeline parameter changes ------------------------------------------------------------------
    @classmethod
    def _variables_of(cls, params: Any, ctx: Any) -> dict | None:
        try:
            return read_variables(load_model_description(cls(ctx.name, params, ctx)._fmu_file()))
        except Exception:  # the FMU is not at hand yet (a real device): the run checks it instead
            return None

    @staticmethod
    def _tunable_problem(name: str, variables: dict) -> str | None:
        var = variables.get(name)
        if var is None:
            return f"its FMU has no variable {name!r} (tunable: {', '.join(n for n, v in variables.items() if v.tunable) or 'none'})"
        if not var.settable_in_run:
            return f"FMU variable {name!r} is {var.causality}/{var.variability}, not tunable: it cannot change during a run"
        return None

    @classmethod
    def param_problem(cls, name: str, params: Any, ctx: Any) -> str | None:
        """A timeline may change the node's own parameters or any input or tunable parameter of the FMU by name."""
        if name in cls.Params.__struct_fields__:
            return None
        variables = cls._variables_of(params, ctx)
        if variables is None:
            return None
        if name not in variables:
            return f"no parameter {name!r}, and its FMU has no variable of that name"
        return cls._tunable_problem(name, variables)

    @classmethod
    def param_value_problem(cls, name: str, value: Any, params: Any, ctx: Any) -> tuple[str, list] | None:
        """``param: {plant.parameters: {R: 3.0}}``: every name a tunable variable of the FMU, every value one
        it takes (the run would stop on either with exit code 3)."""
        if name != "parameters" or not isinstance(value, dict):
            return None
        variables = cls._variables_of(params, ctx)
        if variables is None:
            return None
        for n, x in value.items():
            problem = cls._tunable_problem(n, variables) or value_problem(variables[n], x)
            if problem:
                return problem, [n]
        return None

    def set_param(self, name: str, value: Any) -> None:
        """``parameters`` (a dict of tunable FMU parameters) or an input's or tunable variable's own name."""
        variables = getattr(self, "variables", {})
        if name == "parameters" and isinstance(value, dict):
            changes = dict(value)
        elif name in variables and name not in self.Params.__struct_fields__:
            changes = {name: value}
        else:
            return super().set_param(name, value)
        for n, val in changes.items():
            v = variables.get(n)
            if v is None:
                raise NodeError(f"node {self.name!r}: {self.fmu_file} has no parameter {n!r}")
            if not v.settable_in_run:
                raise NodeError(f"node {self.name!r}: {n!r} of {self.fmu_file} is {v.causality}/{v.variability}, "
                                "not tunable: it cannot change during a run")
        # Applied at the start of the step (the framework calls set_param just before it).
        self._pending_params.update(changes)
        self.params = type(self.params)(**{**{f: getattr(self.params, f) for f in self.Params.__struct_fields__},
                                           "parameters": {**self.params.parameters, **changes}})

    def _apply_params(self) -> None:
        m = self.model
        assert m is not None
        changes, self._pending_params = self._pending_params, {}
        m.set_inputs(list(changes), list(changes.values()))

