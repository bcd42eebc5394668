"""``ClockPorts``: an ``fmu`` node's FMI 3.0 clocks and FMI-LS-BUS terminals as ports and bus links.

A port per triggered input clock (a sample ticks it) and per output clock (its tick count, published at the
node's step after a tick); ``clock_ticks:`` schedules; clocked inputs, set only when their clock ticks; and
each ``bus:`` terminal on its rig CAN device (``can_terminal.CanTerminalLink``), whose Rx clock the bus
ticks. The algorithm that drives the clocks is ``clocked.ClockDriver``'s.
"""

from __future__ import annotations

from typing import Any

from hil.bus.schemas import Scalar
from hil.node import NodeError
from hil.time.duration import to_ns

from .lsbus import read_can_terminals


class ClockPorts:
    def __init__(self, node: Any, md: Any, clocks: dict[str, Any], ins: list[str]):
        self.node, self.clocks = node, clocks
        self.links: list[Any] = []
        self.in_ports: list[tuple[str, Any]] = []
        self.out_ports: list[tuple[str, Any]] = []
        self.counts: dict[str, int] = {}
        self.schedule = self._schedule(node.params.clock_ticks)
        #: clock -> the clocked input ports set when it ticks.
        self.clocked_inputs: dict[str, list[str]] = {}
        for v in md.modelVariables:
            if v.name in ins and v.clocks:
                for c in v.clocks:
                    self.clocked_inputs.setdefault(c.name, []).append(v.name)  # (fmpy resolves clocks= to variables)
        self.clocked = {n for names in self.clocked_inputs.values() for n in names}
        self.terminals: dict[str, Any] = {}
        self.driver: Any = None
        if not clocks:
            if node.params.bus:
                raise NodeError(f"node {node.name!r}: {node.fmu_file} has no clocks, so no FMI-LS-BUS terminal",
                                where=["params", "bus"])
            return
        if node._kind == "cs" and not getattr(md.coSimulation, "hasEventMode", False):
            raise NodeError(f"node {node.name!r}: {node.fmu_file} has clocks but no event mode (hasEventMode) in "
                            "co-simulation, which clocks need")
        bus_driven = self._terminals(node.params.bus)
        for name, c in clocks.items():
            if name in bus_driven:
                continue
            if c.causality == "input" and c.variability == "triggered":
                self.in_ports.append((name, node.input(name, Scalar)))
            elif c.causality == "output":
                self.out_ports.append((name, node.output(name, Scalar)))
                self.counts[name] = 0

    def _schedule(self, ticks: dict[str, list[Any]]) -> dict[str, list[int]]:
        node, clocks = self.node, self.clocks
        schedule: dict[str, list[int]] = {}
        for name, ts in ticks.items():
            c = clocks.get(name)
            if c is None or c.causality != "input" or c.variability != "triggered":
                triggered = [n for n, k in clocks.items() if k.causality == "input" and k.variability == "triggered"]
                raise NodeError(f"node {node.name!r}: {name!r} is no triggered input clock of {node.fmu_file} "
                                f"(triggered input clocks: {', '.join(triggered) or 'none'})",
                                where=["params", "clock_ticks", name])
            schedule[name] = sorted(to_ns(t) for t in ts)
        return schedule

    def _terminals(self, bus: dict[str, str]) -> set[str]:
        """The ``bus:`` terminals on their CAN devices; returns the Rx clocks the bus ticks."""
        node = self.node
        found = read_can_terminals(node.fmu_file) if bus else {}
        driven: set[str] = set()
        for term, dev in bus.items():
            t = found.get(term)
            if t is None:
                raise NodeError(f"node {node.name!r}: {node.fmu_file} has no FMI-LS-BUS CAN terminal {term!r} "
                                f"(it has: {', '.join(found) or 'none'})", where=["params", "bus", term])
            self.terminals[term] = (t, node.device(dev, "can"), dev)
            driven.add(t.rx_clock)
            self.clocked_inputs.setdefault(t.rx_clock, []).append(t.rx_data)
        return driven

    # -- run ----------------------------------------------------------------------------------------------
    def start(self, model: Any, h_ns: int | None) -> Any:
        """The ``ClockDriver`` of ``model`` (None without clocks), the bus links wired to it."""
        if not model.clocks:
            self.driver = None
            return None
        from .clocked import ClockDriver

        md = model.md
        self.driver = driver = ClockDriver(
            model, schedule={k: list(v) for k, v in self.schedule.items()}, clocked_inputs=self.clocked_inputs,
            h_ns=h_ns, variable_steps=bool(md.coSimulation is not None and
                                           md.coSimulation.canHandleVariableCommunicationStepSize))
        if self.terminals:
            from .can_terminal import CanTerminalLink

            for term, (t, port, dev) in self.terminals.items():
                link = CanTerminalLink(self.node, t, port, dev)
                self.links.append(link)
                driver.on_tick[t.tx_clock] = link.on_tx
                driver.binary_setters[t.rx_data] = link.set_rx
        return driver

    def bus_in(self, t_ns: int, now: bool = False) -> None:
        """The operations the bus has for each LS-BUS terminal at ``t_ns`` (frames delivered by then,
        confirmations, errors, status): Rx_Data, and an Rx_Clock tick at ``t_ns`` -- in the event at the end
        of the interval to ``t_ns`` (scheduled), or ``now`` (the first step). What the FMU transmits in that
        event goes out at this step (:meth:`send`, after the inputs)."""
        driver = self.driver
        for link in self.links:
            rx = link.incoming(t_ns)
            if rx:
                t = link.terminal
                driver.pending[t.rx_data] = rx
                if now:
                    driver.tick(t_ns, [t.rx_clock])
                else:
                    driver.schedule.setdefault(t.rx_clock, []).append(t_ns)

    def send(self, t_ns: int, advanced: bool) -> None:
        """At the first step the bus's operations reach the FMU now; then what it transmitted goes out."""
        if not advanced:
            self.bus_in(t_ns, now=True)
        for link in self.links:
            link.send(t_ns)

    def publish_ticks(self) -> None:
        """An output clock's tick count on its port, at the first step after it ticked."""
        ticks = self.driver.ticks
        for name, port in self.out_ports:
            if ticks[name] != self.counts[name]:
                self.counts[name] = ticks[name]
                port.publish(Scalar(value=float(ticks[name])))

    def tick_inputs(self, t_ns: int) -> None:
        """Triggered input clocks whose port got a sample tick now."""
        ticked = [name for name, port in self.in_ports if port.fresh]
        if ticked:
            self.driver.tick(t_ns, ticked)

    def hold_clocked(self, names: list[str], changed: list[int], u: list[Any]) -> list[int]:
        """Clocked inputs wait for their clock's tick: their new values go to the driver; the rest returned."""
        pending = self.driver.pending
        for k in changed:
            if names[k] in self.clocked:
                pending[names[k]] = u[k]
        return [k for k in changed if names[k] not in self.clocked]
