"""Encode and decode payloads: JSON through msgspec, the same bytes on the bus and in the recording.

JSON because Foxglove and PlotJuggler open JSON-with-JSON-Schema MCAP channels without plugins, and
because msgspec writes floats in their shortest round-trip form, so a value crosses a process boundary
bit-exact. (A NaN becomes ``null``: a diverging signal shows up as a gap and a decode error.)
"""

from __future__ import annotations

import json
from functools import lru_cache

import msgspec

from hil.bus.schemas import Message

_encoder = msgspec.json.Encoder()
encode = _encoder.encode


@lru_cache(maxsize=None)
def decoder(schema: type[Message]) -> msgspec.json.Decoder:
    return msgspec.json.Decoder(schema)


def decode(schema: type[Message], data: bytes) -> Message:
    return decoder(schema).decode(data)


@lru_cache(maxsize=None)
def json_schema(schema: type[Message]) -> bytes:
    """The JSON Schema of a payload type, self-contained, as bytes for the MCAP schema record."""
    doc = msgspec.json.schema(schema)
    # msgspec puts the type under $defs and points at it; inline it so viewers see plain properties.
    ref = doc.get("$ref", "")
    if ref.startswith("#/$defs/"):
        defs = doc.pop("$defs")
        root = defs.pop(ref.split("/")[-1])
        doc = {**root, **({"$defs": defs} if defs else {})}
    return json.dumps(doc, sort_keys=True).encode()
