"""``ClockDriver``: an FMI 3.0 FMU's clocks driven in virtual time -- co-simulation in event mode, or scheduled
execution -- as FMI 3.0 (sections 2.3.5 "Clocks", 4.2 "Event Mode" for co-simulation, 5 "Scheduled
Execution") says an importer must.

Who ticks the input clocks:

* periodic clocks (``constant``: the XML's interval and shift; ``fixed``/``tunable``/``changing``: the
  FMU's ``fmi3GetIntervalDecimal``/``fmi3GetShiftDecimal`` after initialization, re-read after every event
  for ``tunable``/``changing``) at ``shift + k interval``;
* countdown clocks that long after the event at which the FMU gave an interval ("changed");
* triggered clocks at the times of the node's ``clock_ticks`` schedule, and when a sample arrives on their
  input port (another node's output clock, a timeline signal): at the node's step where it is visible.

Co-simulation: ``doStep`` never steps over a tick: the communication step is cut at it (the FMU must then
handle variable step sizes, else a tick off the ``step_size`` grid is an error naming the clock). At each
tick, and after a ``doStep`` that asks for event handling (an output clock ticked, a state event): event
mode, ``fmi3SetClock`` of the ticking input clocks (by priority) and the clocked inputs of those clocks,
the event iteration (``fmi3UpdateDiscreteStates``), ``fmi3GetClock`` of the output clocks, the countdown
intervals, step mode. Scheduled execution: the ticking clocks' partitions in priority order
(``fmi3ActivateModelPartition``), their clocked inputs set just before; after a partition that called
``clockUpdate``, the output clocks and countdown intervals are read (a countdown of interval 0 ticks at the
same instant, after the partitions already due).

Every time is integer nanoseconds (an interval the FMU gives in seconds is rounded to the nearest
nanosecond), so a run is deterministic. Output clock ticks are counted per clock (``ticks``); the node
publishes the count on the clock's port at its next step.
"""

from __future__ import annotations

from typing import Any, Iterable

from hil.drivers.plant.clocks import Clock, to_ns
from hil.drivers.plant.model import FmuError, FmuModel

_CHANGED = 2


class ClockDriver:
    def __init__(self, model: FmuModel, *, schedule: dict[str, list[int]], clocked_inputs: dict[str, list[str]],
                 h_ns: int | None, variable_steps: bool):
        self.model = model
        self.clocks = model.clocks
        self.inputs = sorted((c for c in self.clocks.values() if c.causality == "input"), key=lambda c: (c.priority, c.vr))
        self.outputs = [c for c in self.clocks.values() if c.causality == "output"]
        self._out_vrs = [c.vr for c in self.outputs]
        self._countdowns = [c for c in self.inputs if c.variability == "countdown"]
        self._changing = [c for c in self.inputs if c.variability in ("tunable", "changing")]
        # The calls every event makes, prepared once (an event is a handful of foreign calls: Python around
        # them is most of its cost): fmi3GetClock of the output clocks, fmi3SetClock by ticking set.
        self._ev = model.events if self.clocks else None
        self._get_out = self._ev.clock_call(self._out_vrs, "get") if self._out_vrs else None
        self._set_calls: dict[Any, Any] = {}  # (by the vr of one clock, or the tuple of several)
        self._clocked_plan: dict[str, list[tuple[str, Any]]] = {}
        #: triggered clock -> the tick times still ahead (ns), from the node's ``clock_ticks``.
        self.schedule = {n: sorted(ts) for n, ts in schedule.items()}
        #: clock name -> the clocked input variables set when it ticks.
        self.clocked_inputs = clocked_inputs
        #: input name -> value waiting for its clock's tick.
        self.pending: dict[str, Any] = {}
        self.h_ns, self.variable_steps = h_ns, variable_steps
        self.period: dict[str, tuple[int, int]] = {}  # periodic clock -> (interval, shift) ns
        self.due: dict[str, int] = {}                 # countdown clock -> its tick time ns
        #: output clock -> ticks so far.
        self.ticks = {c.name: 0 for c in self.outputs}
        #: output clock -> called with the time when it ticks, in event mode (an LS-BUS terminal reads its Tx data).
        self.on_tick: dict[str, Any] = {}
        #: clocked Binary input -> its prepared setter (``EventMode.binary_io``).
        self.binary_setters: dict[str, Any] = {}
        self.t_ns = 0

    # -- the times of the ticks ------------------------------------------------------------------------------
    def _read_periods(self, which: Iterable[Clock]) -> None:
        clocks = list(which)
        if not clocks:
            return
        from_fmu = [c for c in clocks if c.variability != "constant"]
        intervals = dict(zip((c.name for c in from_fmu), self.model.events.get_intervals([c.vr for c in from_fmu]))) if from_fmu else {}
        shifts = dict(zip((c.name for c in from_fmu), self.model.events.get_shifts([c.vr for c in from_fmu]))) if from_fmu else {}
        for c in clocks:
            interval, shift = (c.interval, c.shift) if c.variability == "constant" else (intervals[c.name][0], shifts[c.name])
            if interval is None or interval <= 0:
                raise FmuError(self.model.path, "clocks", f"periodic clock {c.name!r} has no positive interval "
                                                          f"({interval}); its modelDescription.xml line {c.line}")
            self.period[c.name] = (to_ns(interval), to_ns(shift))

    def _due_at(self, t_ns: int) -> list[Clock]:
        """The input clocks ticking at ``t_ns`` (by priority)."""
        out = []
        for c in self.inputs:
            if c.name in self.period:
                interval, shift = self.period[c.name]
                if t_ns >= shift and (t_ns - shift) % interval == 0:
                    out.append(c)
            elif self.due.get(c.name) == t_ns:
                out.append(c)
            elif self.schedule.get(c.name) and self.schedule[c.name][0] == t_ns:
                out.append(c)
        return out

    def next_tick(self, after_ns: int) -> int | None:
        """The first input-clock tick strictly after ``after_ns``."""
        best = None
        for name, (interval, shift) in self.period.items():
            k = max(0, (after_ns - shift) // interval + 1)
            t = shift + k * interval
            while t <= after_ns:
                t += interval
            best = t if best is None else min(best, t)
        for t in self.due.values():
            if t > after_ns and (best is None or t < best):
                best = t
        for ts in self.schedule.values():
            if ts and ts[0] > after_ns and (best is None or ts[0] < best):
                best = ts[0]
        return best

    def _consume(self, ticking: list[Clock], t_ns: int) -> None:
        for c in ticking:
            if self.due.get(c.name) == t_ns:
                del self.due[c.name]
            ts = self.schedule.get(c.name)
            while ts and ts[0] <= t_ns:
                ts.pop(0)

    # -- start, advance, ticks from the bus ---------------------------------------------------------------------
    def start(self, t_ns: int, start_s: float) -> None:
        """Right after ``exitInitializationMode`` (co-simulation: still in event mode)."""
        self.t_ns, self._t0_s = t_ns, start_s - t_ns / 1e9
        self._read_periods(c for c in self.inputs if c.periodic)
        for name, ts in self.schedule.items():
            while ts and ts[0] < t_ns:
                ts.pop(0)
        if self.model.kind == "cs":
            self._event(t_ns, self._due_at(t_ns), entered=True)
        else:
            self._activate(t_ns, self._due_at(t_ns))

    def _s(self, t_ns: int) -> float:
        return t_ns / 1e9 + self._t0_s if self._t0_s else t_ns / 1e9

    def advance(self, t1_ns: int) -> None:
        """From the last time to ``t1_ns``: every tick on the way (co-simulation: doStep to each, at most
        ``h_ns`` at a time)."""
        m, h_ns = self.model, self.h_ns
        t = self.t_ns
        while t < t1_ns:
            nxt = self.next_tick(t)
            if m.kind == "cs":
                end = t1_ns if h_ns is None else min(t1_ns, t + h_ns)
                if nxt is not None and nxt < end:
                    if not self.variable_steps and h_ns is not None:
                        names = ", ".join(c.name for c in self._due_at(nxt)) or "a clock"
                        raise FmuError(m.path, "doStep", f"cannot stop at the tick of {names} at "
                                                         f"t = {nxt / 1e9:.9g} s: the FMU cannot change its step size "
                                                         "(make step_size divide the clock's interval and times)")
                    end = nxt
                m.event_needed = False
                m.do_step(self._s(t), (end - t) / 1e9)
                t = self.t_ns = end
                ticking = self._due_at(t)
                if ticking or m.event_needed:
                    self._event(t, ticking)
            else:
                if nxt is None or nxt > t1_ns:
                    t = self.t_ns = t1_ns
                    break
                t = self.t_ns = nxt
                self._activate(t, self._due_at(t))

    def tick(self, t_ns: int, names: list[str]) -> None:
        """Triggered input clocks ticked from their ports at ``t_ns`` (the node's step, after its outputs)."""
        ticking = [c for c in self.inputs if c.name in names]
        if not ticking:
            return
        if self.model.kind == "cs":
            self._event(t_ns, ticking)
        else:
            self._activate(t_ns, ticking)

    # -- co-simulation: event mode ------------------------------------------------------------------------------
    def _set_clocked_inputs(self, clocks: list[Clock]) -> None:
        pending = self.pending
        if not pending:
            return
        names = []
        for c in clocks:
            plan = self._clocked_plan.get(c.name)
            if plan is None:  # (its inputs, each with its prepared setter if it has one: an LS-BUS Rx_Data)
                plan = self._clocked_plan[c.name] = [(n, self.binary_setters.get(n))
                                                     for n in self.clocked_inputs.get(c.name, ())]
            for n, setter in plan:
                if n in pending:
                    if setter is not None:
                        setter(pending.pop(n))
                    else:
                        names.append(n)
        if names:
            self.model.block(names).set([pending.pop(n) for n in names])

    def _set_clocks(self, ticking: list[Clock]) -> None:
        key = ticking[0].vr if len(ticking) == 1 else tuple([c.vr for c in ticking])
        call = self._set_calls.get(key)
        if call is None:
            call = self._set_calls[key] = self._ev.clock_call([c.vr for c in ticking], "set")
        call()

    def _event(self, t_ns: int, ticking: list[Clock], *, entered: bool = False) -> None:
        m, ev = self.model, self._ev
        m.time = self._s(t_ns)
        if not entered:
            ev.enter_event_mode()
        if ticking:
            self._consume(ticking, t_ns)
            self._set_clocks(ticking)
            self._set_clocked_inputs(ticking)
        # Output clocks before the event iteration, which may reset what they clock (an LS-BUS Tx buffer),
        # and after it, for an FMU that ticks them there.
        self._read_output_clocks(t_ns)
        ev.update_discrete_states()
        self._after_event(t_ns)
        ev.enter_step_mode()
        if self._countdowns:
            again = [c for c in self._countdowns if self.due.get(c.name) == t_ns]  # an interval of 0: due now
            if again:
                self._event(t_ns, again)

    def _read_output_clocks(self, t_ns: int) -> None:
        if self._get_out is not None:
            ticked = self._get_out()
            for k, c in enumerate(self.outputs):
                if ticked[k]:
                    self.ticks[c.name] += 1
                    hook = self.on_tick.get(c.name)
                    if hook is not None:
                        hook(t_ns)

    def _after_event(self, t_ns: int) -> None:
        m = self.model
        self._read_output_clocks(t_ns)
        if self._countdowns:
            for c, (interval, q) in zip(self._countdowns, m.events.get_intervals([c.vr for c in self._countdowns])):
                if q == _CHANGED:
                    if interval < 0:
                        raise FmuError(m.path, "fmi3GetIntervalDecimal", f"gave countdown clock {c.name!r} a negative "
                                                                        f"interval ({interval} s)", time=m.time)
                    self.due[c.name] = t_ns + to_ns(interval)
        if self._changing:
            self._read_periods(self._changing)

    # -- scheduled execution --------------------------------------------------------------------------------------
    def _activate(self, t_ns: int, ticking: list[Clock]) -> None:
        """Partitions due at ``t_ns``, by priority, until none is (a countdown of interval 0 is due now)."""
        m = self.model
        done: set[str] = set()
        while ticking:
            c = ticking[0]
            self._consume([c], t_ns)
            self._set_clocked_inputs([c])
            m.clock_updated = False
            m.events.activate(c.vr, self._s(t_ns))
            done.add(c.name)
            if m.clock_updated:
                self._after_event(t_ns)
            rest = ticking[1:]
            rest += [d for d in self._due_at(t_ns) if d.name not in done and d not in rest]
            ticking = sorted(rest, key=lambda d: (d.priority, d.vr))
