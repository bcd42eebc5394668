"""MAVLink 2 frames of the common dialect packed and decoded by a plan made once per message, not by
pymavlink's generic path: the same bytes and the same message objects, for a fraction of the Python.

pymavlink's ``pack`` builds a header object, concatenates byte arrays and checks the protocol version on
every message; its ``decode`` slices, pads, re-orders the fields by loops over the message's metadata and
calls the message's ``__init__``. Here each message class gets, at first use, two functions generated from
that same metadata (``ordered_fieldnames``, ``orders``, ``lengths``, ``array_lengths``, ``native_format``,
``crc_extra``): the payload's values in wire order, read exactly as the class's own ``pack`` reads them, and
the fields from the unpacked payload, in the order and shape its ``decode`` gives them. Around them the frame
is what pymavlink makes: MAVLink 2 header, trailing zeros of the payload truncated (at least one byte kept),
CRC-16/MCRF4XX with the CRC extra, and the signature (link id, 48-bit timestamp, the first 6 bytes of
SHA-256 over key and frame) when the connection signs outgoing messages. A message object after :func:`pack`
and one from :func:`decode` carry the attributes pymavlink's would (``tests/test_mavlink_codec.py`` checks
every message of the dialect field for field and byte for byte against pymavlink). :func:`pack_fields` frames
a message from its constructor's arguments without making the object (a sender that keeps only the bytes:
the telemetry streams), the same frame as the object's.

pymavlink stays the path for everything else: :func:`decode` answers None (the caller then uses pymavlink's
``decode``) for a signed frame or a connection with a signing key (pymavlink checks the signature, its replay
window and the unsigned callback), an unknown message id and a frame whose CRC does not match (pymavlink
words the error); :func:`pack` falls back to the message's own ``pack`` for a message it has no plan for
and when a field does not fit (pymavlink raises its error). Without ``fastcrc`` (pymavlink's C CRC) or with
``MAV_IGNORE_CRC`` set, pymavlink does all of it (:data:`ENABLED`).
"""

from __future__ import annotations

import hashlib
import inspect
import struct
from typing import Any, Callable

from pymavlink.dialects.v20 import common as M

_crc16 = M.mcrf4xx  # fastcrc's C function (None without it)
#: Whether the planned path runs (else pymavlink's pack and decode do everything).
ENABLED = _crc16 is not None and not M.MAVLINK_IGNORE_CRC
_HEADER = struct.Struct("<BBBBBBBHB")  # what MAVLink_header.pack writes for MAVLink 2
_CRC = struct.Struct("<H")
_SIGN = struct.Struct("<BQ")
_MAGIC = M.PROTOCOL_MARKER_V2
_SIGNED = M.MAVLINK_IFLAG_SIGNED
_Header = M.MAVLink_header


class Plan:
    """One message class's codec: ``values(msg)`` (the payload's values in wire order, for ``struct.pack``)
    and ``fields(t)`` (the unpacked tuple as the fields in ``fieldnames`` order, as pymavlink's ``decode``
    shapes them); ``plain``: no string field, so a decoded object is made without its ``__init__``
(``make``)."""

    __slots__ = ("cls", "mid", "extra", "struct", "size", "values", "fields", "make", "plain", "_payload")

    def __init__(self, cls: type):
        self.cls, self.mid, self.extra = cls, cls.id, bytes((cls.crc_extra,))  # (the byte the CRC ends on)
        self.struct, self.size = cls.unpacker, cls.unpacker.size
        self.values, self.fields = _values_function(cls), _fields_function(cls)
        self.plain = "c" not in cls.native_format.decode()[1:]
        #: ``t -> message`` for a plain message: the object filled in as its ``__init__`` would fill it
        self.make = _make_function(cls) if self.plain else None
        self._payload: Callable[..., bytes] | None = None

    @property
    def payload(self) -> Callable[..., bytes]:
        """``(*fields) -> bytes`` for a plain message: the payload (not yet truncated) of ``cls(*fields)``,
        the constructor's arguments and defaults taken as its ``__init__`` takes them (made at first use)."""
        if self._payload is None:
            self._payload = _payload_function(self.cls)
        return self._payload


def _values_function(cls: type) -> Callable[[Any], tuple]:
    """``msg -> tuple``: the payload's values as the class's ``pack`` reads them (a char array its raw bytes
    ``_<name>_raw``, a numeric array element by element, a scalar its attribute)."""
    chars = cls.native_format.decode()[1:]
    parts = []
    for name, ch, n in zip(cls.ordered_fieldnames, chars, cls.array_lengths):
        if ch == "c":
            parts.append(f"m._{name}_raw")
        elif n:
            parts.extend(f"m.{name}[{i}]" for i in range(n))
        else:
            parts.append(f"m.{name}")
    return _compile(f"lambda m: ({', '.join(parts)},)")


def _fields_function(cls: type) -> Callable[[tuple], tuple]:
    """``t -> tuple``: the unpacked payload as the fields in ``fieldnames`` order: an array as a list of its
    elements, a string with its trailing NULs stripped (pymavlink's ``decode``, worked out once)."""
    return _compile(f"lambda t: ({', '.join(_fields(cls))},)")


def _fields(cls: type) -> list[str]:
    """The expressions of the fields (``fieldnames`` order) over the unpacked payload ``t``: an array as a list
    of its elements, a string with its trailing NULs stripped (pymavlink's ``decode``, worked out once)."""
    lengths = cls.lengths
    zero = cls.unpacker.unpack(bytes(cls.unpacker.size))  # (which elements are bytes: the char arrays)
    parts = []
    for order in cls.orders:
        n, tip = lengths[order], sum(lengths[:order])
        if n != 1:
            parts.append(f"list(t[{tip}:{tip + n}])")
        elif isinstance(zero[tip], bytes):
            parts.append(f"t[{tip}].rstrip(b'\\x00')")
        else:
            parts.append(f"t[{tip}]")
    return parts


def _make_function(cls: type) -> Callable[..., Any]:
    """``(t, data, crc) -> message`` for a good unsigned MAVLink 2 frame ``data`` whose payload unpacked to ``t``:
    a new object of ``cls`` and its header, made without their ``__init__``, whose attributes are what
    ``MAVLink_message.__init__``, the class's ``__init__`` and pymavlink's ``decode`` leave on them, stored in
    their order (so ``vars`` lists them as pymavlink's: the instance's shared keys, no dict of its own)."""
    head = {"mlen": "data[1]", "seq": "data[4]", "srcSystem": "data[5]", "srcComponent": "data[6]",
            "msgId": repr(cls.id), "incompat_flags": "0", "compat_flags": "data[3]"}  # (MAVLink_header's order)
    base = {"_header": "h", "_payload": "buf[6:-2]", "_msgbuf": "buf", "_crc": "crc", "_fieldnames": "names",
            "_type": repr(cls.msgname), "_signed": "False", "_link_id": "None", "_instances": "None",
            "_instance_field": repr(cls.instance_field), "_instance_offset": repr(cls.instance_offset)}
    lines = ["h = new(Header)", *(f"h.{k} = {v}" for k, v in head.items()), "buf = bytearray(data)", "m = new(cls)",
             *(f"m.{k} = {v}" for k, v in base.items()),  # ("_payload": pymavlink's slice, from byte 6)
             *(f"m.{name} = {value}" for name, value in zip(cls.fieldnames, _fields(cls))), "return m"]
    source = "def make(t, data, crc):\n" + "".join(f"    {line}\n" for line in lines)
    scope = {"new": object.__new__, "cls": cls, "Header": _Header, "names": cls.fieldnames}
    exec(compile(source, f"<mavlink codec {cls.msgname}>", "exec"), scope)  # (from pymavlink's metadata only)
    return scope["make"]


def _payload_function(cls: type) -> Callable[..., bytes]:
    """``(*fields) -> bytes``: the arguments of the class's ``__init__`` (its names, order and defaults) packed
    in wire order, as its ``pack`` packs what ``__init__`` stored (a plain message's ``__init__`` stores its
    arguments as they are: a numeric array element by element)."""
    params = list(inspect.signature(cls.__init__).parameters.values())[1:]
    if [p.name for p in params] != list(cls.fieldnames):
        raise TypeError(f"{cls.msgname}: __init__ does not take its fields in order")  # (never in pymavlink's)
    scope: dict[str, Any] = {"pack": cls.unpacker.pack}
    names = []
    for p in params:
        if p.default is inspect.Parameter.empty:
            names.append(p.name)
        else:
            scope[f"_default_{p.name}"] = p.default
            names.append(f"{p.name}=_default_{p.name}")
    wire = []
    for name, n in zip(cls.ordered_fieldnames, cls.array_lengths):
        if n:
            wire.extend(f"{name}[{i}]" for i in range(n))
        else:
            wire.append(name)
    source = f"def payload({', '.join(names)}):\n    return pack({', '.join(wire)})\n"
    exec(compile(source, f"<mavlink codec {cls.msgname} payload>", "exec"), scope)  # (pymavlink's metadata only)
    return scope["payload"]


def _compile(source: str) -> Callable:
    return eval(compile(source, "<mavlink codec>", "eval"), {})  # (generated from pymavlink's metadata only)


_PLANS: dict[type, Plan] = {}
_BY_ID: dict[int, Plan | None] = {}


def _dialect_plan(cls: type) -> Plan | None:
    """The plan of a message class of this dialect (made at first use); None for any other class, or when the
    planned path is off (:data:`ENABLED`)."""
    if not ENABLED or M.mavlink_map.get(getattr(cls, "id", None)) is not cls:
        return None
    return plan_of(cls)


def plan_of(cls: type) -> Plan:
    plan = _PLANS.get(cls)
    if plan is None:
        plan = _PLANS[cls] = Plan(cls)
    return plan


def _plan_by_id(mid: int) -> Plan | None:
    try:
        return _BY_ID[mid]
    except KeyError:
        cls = M.mavlink_map.get(mid)
        plan = _BY_ID[mid] = plan_of(cls) if cls is not None else None
        return plan


def pack(msg: Any, mav: Any) -> bytes:
    """``msg.pack(mav)`` (MAVLink 2): the same frame, and the message's ``_payload``, ``_header``,
    ``_msgbuf`` and ``_crc`` set as pymavlink sets them; the signing timestamp advanced when signed."""
    cls = type(msg)
    plan = _PLANS.get(cls) or _dialect_plan(cls)
    if plan is None:
        return msg.pack(mav)  # (not a message of this dialect: pymavlink's)
    try:
        payload = plan.struct.pack(*plan.values(msg))
    except Exception:
        return msg.pack(mav)  # (a value that does not fit: pymavlink's own error)
    stripped = payload.rstrip(b"\x00") or payload[:1]  # MAVLink 2 drops trailing zeros, keeps one byte
    signing = mav.signing
    flags = _SIGNED if signing.sign_outgoing else 0
    mid, n = plan.mid, len(stripped)
    head = _HEADER.pack(_MAGIC, n, flags, 0, mav.seq, mav.srcSystem, mav.srcComponent, mid & 0xFFFF, mid >> 16)
    frame = head + stripped
    crc = _crc16(frame[1:] + plan.extra, 0xFFFF)
    frame += _CRC.pack(crc)
    if flags:
        frame += _SIGN.pack(signing.link_id, signing.timestamp)[:7]
        frame += hashlib.sha256(signing.secret_key + frame).digest()[:6]
        signing.timestamp += 1
    msg._payload = stripped
    msg._header = _Header(mid, flags, 0, n, mav.seq, mav.srcSystem, mav.srcComponent)
    msg._msgbuf = bytearray(frame)
    msg._crc = crc
    return frame


def pack_fields(cls: type, fields: tuple, mav: Any) -> bytes | None:
    """``codec.pack(cls(*fields), mav)`` without the message object (a sender that only wants the frame): the
    same bytes, for a plain message of the dialect on a connection that does not sign. None for anything else,
    and for a value that does not fit (the caller then makes the message and packs it: pymavlink's error)."""
    plan = _PLANS.get(cls) or _dialect_plan(cls)
    if plan is None or not plan.plain or mav.signing.sign_outgoing:
        return None
    try:
        payload = plan.payload(*fields)
    except Exception:
        return None
    stripped = payload.rstrip(b"\x00") or payload[:1]
    mid = plan.mid
    frame = _HEADER.pack(_MAGIC, len(stripped), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent, mid & 0xFFFF,
                         mid >> 16) + stripped
    return frame + _CRC.pack(_crc16(frame[1:] + plan.extra, 0xFFFF))


def decode(mav: Any, data: bytes) -> Any:
    """``mav.decode(bytearray(data))`` for one unsigned MAVLink 2 frame of a known message whose length and
    CRC are right, on a connection without a signing key: the message object pymavlink would make. None for
    anything else (the caller then asks pymavlink, which decodes it or words the error)."""
    if not ENABLED or len(data) < 12 or data[0] != _MAGIC or data[2] or mav.signing.secret_key is not None:
        return None
    mlen, mid = data[1], data[7] | (data[8] << 8) | (data[9] << 16)
    if len(data) != mlen + 12:
        return None
    plan = _BY_ID[mid] if mid in _BY_ID else _plan_by_id(mid)
    if plan is None:
        return None
    crc = data[-2] | (data[-1] << 8)
    if _crc16(data[1:-2] + plan.extra, 0xFFFF) != crc:
        return None
    body, size = data[10:-2], plan.size
    if mlen < size:
        body += bytes(size - mlen)  # MAVLink 2's truncated trailing zeros put back
    elif mlen > size:
        body = body[:size]
    t = plan.struct.unpack(body)
    make = plan.make
    if make is not None:
        return make(t, data, crc)
    m = plan.cls(*plan.fields(t))  # (a string: its __init__ decodes it)
    msgbuf = bytearray(data)
    m._msgbuf = msgbuf
    m._payload = msgbuf[6:-2]  # (pymavlink's slice: from byte 6 of a MAVLink 2 frame)
    m._crc = crc
    m._header = _Header(mid, 0, data[3], mlen, data[4], data[5], data[6])
    return m
