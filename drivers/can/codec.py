"""A DBC message's encode and decode from a plan made once per message: each signal one shift and mask of the
payload as an integer, the same bytes and values as cantools.

cantools packs a frame through bitstruct formats, dictionaries of raw values and a conversion object per
signal: 2-4 µs a frame, as much as the rest of a node's step. :class:`Codec` does what those calls do for one
message: ``int.from_bytes`` once, then per signal (its :class:`_Field`) a shift, a mask, a sign extension and
the signal's scale and offset as cantools computes them. Compiled (setup.py), the fields are C structs and the
loop C (``codec.pxd``). The result is checked against cantools for every message of the shipped DBCs and for
big-endian, signed, scaled, offset and choice signals, both byte orders in one frame, CAN FD and extended IDs
(``tests/test_can_codec.py``).

Anything the plan does not cover goes to cantools itself, so behaviour (errors included) stays cantools': a
message that is multiplexed, a container, or has a float signal is cantools' whole; per call, a payload of the
wrong length, a value that is not an ``int`` or a ``float`` (a choice name, a ``NamedSignalValue``), a missing
or extra signal under ``strict``, a value outside the signal's range (cantools' own check, with its
tolerance), or a raw value that does not fit its field go to ``message.encode`` / ``message.decode``, which
then answers or raises as it always did.
"""

from __future__ import annotations

from typing import Any

from cantools.database.conversion import IdentityConversion, LinearConversion, LinearIntegerConversion

_PLAIN = (IdentityConversion, LinearConversion, LinearIntegerConversion)
#: A field's conversion (``_Field.kind``): cantools' ``IdentityConversion``, ``LinearConversion``,
#: ``LinearIntegerConversion``.
IDENTITY, LINEAR, LINEAR_INTEGER = 0, 1, 2
_from_bytes, _to_bytes = int.from_bytes, int.to_bytes  # (module globals: no method lookup a frame)


class Codec:
    """``encode(values, strict=True) -> bytes`` and ``decode(data) -> {signal: value}`` (choices not decoded) of
    one DBC message; ``fast`` says whether its plan serves it or cantools does (see the module)."""

    __slots__ = ("message", "fast", "length", "fields", "le", "be", "_slow_encode", "_slow_decode")

    def __init__(self, message: Any):
        self.message = message
        self._slow_encode, self._slow_decode = message.encode, message.decode
        plan = _plan(message)
        self.fast = plan is not None
        self.fields = tuple(plan or ())
        self.length = message.length
        self.le = any(not f.be for f in self.fields)  # (the words the fields are in)
        self.be = any(f.be for f in self.fields)

    def decode(self, data: bytes) -> dict[str, Any]:
        if not self.fast or len(data) != self.length:
            return self._slow_decode(data, decode_choices=False)
        le = _from_bytes(data, "little") if self.le else 0
        be = _from_bytes(data, "big") if self.be else 0
        out = {}
        for f in self.fields:
            raw = ((be if f.be else le) >> f.shift) & f.mask
            if f.sign:
                raw -= (raw & f.sign) << 1
            out[f.name] = raw if f.kind == IDENTITY else raw * f.scale + f.offset
        return out

    def encode(self, values: dict[str, Any], strict: bool = True) -> bytes:
        fields = self.fields
        if not self.fast or type(values) is not dict or (strict and len(values) != len(fields)):
            return self._slow_encode(values, strict=strict)
        given: dict = values
        le = be = 0
        for f in fields:  # (any value the plan does not take: cantools, from the start)
            v = given.get(f.name, given)
            if v is given or (type(v) is not float and type(v) is not int):
                return self._slow_encode(values, strict=strict)
            if strict and ((f.lo is not None and not v >= f.lo) or (f.hi is not None and not v <= f.hi)):
                return self._slow_encode(values, strict=strict)
            try:
                raw = f.raw(v)
            except (ValueError, OverflowError, ZeroDivisionError):  # (NaN, infinity: cantools raises)
                return self._slow_encode(values, strict=strict)
            if not f.raw_lo <= raw <= f.raw_hi:  # (cantools raises its OverflowError)
                return self._slow_encode(values, strict=strict)
            if f.sign:
                raw &= f.mask
            if f.be:
                be |= raw << f.shift
            else:
                le |= raw << f.shift
        if not self.be:
            return _to_bytes(le, self.length, "little")
        if self.le:  # both byte orders: the little-endian word's bytes read big-endian, as cantools joins them
            be |= _from_bytes(_to_bytes(le, self.length, "little"), "big")
        return _to_bytes(be, self.length, "big")


def codec(message: Any) -> Codec:
    """The codec of a cantools message (its plan where it covers the message, else cantools')."""
    return Codec(message)


# --------------------------------------------------------------------------------------------------
# The plan: per signal, where its bits are and how its value converts
# --------------------------------------------------------------------------------------------------
class _Field:
    """One signal: where its bits are (``be``: in the big-endian word, at ``shift``, ``mask`` wide, ``sign`` its
    sign bit or 0), how its value converts (``kind``, ``scale``, ``offset``), cantools' range (``lo``/``hi``,
    with its tolerance) and what raw values fit (``raw_lo``/``raw_hi``)."""

    __slots__ = ("name", "be", "shift", "mask", "sign", "kind", "scale", "offset", "lo", "hi", "raw_lo", "raw_hi")

    def __init__(self, signal: Any, length: int):
        self.name = signal.name
        n = signal.length
        self.be = signal.byte_order != "little_endian"
        if self.be:  # Motorola: the MSB at the network (big-endian) bit 8*(start//8) + 7 - start%8
            self.shift = 8 * length - (8 * (signal.start // 8) + 7 - signal.start % 8) - n
        else:
            self.shift = signal.start
        self.mask = (1 << n) - 1
        self.sign = 1 << (n - 1) if signal.is_signed else 0
        self.raw_lo, self.raw_hi = (-self.sign, self.sign - 1) if self.sign else (0, self.mask)
        conversion = signal.conversion
        c = getattr(conversion, "_conversion", conversion)  # (choices: the numeric conversion inside)
        self.kind = IDENTITY if type(c) is IdentityConversion else LINEAR if type(c) is LinearConversion else LINEAR_INTEGER
        self.scale, self.offset = (c.scale, c.offset) if self.kind != IDENTITY else (1, 0)
        # cantools' strict range check, its tolerance included (Message._assert_signal_values_valid)
        tolerance = abs(conversion.scale) * 1e-6
        self.lo = None if signal.minimum is None else signal.minimum - tolerance
        self.hi = None if signal.maximum is None else signal.maximum + tolerance

    def raw(self, v: Any) -> int:
        """cantools' ``numeric_scaled_to_raw`` of an int or float ``v``, per conversion (``round`` of an int
        is the int itself)."""
        if self.kind == IDENTITY:
            return v if type(v) is int else round(v)
        if self.kind == LINEAR:
            return round((v - self.offset) / self.scale)
        # LinearIntegerConversion: exact when the scale divides the value ("avoid a loss of precision")
        r = v - self.offset
        q, m = divmod(r, self.scale)
        return round(q if m == 0 else r / self.scale)


def _plan(message: Any) -> list[_Field] | None:
    """The fields of a message the plan covers, or None (cantools serves it whole)."""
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
