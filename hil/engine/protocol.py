"""What processes of one run say to each other over Zenoh (besides the samples themselves).

``@ack/<process>``: after each step (and once after start, as step ``t = -1``) a node sends one frame: the
samples it published in that step, and how far it is — the sequence number of each output and how many
out-of-bus messages it sent on each device, all cumulative -- and, in virtual time, those messages
themselves when the device's driver lets the engine carry them (``hil.node.Exchange.carry``: the CAN
frames of an emulated bus shared across processes). A process sends its nodes' acknowledgements
together (``Frame``): before it waits on anything, else every few ticks. A consumer in another process
steps at ``t`` once each producer has acknowledged its last step that ``t`` may see and the samples those
numbers name have arrived — no central grant, nothing depending on arrival order. ``done`` ends a node's
run (with an error, or real-time statistics).
``@ctl``: the runner's go (with the real-time start), stop and abort, and in virtual time how far it has
recorded (each time that moved half the lead window on: no node process steps more than the window beyond
it). ``@status/<node>``: what a node has been waiting on for a while, so that a stall names it.

Every frame is tagged with the run's secret (``hil.bus.auth``) and decoded into these typed structs before
anything acts on it; a frame that fails either is dropped and counted, never raised.
"""

from __future__ import annotations

from typing import Literal

import msgspec

STARTED = -1  # the time of the acknowledgement sent after start()


class Ack(msgspec.Struct, kw_only=True, omit_defaults=True):
    node: str
    t: int = STARTED
    #: The step's samples: (port, time ns, sequence, JSON payload as it is).
    samples: list[tuple[str, int, int, msgspec.Raw]] = []
    seqs: dict[str, int] = {}
    sent: dict[str, int] = {}
    #: Virtual time: what the step sent on each carried device (``Exchange.carried``: JSON its driver encoded).
    traffic: dict[str, msgspec.Raw] = {}
    done: bool = False
    error: str | None = None
    stall: bool = False
    stats: dict[str, float] | None = None
    #: With ``done``: the frames this process dropped (reason -> count), for the run's report.
    dropped: dict[str, int] = {}
    #: With ``done``, real time: what this process asked the OS for and got (``settings``), and ``warnings``.
    realtime: dict[str, list[str]] = {}


class Frame(msgspec.Struct, kw_only=True):
    """What one process says after a tick (``@ack/<process>``): the acknowledgements of its nodes that
    stepped — one put a tick, however many nodes and samples."""

    acks: list[Ack]


class Control(msgspec.Struct, kw_only=True, omit_defaults=True):
    op: Literal["go", "recorded", "stop", "abort"]
    #: Real time only: the wall-clock (epoch) ns at which simulated time 0 happens. Not the runner's monotonic
    #: clock, which means nothing on another machine; each process turns it into its own.
    t0_wall: int = 0
    #: With ``recorded`` (virtual time): the runner has recorded everything before and at this time (ns).
    t: int = 0


class Status(msgspec.Struct, kw_only=True):
    node: str
    t: int
    waiting: str


encode = msgspec.json.Encoder().encode
decode_frame = msgspec.json.Decoder(Frame).decode
decode_control = msgspec.json.Decoder(Control).decode
decode_status = msgspec.json.Decoder(Status).decode
