"""What the engine runs: nodes with their periods, the wires between their ports, and the run's limits.

The scenario layer builds a :class:`System` from a scenario (``hil.scenario.plan``); tests build one
through ``hil.testing``. Every process of a run builds the same System, so they agree on every period,
latency and fault without talking.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from hil.faults import FaultOp
from hil.node import Node
from hil.time.realtime import Budget
from hil.time.rtsettings import RtSettings


@dataclass
class Member:
    """One node of the system: how to build it and when it steps."""

    name: str
    make: Callable[[], Node]
    period_ns: int
    offset_ns: int = 0
    #: Timeline parameter changes: [(t_ns, parameter, value)], sorted by time.
    params: list[tuple[int, str, Any]] = field(default_factory=list)
    #: The process that hosts it when nodes are spread over processes (default: its own).
    process: str = ""
    #: Its ports and devices as declared in setup (``Node.manifest()``): known before anything opens.
    manifest: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.process = self.process or self.name

    @property
    def exchanges(self) -> list[str]:
        """Devices whose out-of-bus traffic it exchanges (synchronised in virtual time)."""
        return self.manifest.get("exchanges", [])

    def last_step_at_or_before(self, t_ns: int) -> int | None:
        """The time of this node's last step at or before ``t_ns`` (None: it has not stepped by then)."""
        if t_ns < self.offset_ns:
            return None
        return self.offset_ns + (t_ns - self.offset_ns) // self.period_ns * self.period_ns


@dataclass
class Wire:
    """``source`` ("node/port") feeds ``node``'s input ``port`` after ``latency_ns``, through ``faults``."""

    source: str
    node: str
    port: str
    latency_ns: int = 0
    faults: Callable[[], list[FaultOp]] = list

    @property
    def source_node(self) -> str:
        return self.source.partition("/")[0]

    @property
    def lag_ns(self) -> int:
        """How much earlier than a step a sample must be published to be visible to it (sampled data)."""
        return max(self.latency_ns, 1)


@dataclass
class Pacing:
    """Real time: simulated t happens at ``t0 + t / speed``; steps later than their deadline are skipped or
    run late (``overrun``); ``spin_ns`` of busy-waiting before each step buys precision with CPU."""

    speed: float = 1.0
    overrun: str = "skip"  # "skip" | "catch_up"
    deadline_ns: int | None = None  # default: the node's period
    spin_ns: int | None = None  # default: spin only when every process has a CPU
    #: The budget (``hil.time.realtime.Budget``): late steps and lateness each node may have.
    budget: Budget = field(default_factory=lambda: Budget())
    #: What each process asks the OS for: process group -> settings ("default": the groups not named).
    os: dict[str, RtSettings] = field(default_factory=dict)
    #: A single step longer than this (wall ns) ends the run as real time lost (None: the stall timeout).
    step_budget_ns: int | None = None

    def settings_for(self, process: str) -> RtSettings:
        return self.os.get(process) or self.os.get("default") or RtSettings()


@dataclass
class System:
    run_id: str
    end_ns: int
    members: list[Member]
    wires: list[Wire] = field(default_factory=list)
    #: None: virtual time (lockstep, as fast as the nodes compute); else paced real time.
    pacing: Pacing | None = None
    #: Wall seconds a node may take for one virtual step (or wait for its inputs) before the run stalls.
    stall_timeout_s: float = 10.0

    @property
    def virtual(self) -> bool:
        return self.pacing is None

    def member(self, name: str) -> Member:
        for m in self.members:
            if m.name == name:
                return m
        raise KeyError(name)

    def processes(self) -> dict[str, list[str]]:
        """Process name -> the nodes it hosts, in declaration order."""
        out: dict[str, list[str]] = {}
        for m in self.members:
            out.setdefault(m.process, []).append(m.name)
        return out
