"""The scenario document: rig (devices and nodes), wiring, signals, timeline, checks, outputs, sweep.

Every struct forbids unknown fields, so a typo is an error with its path, not a silent default.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import msgspec

from hil.bus.session import BusConfig
from hil.checks.acceptance import Acceptance
from hil.checks.spec import Check
from hil.faults import Fault
from hil.time.duration import Duration


#: Fields whose values are someone else's to judge (a node's parameters, a sweep's, Zenoh's options).
_NOT_MINE = frozenset({"params", "sweep", "bus", "devices"})


def _finite(value: Any, what: str) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{what}: must be a finite number, got {value!r}")
    if isinstance(value, dict):
        for k, v in value.items():
            _finite(v, f"{what}.{k}")


class _S(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    def __post_init__(self) -> None:
        # NaN and inf are typos in a scenario (a setpoint, a limit): refuse them where they are written.
        for name in self.__struct_fields__:
            if name not in _NOT_MINE:
                _finite(getattr(self, name), name)


def _positive(value: float, what: str) -> None:
    if not value > 0:
        raise ValueError(f"{what}: must be positive, got {value!r}")


class NodeSpec(_S, kw_only=True):
    name: str
    type: str
    period: Duration | None = None
    offset: Duration = 0
    params: dict[str, Any] = {}
    #: This node is the emulated stand-in for a device: it runs only while that device is ``emulated``.
    emulates: str | None = None
    #: Layout procs: the runner does not start this node; someone runs ``hil node run`` for it (on another
    #: machine, or beside real hardware) and the run waits for it to join.
    external: bool = False
    #: Layout procs: nodes naming the same process share one (default: a process per node).
    process: str | None = None


class Rig(_S, kw_only=True):
    #: Device name -> its configuration, whose kind is named by one key: ``can0: {can: emulated}``,
    #: ``can0: {can: socketcan, channel: can0}``, ``x3d: {mavlink: "udpin:0.0.0.0:14540"}``. Each kind
    #: (``hil.devices``) validates its own entries; ``emulated`` puts an emulated stand-in in its place.
    devices: dict[str, dict[str, Any]] = {}
    nodes: list[NodeSpec] = []


class Link(_S, kw_only=True):
    """``from: node/output`` feeds ``to: node/input``, with an optional fixed latency."""

    source: str = msgspec.field(name="from")
    to: str
    latency: Duration = 0


class Signal(_S, kw_only=True):
    """A timeline-driven source, published as ``timeline/<name>`` and wired like any output."""

    initial: float = 0.0
    unit: str = ""


class Trajectory(_S, kw_only=True):
    """A jerk-limited move to a target (ruckig)."""

    to: float
    max_velocity: float
    max_acceleration: float
    max_jerk: float

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("max_velocity", "max_acceleration", "max_jerk"):
            _positive(getattr(self, name), name)


class Event(_S, kw_only=True):
    """One timeline entry: at ``at``, do exactly one of set, ramp, trajectory, param, fault."""

    at: Duration
    set: dict[str, float] | None = None
    ramp: dict[str, float] | None = None
    over: Duration | None = None
    trajectory: dict[str, Trajectory] | None = None
    param: dict[str, Any] | None = None
    fault: Fault | None = None
    until: Duration | None = None


class NodeBudget(_S, kw_only=True):
    """One node's real-time budget (``realtime.nodes.<node>``): what it may miss before real time is lost."""

    #: Late steps allowed: a count (``0``) or a share of the node's steps (``"0.5%"``).
    max_late_steps: int | str | None = None
    #: A step that starts later than this after its release is late (default: the run's ``max_lateness``).
    max_lateness: Duration | None = None


class RealTime(_S, kw_only=True):
    speed: float = 1.0
    #: What to do when a node misses its deadline: skip the missed steps, or run them late to catch up.
    overrun: Literal["skip", "catch_up"] = "skip"
    #: A step that ends later than this after its start counts as a deadline miss (default: the period).
    deadline: Duration | None = None
    #: Spin (busy-wait) this long before each deadline for precision. Default 300us in one process; 0 in the
    #: procs layout when there are more processes than CPUs (spinning processes would starve each other);
    #: 30us under a real-time policy (its sleeps wake on time).
    spin: Duration | None = None
    # The budget: a run whose pacing misses it ends as REALTIME_LOST (exit 4), its checks not judged.
    #: Late steps a node may have: a count or a share of its steps (a step is late when it was skipped, started
    #: more than ``max_lateness`` after its release, or ended after its deadline).
    max_late_steps: int | str = "1%"
    #: A step that starts later than this after its release is late (default: the deadline).
    max_lateness: Duration | None = None
    #: Per node: ``{pid: {max_late_steps: 0, max_lateness: 200us}}`` (the rest as the run's).
    nodes: dict[str, NodeBudget] = {}
    # What the OS is asked for (each reported asked vs got; a refusal is a warning, the run goes on).
    #: Scheduling policy of the stepping thread (default: fifo when a priority is given, else other).
    policy: Literal["other", "fifo", "rr"] | None = None
    #: SCHED_FIFO/RR priority, 1-99 (cyclictest's -p 80 is a common choice; leave the top for the kernel).
    priority: Annotated[int, msgspec.Meta(ge=1, le=99)] | None = None
    #: CPUs the stepping thread may use: a list for every process, or per process group (``runner``: the
    #: runner's process, which hosts every node inproc; ``default``: the groups not named).
    cpus: list[int] | dict[str, list[int]] | None = None
    #: Lock all memory (mlockall: current and future), so that no step waits for a page to come back.
    mlock: bool = False
    #: Python's garbage collector: default; slack (frozen after setup, collected only in a step's slack);
    #: off (frozen after setup, no collection during the run unless a memory bound is passed).
    gc: Literal["default", "slack", "off"] = "default"
    #: A single step that runs longer than this ends the run as real time lost, naming the node (the
    #: watchdog; default: 1 s with a real-time policy, else the stall timeout).
    step_budget: Duration | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        _positive(self.speed, "speed")


class Outputs(_S, kw_only=True):
    #: Topics to record ("node/port" glob patterns). Checked and plotted signals are always recorded.
    #: Recording costs a few microseconds a sample: record less to run faster.
    record: list[str] = msgspec.field(default_factory=lambda: ["*"])
    #: Extra signals to plot besides the checked ones.
    plots: list[str] = []
    junit: bool = True
    report: bool = True


class Live(_S, kw_only=True):
    """The run served live over the Foxglove WebSocket protocol (as ``hil run --live``)."""

    #: HOST:PORT to listen on: loopback and a port the OS chooses unless given (another host only when asked).
    address: str = "127.0.0.1:0"
    #: Wall seconds to wait before the run starts for a client to subscribe (0: start at once).
    wait: Annotated[float, msgspec.Meta(ge=0, le=3600)] = 0.0
    #: PEM certificate and PKCS#8 key (files, relative to the scenario): serve wss:// only.
    tls_cert: str | None = None
    tls_key: str | None = None


class Sweep(_S, kw_only=True):
    """A sweep in full. The short form ``sweep: {path: [values], ...}`` means ``{params: {...}}``, crossed."""

    #: Document path -> values (``rig.nodes.pid.params.kp: [0.5, 0.8]``).
    params: dict[str, list[Any]] = {}
    #: ``cross``: every combination of the values; ``zip``: the i-th value of every path together.
    mode: Literal["cross", "zip"] = "cross"
    #: Runs per combination, each with its own seed (derived from the scenario's seed and the point).
    seeds: int = 1
    #: The check whose value the merged report plots against the swept parameters (default: the first).
    metric: str | None = None


class Scenario(_S, kw_only=True):
    name: str
    description: str = ""
    seed: Annotated[int, msgspec.Meta(ge=0, le=2**63 - 1)] = 0
    duration: Duration
    clock: Literal["virtual", "realtime"] = "virtual"
    layout: Literal["inproc", "procs"] = "inproc"
    realtime: RealTime = msgspec.field(default_factory=RealTime)
    #: Period of the timeline's signal sources (default: the fastest node's period).
    timeline_period: Duration | None = None
    #: Wall seconds a node may take for one virtual step before the run stops as stalled.
    stall_timeout: Annotated[float, msgspec.Meta(gt=0, le=86_400)] = 10.0
    rig: Rig
    wiring: list[str | Link] = []
    signals: dict[str, Signal] = {}
    timeline: list[Event] = []
    checks: list[Check] = []
    #: The default acceptance rule over many seeds of the checks without one of their own (a pass rate:
    #: a metric's bound belongs to its check); without it a check must pass on every seed.
    acceptance: Acceptance | None = None
    outputs: Outputs = msgspec.field(default_factory=Outputs)
    #: Serve the run live to Foxglove (see :class:`Live`); ``hil run --live`` does it for one run.
    live: Live | None = None
    #: Parameter sweep (see :class:`Sweep`): ``{path: [values]}`` crossed, or the full form; one run a point.
    sweep: dict[str, Any] = {}
    bus: BusConfig = msgspec.field(default_factory=BusConfig)
