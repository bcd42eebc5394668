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


# -- the lean path: a message handed over as the object itself --------------------------------------------
# In one process a consumer gets the message object instead of its JSON when that object is exactly what
# decoding its JSON would give, so that no layout can tell the difference: every float a finite float
# (JSON has no NaN or infinity: they arrive as NaN through the bytes), every int an int, every container a
# list or dict of such. A schema of plain fields (numbers, strings, booleans) is checked field by field
# and handed over as it is; a schema with containers is converted by msgspec (what its decoder would
# accept, ints made floats, fresh containers, so that a producer filling the same list again next step
# does not change what was handed over) and its floats checked. Anything else (nested structs, tuples,
# sets, dates, a user's own types) keeps to the bytes.

_INT_MIN, _INT_MAX = -(1 << 63), (1 << 64) - 1  # what msgspec's JSON writes and reads as an integer


class _Unsupported(Exception):
    pass


def _finite_sum(values) -> bool:
    """Whether floats (known to be floats) are all finite: their sum is (an overflowing sum says no,
    and the caller takes the bytes, which is always right)."""
    s = sum(values, 0.0)
    return s - s == 0.0


def _constrained(t) -> bool:
    return any(getattr(t, a, None) is not None
               for a in ("gt", "ge", "lt", "le", "multiple_of", "min_length", "max_length", "pattern"))


def _atom(t, e: str) -> str | None:
    """The condition under which ``e`` holds a plain value of type ``t``; None when ``t`` is not plain."""
    mi = msgspec.inspect
    if _constrained(t):
        return None
    if isinstance(t, mi.FloatType):
        return f"(type({e}) is float and {e} - {e} == 0.0)"
    if isinstance(t, mi.IntType):
        return f"(type({e}) is int and _INT_MIN <= {e} <= _INT_MAX)"
    if isinstance(t, mi.BoolType):
        return f"(type({e}) is bool)"
    if isinstance(t, mi.StrType):
        return f"(type({e}) is str)"
    if isinstance(t, mi.NoneType):
        return f"({e} is None)"
    if isinstance(t, mi.UnionType):
        parts = [_atom(u, e) for u in t.types]
        return None if None in parts else "(" + " or ".join(parts) + ")"
    return None


def _has_float(t) -> bool:
    mi = msgspec.inspect
    if isinstance(t, mi.FloatType):
        return True
    if isinstance(t, mi.UnionType):
        return any(_has_float(u) for u in t.types)
    if isinstance(t, mi.ListType):
        return _has_float(t.item_type)
    if isinstance(t, mi.DictType):
        return _has_float(t.value_type)
    return False


def _finite(t, e: str, ind: int, lines: list[str], names) -> None:
    """Statements returning None when a float under ``e`` (converted, so of type ``t``) is not finite."""
    mi = msgspec.inspect
    pad = "    " * ind
    if _constrained(t) or not isinstance(t, (mi.FloatType, mi.IntType, mi.BoolType, mi.StrType, mi.NoneType,
                                              mi.UnionType, mi.ListType, mi.DictType)):
        raise _Unsupported(type(t).__name__)
    if isinstance(t, mi.DictType) and not isinstance(t.key_type, mi.StrType):
        raise _Unsupported("a dict key that is not a string")
    if isinstance(t, mi.UnionType) and any(_atom(u, "_") is None for u in t.types):
        raise _Unsupported("a union with a container")
    if not _has_float(t):
        return
    if isinstance(t, mi.FloatType):
        lines.append(f"{pad}if {e} - {e} != 0.0: return None")
    elif isinstance(t, mi.UnionType):
        lines.append(f"{pad}if type({e}) is float and {e} - {e} != 0.0: return None")
    else:
        items = e if isinstance(t, mi.ListType) else f"{e}.values()"
        item_t = t.item_type if isinstance(t, mi.ListType) else t.value_type
        if isinstance(item_t, mi.FloatType):
            lines.append(f"{pad}if not _finite_sum({items}): return None")
        else:
            x = next(names)
            lines.append(f"{pad}for {x} in {items}:")
            _finite(item_t, x, ind + 1, lines, names)


@lru_cache(maxsize=None)
def lean(schema: type[Message]):
    """``lean(schema)(msg)``: what a consumer in this process may be handed for ``msg`` instead of its JSON --
    ``msg`` itself, or its converted copy -- or None when only the bytes give what another process would
    decode (a NaN or an infinity, an int where a float belongs, a type not checked here)."""
    try:
        info = msgspec.inspect.type_info(schema)
    except Exception:  # (a type msgspec cannot describe: its own encode and decode will say so)
        return _never
    if not isinstance(info, msgspec.inspect.StructType) or info.array_like or info.tag_field is not None:
        return _never
    fields = [(f.name, f.type, _atom(f.type, f"m.{f.name}")) for f in info.fields]
    env = {"S": schema, "_INT_MIN": _INT_MIN, "_INT_MAX": _INT_MAX, "_finite_sum": _finite_sum,
           "_convert": msgspec.convert, "_asdict": msgspec.structs.asdict, "_Invalid": msgspec.ValidationError}
    if all(cond is not None for _, _, cond in fields):  # plain fields: the message as it is
        body = [f"    if not {cond}: return None" for _, _, cond in fields] + ["    return m"]
    else:
        body = ["    try:", "        c = _convert(_asdict(m), S)", "    except _Invalid:", "        return None"]
        names = (f"x{i}" for i in range(1000))
        try:
            for name, t, _ in fields:
                _finite(t, f"c.{name}", 1, body, names)
        except _Unsupported:
            return _never
        body.append("    return c")
    src = "def lean(m):\n" + "\n".join(body) + "\n"
    exec(compile(src, f"<hil.bus.codec.lean {schema.__qualname__}>", "exec"), env)
    return env["lean"]


def _never(msg: Message) -> None:
    return None
