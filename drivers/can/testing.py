"""A minimal lockstep driver for CAN nodes in tests and benchmarks, mimicking the framework's virtual clock.

It is *not* the runner: one process, fixed periods, sampled-data wiring (a sample published at ``t`` is
visible at steps strictly after ``t``), and the Exchange protocol -- before each step every CAN port is
synced with the number of frames the other nodes had sent on its device before that step.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from typing import Any

from hil.bus import codec
from hil.drivers.can.port import CanPort
from hil.node import Node, NodeContext

_counter = itertools.count()


def virtual_device(channel: str | None = None, **extra: Any) -> dict[str, Any]:
    """A device configuration for an in-process python-can ``virtual`` bus on a fresh channel."""
    cfg = {
        "kind": "can", "interface": "virtual", "channel": channel or f"hil-test-{next(_counter)}",
        "bitrate": None, "fd": False, "emulated": True, "options": {},
    }
    cfg.update(extra)
    return cfg


def context(name: str, devices: dict[str, Any], **kw: Any) -> NodeContext:
    return NodeContext(name=name, devices=devices, **kw)


class Lockstep:
    """Step ``nodes`` together; ``wire("a.out", "b.in")``; ``run(until_ns)``; ``trace[(node, port)]`` = [(t, value)]."""

    def __init__(self, nodes: Iterable[Node], period_ns: int | dict[str, int] = 1_000_000, timeout_s: float = 5.0):
        self.nodes = list(nodes)
        self.by_name = {n.name: n for n in self.nodes}
        self.periods = period_ns if isinstance(period_ns, dict) else {n.name: period_ns for n in self.nodes}
        self.timeout_s = timeout_s
        self.t_ns = 0
        self.trace: dict[tuple[str, str], list[tuple[int, Any]]] = {}
        self._wires: dict[tuple[str, str], list[Any]] = {}
        self._order = itertools.count()
        for n in self.nodes:
            n.setup()
            for port in n.outputs.values():
                port._sink = self._sink
        self.started = False

    def wire(self, src: str, dst: str) -> None:
        sn, sp = src.split("/", 1) if "/" in src else src.split(":", 1)
        dn, dp = dst.split("/", 1) if "/" in dst else dst.split(":", 1)
        self._wires.setdefault((sn, sp), []).append(self.by_name[dn].inputs[dp])

    def _sink(self, port: Any, header: Any, payload: bytes) -> None:
        key = (header.source, port.name)
        msg = codec.decoder(port.schema).decode(payload)
        self.trace.setdefault(key, []).append((header.t_ns, getattr(msg, "value", msg)))
        for inp in self._wires.get(key, ()):
            inp._deliver(header.t_ns + 1, next(self._order), header, payload)

    def start(self, t_ns: int = 0) -> None:
        self.t_ns = t_ns
        for n in self.nodes:
            n.now_ns = t_ns
            n.start(t_ns)
        self.started = True

    def step_once(self, t_ns: int) -> None:
        due = [n for n in self.nodes if t_ns % self.periods[n.name] == 0]
        # Exchange snapshot: frames every node had sent on each device before this step
        sent = {(n.name, ex.device): ex.sent for n in self.nodes for ex in n.exchanges}
        for n in due:
            for ex in n.exchanges:
                others = sum(c for (name, dev), c in sent.items() if dev == ex.device and name != n.name)
                if isinstance(ex, CanPort):  # the step time makes the split robust to arrival order
                    ex.sync(others, self.timeout_s, t_ns)
                else:
                    ex.sync(others, self.timeout_s)
        for n in due:
            n.now_ns = t_ns
            for inp in n.inputs.values():
                inp._advance(t_ns)
            n.step(t_ns)

    def run(self, until_ns: int, dt_ns: int | None = None) -> None:
        if not self.started:
            self.start(self.t_ns)
        dt = dt_ns or min(self.periods.values())
        while self.t_ns <= until_ns:
            self.step_once(self.t_ns)
            self.t_ns += dt

    def stop(self) -> None:
        for n in self.nodes:
            n.stop()

    def values(self, node: str, port: str) -> list[Any]:
        return [v for _, v in self.trace.get((node, port), [])]
