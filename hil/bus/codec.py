"""Encode and decode payloads: JSON through msgspec, the same bytes on the bus and in the recording.

JSON because Foxglove and PlotJuggler open JSON-with-JSON-Schema MCAP channels without plugins, and
because msgspec writes floats in their shortest round-trip form, so a value crosses a process boundary
bit-exact. JSON has no NaN or infinity: msgspec writes them as ``null`` (a gap in a viewer's plot), and
a consumer decodes a ``null`` number back as NaN (:func:`decode`), so a diverging signal reaches its
consumers in every layout; what a node does with it is its own business.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache

import msgspec

from hil.bus.schemas import Message

_encoder = msgspec.json.Encoder()
encode = _encoder.encode


@lru_cache(maxsize=None)
def decoder(schema: type[Message]) -> msgspec.json.Decoder:
    return msgspec.json.Decoder(schema)


def decode(schema: type[Message], data: bytes) -> Message:
    """``data`` as ``schema``; a ``null`` where a number belongs (a NaN or an infinity) becomes NaN. The
    fast decoder first: only a payload it refuses takes the second look."""
    try:
        return decoder(schema).decode(data)
    except msgspec.ValidationError:
        doc = msgspec.json.decode(data)
        try:
            return msgspec.convert(_nan_for_null(doc), schema)
        except msgspec.ValidationError:
            pass
        raise


def _nan_for_null(obj):
    if obj is None:
        return math.nan
    if isinstance(obj, dict):
        return {k: _nan_for_null(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_nan_for_null(v) for v in obj]
    return obj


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
