"""A wire as the engine runs it: fixed latency plus the faults the timeline schedules on it.

Sampled-data semantics: a sample published at ``t`` becomes visible at ``t + latency``, and never at the
publishing step itself (at least 1 ns later), so every consumer due at ``t`` sees the world as of before ``t``.
"""

from __future__ import annotations

from hil.bus import codec
from hil.bus.header import Header
from hil.bus.schemas import Message
from hil.faults import FaultOp
from hil.node import ORDER_SLOTS, InputPort


class LinkModel:
    __slots__ = ("name", "latency_ns", "faults", "port", "_last")

    def __init__(self, name: str, port: InputPort, latency_ns: int = 0, faults: list[FaultOp] | None = None):
        self.name, self.port, self.latency_ns = name, port, latency_ns
        self.faults = faults or []
        self._last: bytes | None = None  # the last payload delivered before any fault changed it (for freeze)

    def push(self, header: Header, data: Message | bytes) -> None:
        """``data``: the message object (in one process) or its JSON bytes (from another)."""
        if not self.faults:  # the common case, kept cheap
            self.port._pending.append((header[0] + (self.latency_ns or 1), header[1] * ORDER_SLOTS, header, data))
            return
        payload = data if type(data) is bytes else codec.encode(data)  # faults act on the wire's bytes
        deliveries = [(payload, self.latency_ns)]
        for op in self.faults:
            if op.active(header.t_ns):
                deliveries = op.apply(header.t_ns, deliveries, self._last)
        if not any(op.active(header.t_ns) for op in self.faults):
            self._last = payload
        for k, (data, latency) in enumerate(deliveries):
            self.port._deliver(header.t_ns + max(latency, 1), header.seq * ORDER_SLOTS + k, header, data)
