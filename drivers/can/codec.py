"""A DBC message's encode and decode, generated once per message: each signal one shift and mask of the payload
as an integer, the same bytes and values as cantools.

cantools packs a frame through bitstruct formats, dictionaries of raw values and a conversion object per
signal: 2-4 µs a frame, as much as the rest of a node's step. :func:`codec` writes, per message, a Python
function that does what those calls do for this message only (``int.from_bytes`` once, then per signal a
shift, a mask, a sign extension and the signal's scale and offset as cantools computes them) and compiles it.
The result is checked against cantools for every message of the shipped DBCs and for big-endian, signed,
scaled, offset and choice signals, both byte orders in one frame, CAN FD and extended IDs
(``tests/test_can_codec.py``).

Anything the generated code does not cover goes to cantools itself, so behaviour (errors included) stays
cantools': a message that is multiplexed, a container, or has a float signal is cantools' whole; per call, a payload of the wrong length, a value that is not an ``int`` or
a ``float`` (a choice name, a ``NamedSignalValue``), a missing or extra signal under ``strict``, a value
outside the signal's range (cantools' own check, with its tolerance), or a raw value that does not fit its
field go to ``message.encode`` / ``message.decode``, which then answers or raises as it always did.
"""

from __future__ import annotations

from typing import Any

from cantools.database.conversion import IdentityConversion, LinearConversion, LinearIntegerConversion

_PLAIN = (IdentityConversion, LinearConversion, LinearIntegerConversion)


class Codec:
    """``encode(values, strict=True) -> bytes`` and ``decode(data) -> {signal: value}`` (choices not decoded) of
    one DBC message; ``fast`` says whether generated code serves it or cantools does (see the module)."""

    __slots__ = ("message", "encode", "decode", "fast")

    def __init__(self, message: Any):
        self.message = message
        slow_encode, slow_decode = message.encode, message.decode
        plan = _plan(message)
        self.fast = plan is not None
        if plan is None:
            self.encode = lambda values, strict=True: slow_encode(values, strict=strict)
            self.decode = lambda data: slow_decode(data, decode_choices=False)
            return
        namespace: dict[str, Any] = {"_slow_encode": slow_encode, "_slow_decode": slow_decode,
                                     "_from_bytes": int.from_bytes, "_int": int, "_float": float,
                                     "_dict": dict, "_round": round, "_divmod": divmod}
        source = _source(message, plan, namespace)
        exec(compile(source, f"<codec {message.name}>", "exec"), namespace)  # noqa: S102 - our own generated code
        self.encode, self.decode = namespace["encode"], namespace["decode"]


def codec(message: Any) -> Codec:
    """The codec of a cantools message (generated code where it covers the message, else cantools')."""
    return Codec(message)


# --------------------------------------------------------------------------------------------------
# The plan: per signal, where its bits are and how its value converts
# --------------------------------------------------------------------------------------------------
class _Field:
    __slots__ = ("name", "word", "shift", "mask", "sign", "conversion", "lo", "hi")

    def __init__(self, signal: Any, length: int):
        self.name = signal.name
        n = signal.length
        if signal.byte_order == "little_endian":
            self.word, self.shift = "le", signal.start
        else:  # Motorola: the MSB at the network (big-endian) bit 8*(start//8) + 7 - start%8
            self.word, self.shift = "be", 8 * length - (8 * (signal.start // 8) + 7 - signal.start % 8) - n
        self.mask = (1 << n) - 1
        self.sign = 1 << (n - 1) if signal.is_signed else 0
        conversion = signal.conversion
        self.conversion = getattr(conversion, "_conversion", conversion)  # (choices: the numeric conversion inside)
        # cantools' strict range check, its tolerance included (Message._assert_signal_values_valid)
        tolerance = abs(conversion.scale) * 1e-6
        self.lo = None if signal.minimum is None else signal.minimum - tolerance
        self.hi = None if signal.maximum is None else signal.maximum + tolerance


def _plan(message: Any) -> list[_Field] | None:
    """The fields of a message the generated code covers, or None (cantools serves it whole)."""
    if message.is_container or message.is_multiplexed() or not message.signals:
        return None
    fields = []
    for s in message.signals:
        if s.is_float or s.length <= 0 or type(getattr(s.conversion, "_conversion", s.conversion)) not in _PLAIN:
            return None
        f = _Field(s, message.length)
        if f.shift < 0 or f.shift + s.length > 8 * message.length:
            return None
        fields.append(f)
    return fields


# --------------------------------------------------------------------------------------------------
# The generated source
# --------------------------------------------------------------------------------------------------
def _source(message: Any, plan: list[_Field], ns: dict[str, Any]) -> str:
    """The module text of ``decode(data)`` and ``encode(values, strict=True)``; constants go into ``ns``."""
    words = sorted({f.word for f in plan})
    return "\n".join(_decoder(message.length, plan, words, ns) + [""] + _encoder(message.length, plan, words, ns)) + "\n"


def _decoder(length: int, plan: list[_Field], words: list[str], ns: dict[str, Any]) -> list[str]:
    lines = ["def decode(data):", f"    if len(data) != {length}:",
             "        return _slow_decode(data, decode_choices=False)"]
    for w in words:
        lines.append(f"    {w} = _from_bytes(data, {'little' if w == 'le' else 'big'!r})")
    items = []
    for k, f in enumerate(plan):
        raw = f"r{k}"
        lines.append(f"    {raw} = {f.word} >> {f.shift} & {f.mask}" if f.shift else f"    {raw} = {f.word} & {f.mask}")
        if f.sign:
            lines.append(f"    {raw} -= ({raw} & {f.sign}) << 1")
        items.append(f"{f.name!r}: {_scaled(raw, f, k, ns)}")
    lines.append("    return {" + ", ".join(items) + "}")
    return lines


def _encoder(length: int, plan: list[_Field], words: list[str], ns: dict[str, Any]) -> list[str]:
    lines = ["def encode(values, strict=True):",
              "    if type(values) is not _dict or (strict and len(values) != %d):" % len(plan),
              "        return _slow_encode(values, strict=strict)", "    try:"]
    lines += [f"        v{k} = values[{f.name!r}]" for k, f in enumerate(plan)]
    lines += ["    except KeyError:", "        return _slow_encode(values, strict=strict)"]
    checks = []
    for k, f in enumerate(plan):
        v = f"v{k}"
        checks.append(f"(type({v}) is not _float and type({v}) is not _int)")
    lines.append("    if " + " or ".join(checks) + ":")
    lines.append("        return _slow_encode(values, strict=strict)")
    ranges = []
    for k, f in enumerate(plan):
        if f.lo is not None:
            ns[f"_lo{k}"] = f.lo
            ranges.append(f"not v{k} >= _lo{k}")
        if f.hi is not None:
            ns[f"_hi{k}"] = f.hi
            ranges.append(f"not v{k} <= _hi{k}")
    if ranges:  # (NaN fails every comparison: cantools decides)
        lines.append("    if strict and (" + " or ".join(ranges) + "):")
        lines.append("        return _slow_encode(values, strict=strict)")
    fits, parts = [], {w: [] for w in words}
    lines.append("    try:")
    for k, f in enumerate(plan):
        lines += ["    " + line for line in _raw_lines(f, k, ns)]
        lo, hi = (-f.sign, f.sign - 1) if f.sign else (0, f.mask)
        fits.append(f"not {lo} <= r{k} <= {hi}")
        term = f"(r{k} & {f.mask})" if f.sign else f"r{k}"
        parts[f.word].append(f"{term} << {f.shift}" if f.shift else term)
    lines += ["    except (ValueError, OverflowError, ZeroDivisionError):  # (NaN, infinity: cantools raises)",
              "        return _slow_encode(values, strict=strict)"]
    lines.append("    if " + " or ".join(fits) + ":  # (cantools raises its OverflowError)")
    lines.append("        return _slow_encode(values, strict=strict)")
    if words == ["le"]:
        lines.append(f"    return ({' | '.join(parts['le'])}).to_bytes({length}, 'little')")
    elif words == ["be"]:
        lines.append(f"    return ({' | '.join(parts['be'])}).to_bytes({length}, 'big')")
    else:  # both byte orders: the little-endian word's bytes read big-endian, as cantools joins them
        lines.append(f"    le = ({' | '.join(parts['le'])}).to_bytes({length}, 'little')")
        lines.append(f"    return (({' | '.join(parts['be'])}) | _from_bytes(le, 'big')).to_bytes({length}, 'big')")
    return lines


def _scaled(raw: str, f: _Field, k: int, ns: dict[str, Any]) -> str:
    """cantools' ``raw_to_scaled``: the raw integer, or ``raw * scale + offset`` with the conversion's own numbers."""
    c = f.conversion
    if type(c) is IdentityConversion:
        return raw
    ns[f"_sc{k}"], ns[f"_of{k}"] = c.scale, c.offset
    return f"{raw} * _sc{k} + _of{k}"


def _raw_lines(f: _Field, k: int, ns: dict[str, Any]) -> list[str]:
    """cantools' ``numeric_scaled_to_raw`` of value ``v<k>`` into ``r<k>``, per conversion type."""
    c, v, r = f.conversion, f"v{k}", f"r{k}"
    if type(c) is IdentityConversion:
        return [f"    {r} = _round({v})"]
    ns[f"_sc{k}"], ns[f"_of{k}"] = c.scale, c.offset
    if type(c) is LinearConversion:
        return [f"    {r} = _round(({v} - _of{k}) / _sc{k})"]
    # LinearIntegerConversion: exact when the scale divides the value ("avoid a loss of precision")
    return [f"    {r} = {v} - _of{k}", f"    q{k}, m{k} = _divmod({r}, _sc{k})",
            f"    {r} = _round(q{k} if m{k} == 0 else {r} / _sc{k})"]
