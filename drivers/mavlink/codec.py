"""MAVLink 2 frames of the common dialect packed and decoded by a plan made once per message, not by
pymavlink's generic path: the same bytes and the same message objects, for a fraction of the Python.

pymavlink's ``pack`` builds a header object, concatenates byte arrays and checks the protocol version on
every message; its ``decode`` slices, pads, re-orders the fields by loops over the message's metadata and
calls the message's ``__init__``. Here each message class gets, at first use, a :class:`Plan` worked out from
that same metadata (``ordered_fieldnames``, ``orders``, ``lengths``, ``array_lengths``, ``native_format``,
``crc_extra``) without generating code (compiling source at run time cost more than a whole run's packing of a
rarely sent message): one ``struct`` for header and payload, getters of the payload's values in wire order,
read exactly as the class's own ``pack`` reads them, and of the fields from the unpacked payload, in the order
and shape its ``decode`` gives them. Around them the frame is what pymavlink makes: MAVLink 2 header, trailing
zeros of the payload truncated (at least one byte kept), CRC-16/MCRF4XX with the CRC extra, and the signature
(link id, 48-bit timestamp, the first 6 bytes of SHA-256 over key and frame) when the connection signs outgoing
messages. A message object after :func:`pack` and one from :func:`decode` carry the attributes pymavlink's
would, in its order (``tests/test_mavlink_codec.py`` checks every message of the dialect field for field and
byte for byte against pymavlink). :func:`pack_fields` frames a message from its constructor's arguments without
making the object (a sender that keeps only the bytes: the telemetry streams), the same frame as the object's.
Compiled (setup.py's HOT, with ``codec.pxd``), the plan is an extension type and the frame's bytes and CRC
C values.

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
import operator
import struct
from typing import Any, Callable

from pymavlink.dialects.v20 import common as M

try:
    import cython
except ImportError:  # (pure Python without Cython installed)
    COMPILED = False
else:  # (compiled, Cython's compile-time constant; as Python, its shadow module's False)
    COMPILED = cython.compiled

_crc16 = M.mcrf4xx  # fastcrc's C function (None without it)
#: Whether the planned path runs (else pymavlink's pack and decode do everything).
ENABLED = _crc16 is not None and not M.MAVLINK_IGNORE_CRC
_HEAD = "<BBBBBBBHB"  # what MAVLink_header.pack writes for MAVLink 2, before the payload
_CRC = struct.Struct("<H")
_SIGN = struct.Struct("<BQ")
_MAGIC = M.PROTOCOL_MARKER_V2
_SIGNED = M.MAVLINK_IFLAG_SIGNED
_Header = M.MAVLink_header
_new = object.__new__
_NO_DEFAULT = inspect.Parameter.empty
#: Decodes of a plain message after which its ``make`` is generated and compiled: a function of its own makes the
#: object a third faster than the plan's loops (~1.5 M instructions to compile it: frequent messages only).
GENERATE_AFTER = 200


class Plan:
    """One message class's codec, worked out once from pymavlink's metadata (no code generated): ``frame``
    packs the header and the whole payload in one call; ``wire``/``arrays`` take the payload's values from
    an object as its ``pack`` reads them, ``order`` from its constructor's arguments; ``parts``/``picks``
    shape the unpacked payload into the fields as its ``decode`` does. ``plain``: no string field (a decoded object is made
    without its ``__init__``; a frame can be made from the constructor's arguments)."""

    __slots__ = ("cls", "mid", "extra", "struct", "size", "frame", "plain", "wire", "arrays", "order", "direct",
                 "nfields", "defaults", "parts", "picks", "names", "msgname", "instance_field", "instance_offset",
                 "make", "decoded")

    def __init__(self, cls: type):
        self.cls, self.mid, self.extra = cls, cls.id, cls.crc_extra  # (the byte the CRC ends on)
        self.struct, self.size = cls.unpacker, cls.unpacker.size
        self.frame = struct.Struct(_HEAD + cls.unpacker.format[1:])
        chars = cls.native_format.decode()[1:]
        self.plain = "c" not in chars
        lengths = [0 if ch == "c" else n for ch, n in zip(chars, cls.array_lengths)]  # (a char array: its raw bytes)
        self.wire = operator.attrgetter(*[f"_{f}_raw" if ch == "c" else f
                                          for f, ch in zip(cls.ordered_fieldnames, chars)], "_type")
        self.arrays = tuple(lengths) if any(lengths) else None
        index = [cls.fieldnames.index(f) for f in cls.ordered_fieldnames]
        self.order = operator.itemgetter(*index, 0)  # (one more: a tuple even of one field)
        self.direct = self.arrays is None and index == list(range(len(index)))
        self.nfields = len(cls.fieldnames)
        self.defaults = _defaults(cls)
        self.parts, self.picks = _parts(cls)
        self.names, self.msgname = cls.fieldnames, cls.msgname
        self.instance_field, self.instance_offset = cls.instance_field, cls.instance_offset
        self.make: Callable[..., Any] | None = None  # (t, data, crc) -> message, once frequent (GENERATE_AFTER)
        self.decoded = 0


def _defaults(cls: type) -> tuple:
    """The constructor's defaults by field (``_NO_DEFAULT`` where it has none); its arguments must be its fields
    in order (pymavlink's always are)."""
    init = cls.__init__  # (its code object, not inspect.signature: a plan is made inside a run's first steps)
    code, given = init.__code__, init.__defaults__ or ()
    names = code.co_varnames[1:code.co_argcount]
    if list(names) != list(cls.fieldnames) or code.co_kwonlyargcount or init.__kwdefaults__:
        raise TypeError(f"{cls.msgname}: __init__ does not take its fields in order")
    return (_NO_DEFAULT,) * (len(names) - len(given)) + tuple(given)


def _parts(cls: type) -> tuple[tuple, Any]:
    """How the unpacked payload ``t`` becomes the fields (``fieldnames`` order), as pymavlink's ``decode`` shapes
    them: ``(kind, start, end)`` each, kind 0 ``t[start]``, 1 an array ``list(t[start:end])``, 2 a string
    ``t[start]`` with its trailing NULs stripped; and an itemgetter doing it all when every field is a scalar."""
    lengths = cls.lengths
    zero = cls.unpacker.unpack(bytes(cls.unpacker.size))  # (which elements are bytes: the char arrays)
    parts = []
    for order in cls.orders:
        n, tip = lengths[order], sum(lengths[:order])
        parts.append((1, tip, tip + n) if n != 1 else (2, tip, tip) if isinstance(zero[tip], bytes) else (0, tip, tip))
    picks = operator.itemgetter(*[p[1] for p in parts], 0) if all(p[0] == 0 for p in parts) else None
    return tuple(parts), picks


def _fields(plan: Plan, t: tuple) -> Any:
    """The decoded fields (``fieldnames`` order) of the unpacked payload ``t``."""
    if plan.picks is not None:
        return plan.picks(t)[:-1]
    out = []
    for kind, a, b in plan.parts:
        out.append(t[a] if kind == 0 else list(t[a:b]) if kind == 1 else t[a].rstrip(b"\x00"))
    return out


def _flat(arrays: tuple, values: tuple) -> list:
    """The payload's values with each numeric array element by element, as pymavlink's ``pack`` reads them."""
    out: list = []
    for v, n in zip(values, arrays):
        if n:
            out.extend([v[i] for i in range(n)])
        else:
            out.append(v)
    return out


def _with_extra(crc: int, byte: int) -> int:
    """CRC-16/MCRF4XX of one more byte (pymavlink's ``x25crc`` step): the CRC extra after the frame's bytes."""
    tmp = (byte ^ crc) & 0xFF
    tmp = (tmp ^ (tmp << 4)) & 0xFF
    return ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF


def _crc(data: bytes, start: int, end: int, extra: int) -> int:
    """CRC-16/MCRF4XX of ``data[start:end]`` then the CRC extra (compiled: in C over the bytes, no slice)."""
    if COMPILED:
        return _hil_crc(data, start, end, extra)  # noqa: F821  (codec.pxd's C)
    return _with_extra(_crc16(data[start:end], 0xFFFF), extra)


def _framed(plan: Plan, values: Any, flags: int, mav: Any) -> bytes:
    """Header, payload (MAVLink 2's trailing zeros dropped, one byte kept) and CRC of a message whose payload's
    values (wire order) are ``values``, numbered ``mav.seq``: one pack, the length byte put in afterwards."""
    mid = plan.mid
    if COMPILED:  # (the same frame in C around the payload's pack: codec.pxd)
        return _hil_frame(plan.struct.pack(*values), mav.seq, mav.srcSystem, mav.srcComponent, mid, flags,  # noqa: F821
                          plan.extra)
    full = plan.frame.pack(_MAGIC, 0, flags, 0, mav.seq, mav.srcSystem, mav.srcComponent, mid & 0xFFFF, mid >> 16,
                           *values)
    end = len(full.rstrip(b"\x00"))
    if end < 11:
        end = 11
    buf = bytearray(full[:end])
    buf[1] = end - 10
    crc = _crc(bytes(buf), 1, end, plan.extra)
    buf.append(crc & 0xFF)
    buf.append(crc >> 8)
    return bytes(buf)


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


def _field_expressions(cls: type) -> list[str]:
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
             *(f"m.{name} = {value}" for name, value in zip(cls.fieldnames, _field_expressions(cls))), "return m"]
    source = "def make(t, data, crc):\n" + "".join(f"    {line}\n" for line in lines)
    scope = {"new": object.__new__, "cls": cls, "Header": _Header, "names": cls.fieldnames}
    exec(compile(source, f"<mavlink codec {cls.msgname}>", "exec"), scope)  # (from pymavlink's metadata only)
    return scope["make"]



def _message(plan: Plan, fields: Any, h: Any, msgbuf: bytearray, crc: int) -> Any:
    """A plain message of ``plan`` decoded from ``msgbuf`` (an unsigned MAVLink 2 frame): a new object made without
    its ``__init__``, whose attributes are what ``MAVLink_message.__init__``, the class's ``__init__`` and
    pymavlink's ``decode`` leave on it, set in their order (so ``vars`` lists them as pymavlink's, and the object
    shares its class's keys)."""
    m = _new(plan.cls)
    m._header = h
    m._payload = msgbuf[6:-2]  # (pymavlink's slice: from byte 6 of a MAVLink 2 frame)
    m._msgbuf = msgbuf
    m._crc = crc
    m._fieldnames = plan.names
    m._type = plan.msgname
    m._signed = False
    m._link_id = None
    m._instances = None
    m._instance_field = plan.instance_field
    m._instance_offset = plan.instance_offset
    for name, value in zip(plan.names, fields):
        setattr(m, name, value)
    return m


def pack(msg: Any, mav: Any) -> bytes:
    """``msg.pack(mav)`` (MAVLink 2): the same frame, and the message's ``_payload``, ``_header``,
    ``_msgbuf`` and ``_crc`` set as pymavlink sets them; the signing timestamp advanced when signed."""
    cls = type(msg)
    plan = _PLANS.get(cls) or _dialect_plan(cls)
    if plan is None:
        return msg.pack(mav)  # (not a message of this dialect: pymavlink's)
    signing = mav.signing
    flags = _SIGNED if signing.sign_outgoing else 0
    try:
        values = plan.wire(msg)[:-1]
        buf = bytearray(_framed(plan, values if plan.arrays is None else _flat(plan.arrays, values), flags, mav))
    except Exception:
        return msg.pack(mav)  # (a value that does not fit: pymavlink's own error)
    n = buf[1]
    msg._payload = bytes(buf[10:10 + n])
    msg._crc = buf[-2] | (buf[-1] << 8)
    if flags:
        buf += _SIGN.pack(signing.link_id, signing.timestamp)[:7]
        buf += hashlib.sha256(signing.secret_key + buf).digest()[:6]
        signing.timestamp += 1
    msg._header = _Header(plan.mid, flags, 0, n, mav.seq, mav.srcSystem, mav.srcComponent)
    msg._msgbuf = buf
    return bytes(buf)


def pack_fields(cls: type, fields: tuple, mav: Any) -> bytes | None:
    """``codec.pack(cls(*fields), mav)`` without the message object (a sender that only wants the frame): the
    same bytes, for a plain message of the dialect on a connection that does not sign. None for anything else,
    and for a value that does not fit (the caller then makes the message and packs it: pymavlink's error)."""
    plan = _PLANS.get(cls) or _dialect_plan(cls)
    if plan is None or not plan.plain or mav.signing.sign_outgoing:
        return None
    n = len(fields)
    if n != plan.nfields:
        if n > plan.nfields or _NO_DEFAULT in plan.defaults[n:]:
            return None  # (what the constructor would refuse)
        fields = tuple(fields) + plan.defaults[n:]
    try:
        if plan.direct:
            values = fields
        else:
            values = plan.order(fields)[:-1]
            if plan.arrays is not None:
                values = _flat(plan.arrays, values)
        return _framed(plan, values, 0, mav)
    except Exception:
        return None


def field_index(cls: type) -> dict[str, int]:
    """Where each field of message ``cls`` is in its :func:`values` (an array: its first element)."""
    index, at = {}, 0
    for name, ch, n in zip(cls.ordered_fieldnames, cls.native_format.decode()[1:], cls.array_lengths):
        index[name] = at
        at += 1 if ch == "c" or not n else n
    return index


def values(msg: Any) -> tuple:
    """A message object's payload values in wire order, each array element by element (a string as its raw
    bytes): what :func:`decode` gives for the ids it is asked to ``unpack``."""
    plan = plan_of(type(msg))
    got = plan.wire(msg)[:-1]
    return got if plan.arrays is None else tuple(_flat(plan.arrays, got))


def decode(mav: Any, data: bytes, unpack: Any = None) -> Any:
    """``mav.decode(bytearray(data))`` for one unsigned MAVLink 2 frame of a known message whose length and
    CRC are right, on a connection without a signing key: the message object pymavlink would make, or for a
    plain message whose id is in ``unpack`` (a set) ``(id, sender's system id, values)`` without the object
    (:func:`values`: the reader wants its fields only). None for anything else (the caller then asks pymavlink,
    which decodes it or words the error)."""
    if not ENABLED or mav.signing.secret_key is not None:
        return None
    return _decode(mav, data if type(data) is bytes else bytes(data), unpack)


def _decode(mav: Any, data: bytes, unpack: Any) -> Any:
    """:func:`decode` of a frame's bytes."""
    n = len(data)
    if n < 12 or data[0] != _MAGIC or data[2]:
        return None
    mlen, mid = data[1], data[7] | (data[8] << 8) | (data[9] << 16)
    if n != mlen + 12:
        return None
    plan = _BY_ID[mid] if mid in _BY_ID else _plan_by_id(mid)
    if plan is None:
        return None
    crc = data[-2] | (data[-1] << 8)
    if _crc(data, 1, n - 2, plan.extra) != crc:
        return None
    body, size = data[10:-2], plan.size
    if mlen < size:
        body += bytes(size - mlen)  # MAVLink 2's truncated trailing zeros put back
    elif mlen > size:
        body = body[:size]
    if unpack is not None and mid in unpack and plan.plain:
        return mid, data[5], plan.struct.unpack(body)
    if plan.make is not None:
        return plan.make(plan.struct.unpack(body), data, crc)
    if plan.plain:
        plan.decoded += 1
        if plan.decoded >= GENERATE_AFTER:
            plan.make = _make_function(plan.cls)  # (a frequent message: its code compiled now pays for itself)
    fields = _fields(plan, plan.struct.unpack(body))
    h = _Header(mid, 0, data[3], mlen, data[4], data[5], data[6])  # (its __init__: cheaper than its attributes set here)
    msgbuf = bytearray(data)
    if plan.plain:
        return _message(plan, fields, h, msgbuf, crc)
    m = plan.cls(*fields)  # (a string: its __init__ decodes it)
    m._msgbuf = msgbuf
    m._payload = msgbuf[6:-2]  # (pymavlink's slice: from byte 6 of a MAVLink 2 frame)
    m._crc = crc
    m._header = h
    return m
