"""The scenario document: rig (devices and nodes), wiring, signals, timeline, checks, outputs, sweep.

Every struct forbids unknown fields, so a typo is an error with its path, not a silent default.
"""

from __future__ import annotations

from typing import Any, Literal

import msgspec

from hil.bus.session import BusConfig
from hil.checks.spec import Check
from hil.time.duration import Duration


class _S(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    pass


class Device(_S, kw_only=True):
    """One piece of hardware: exactly one of ``can``, ``mavlink``, ``fmu`` says what it is and where.

    ``emulated`` puts an emulated device in its place (speaking the same protocol); anything else names
    the real one — ``can: socketcan`` with a ``channel``, ``mavlink: "udpin:0.0.0.0:14540"``,
    ``fmu: plants/motor.fmu``. Swapping a device is this one line.
    """

    can: str | None = None
    mavlink: str | None = None
    fmu: str | None = None
    channel: str | None = None
    bitrate: int | None = None
    fd: bool = False
    #: Extra keyword arguments for the driver (python-can ``can.Bus(...)``, pymavlink connection).
    options: dict[str, Any] = {}

    @property
    def kind(self) -> str:
        kinds = [k for k in ("can", "mavlink", "fmu") if getattr(self, k) is not None]
        if len(kinds) != 1:
            raise ValueError("a device names exactly one of can, mavlink or fmu")
        return kinds[0]

    @property
    def emulated(self) -> bool:
        return getattr(self, self.kind) == "emulated"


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
    devices: dict[str, Device] = {}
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


class Fault(_S, kw_only=True):
    """A fault on the link into an input (``on: node/input``), active from the event's ``at`` to its ``until``."""

    on: str
    kind: Literal["delay", "jitter", "drop", "duplicate", "freeze", "noise", "bias"]
    #: delay: extra latency; jitter: the maximum extra latency (uniform); drop/duplicate: probability.
    delay: Duration = 0
    jitter: Duration = 0
    probability: float = 1.0
    #: noise: standard deviation; bias: the offset added. In the field's unit.
    std: float = 0.0
    bias: float = 0.0
    #: For noise, bias and freeze on structured payloads: which numeric field (default: every number).
    field: str | None = None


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


class RealTime(_S, kw_only=True):
    speed: float = 1.0
    #: What to do when a node misses its deadline: skip the missed steps, or run them late to catch up.
    overrun: Literal["skip", "catch_up"] = "skip"
    #: A step that ends later than this after its start counts as a deadline miss (default: the period).
    deadline: Duration | None = None
    #: Spin (busy-wait) this long before each deadline for precision. Default 300us in one process; 0 in the
    #: procs layout when there are more processes than CPUs (spinning processes would starve each other).
    spin: Duration | None = None


class Outputs(_S, kw_only=True):
    #: Topics to record ("node/port" glob patterns). Checked and plotted signals are always recorded.
    #: Recording costs a few microseconds a sample: record less to run faster.
    record: list[str] = msgspec.field(default_factory=lambda: ["*"])
    #: Extra signals to plot besides the checked ones.
    plots: list[str] = []
    junit: bool = True
    report: bool = True


class Scenario(_S, kw_only=True):
    name: str
    description: str = ""
    seed: int = 0
    duration: Duration
    clock: Literal["virtual", "realtime"] = "virtual"
    layout: Literal["inproc", "procs"] = "inproc"
    realtime: RealTime = msgspec.field(default_factory=RealTime)
    #: Period of the timeline's signal sources (default: the fastest node's period).
    timeline_period: Duration | None = None
    #: Wall seconds a node may take for one virtual step before the run stops as stalled.
    stall_timeout: float = 10.0
    rig: Rig
    wiring: list[str | Link] = []
    signals: dict[str, Signal] = {}
    timeline: list[Event] = []
    checks: list[Check] = []
    outputs: Outputs = msgspec.field(default_factory=Outputs)
    #: Parameter sweep: document path -> values; one run per combination.
    sweep: dict[str, list[Any]] = {}
    bus: BusConfig = msgspec.field(default_factory=BusConfig)
