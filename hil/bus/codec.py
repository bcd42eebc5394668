"""Encode and decode payloads: JSON through msgspec, the same bytes on the bus and in the recording.

JSON because Foxglove and PlotJuggler open JSON-with-JSON-Schema MCAP channels without plugins, and
because msgspec writes floats in their shortest round-trip form, so a value crosses a process boundary
bit-exact. JSON has no NaN or infinity: they are written as the strings ``"NaN"``, ``"Infinity"`` and
``"-Infinity"`` (JavaScript's spelling) and decoded back into floats, so a diverging signal reaches its
consumers as it was sent, in every layout; what a consumer does with it is the node's business.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache

import msgspec

from hil.bus.schemas import Message

_encoder = msgspec.json.Encoder()
_SPELLED = {math.inf: "Infinity", -math.inf: "-Infinity"}


def encode(msg: Message) -> bytes:
    data = _encoder.encode(msg)
    if b"null" in data:  # msgspec writes NaN and infinities as null (rare: only then the slow path)
        data = _encoder.encode(_spelled(msgspec.to_builtins(msg)))
    return data


def _spelled(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else ("NaN" if obj != obj else _SPELLED[obj])
    if isinstance(obj, dict):
        return {k: _spelled(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_spelled(v) for v in obj]
    return obj


@lru_cache(maxsize=None)
def decoder(schema: type[Message]) -> msgspec.json.Decoder:
    # Not strict: a float field takes "NaN", "Infinity" and "-Infinity" (see the module's docstring).
    return msgspec.json.Decoder(schema, strict=False)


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
