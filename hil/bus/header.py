"""The header every sample carries, packed into the Zenoh attachment: simulated time, sequence, source."""

from __future__ import annotations

import struct
from functools import partial
from typing import NamedTuple

_FMT = struct.Struct("<qQ")  # time ns (int64), sequence (uint64); the source node's name follows, UTF-8


class Header(NamedTuple):
    t_ns: int
    seq: int
    source: str

    def pack(self) -> bytes:
        return _FMT.pack(self.t_ns, self.seq) + self.source.encode()

    @classmethod
    def unpack(cls, data: bytes) -> "Header":
        if len(data) < _FMT.size:
            raise ValueError(f"sample header too short ({len(data)} bytes)")
        t_ns, seq = _FMT.unpack_from(data)
        return cls(t_ns, seq, data[_FMT.size :].decode())


#: ``Header`` of a ``(t_ns, seq, source)`` tuple without NamedTuple's Python-level ``__new__``. Still ~5x the
#: plain tuple (a tuple subclass is allocated and filled apart), so a sample's stamp stays a plain tuple until
#: a consumer is handed the sample (``hil.engine.local``).
header_of = partial(tuple.__new__, Header)
