"""The lockstep protocol between the runner and node processes, in virtual time.

The runner grants a step (``@step/<node>``) with, per input, the sequence number the node must hold before
stepping (the last one its source acknowledged), and per device how much out-of-bus traffic the others
sent. The node steps once it holds them, publishes, and acknowledges (``@ack/<node>``) with the sequence
numbers it published. Nothing depends on the order in which samples arrive.
"""

from __future__ import annotations

import msgspec


class Grant(msgspec.Struct, kw_only=True, omit_defaults=True):
    op: str  # "start" | "step" | "stop" | "abort"
    t: int = 0
    expect: dict[str, int] = {}
    others: dict[str, int] = {}
    #: Real time only: the monotonic ns at which simulated time 0 happens (same clock on one machine).
    t0_wall: int = 0


class Ack(msgspec.Struct, kw_only=True, omit_defaults=True):
    node: str
    op: str
    t: int = 0
    seqs: dict[str, int] = {}
    sent: dict[str, int] = {}
    error: str | None = None
    stall: bool = False
    stats: dict[str, float] | None = None
    #: Outputs declared since setup (e.g. by ``Node.log``): name -> [schema, unit].
    ports: dict[str, list[str]] = {}


class Status(msgspec.Struct, kw_only=True):
    node: str
    t: int
    waiting: str


encode = msgspec.json.Encoder().encode
decode_grant = msgspec.json.Decoder(Grant).decode
decode_ack = msgspec.json.Decoder(Ack).decode
decode_status = msgspec.json.Decoder(Status).decode
