"""FMI-LS-BUS 1.0 CAN: an FMU's CAN bus terminals and the bus operations they exchange.

A Network FMU's CAN terminal is four variables (FMI-LS-BUS 1.0, "Network Abstraction", low-cut):
``<terminal>.Rx_Data`` (a Binary input), ``<terminal>.Tx_Data`` (a Binary output), both of mime type
``application/org.fmi-standard.fmi-ls-bus.can``, clocked by ``<terminal>.Rx_Clock`` (a triggered input
clock) and ``<terminal>.Tx_Clock`` (a triggered output clock). The data are a sequence of operations, each
a little-endian header ``opCode: uint32, length: uint32`` (the whole operation's length) and its fields:

=====================  ======  ===========================================================================
operation              code    fields after the header
=====================  ======  ===========================================================================
Format Error           0x0001  dataLength u16, data (the operation that could not be read)
CAN Transmit           0x0010  id u32, ide u8, rtr u8, dataLength u16, data
CAN FD Transmit        0x0011  id u32, ide u8, brs u8, esi u8, dataLength u16, data
Confirm                0x0020  id u32
Arbitration Lost       0x0030  id u32
Bus Error              0x0031  id u32, errorCode u8, errorFlag u8, isSender u8
Configuration          0x0040  parameterType u8, then baudrate u32 (types 1-3) or arbitrationLostBehavior u8 (4)
Status                 0x0041  status u8 (1 error active, 2 error passive, 3 bus off)
Wakeup                 0x0042  (none)
=====================  ======  ===========================================================================

:func:`read_can_terminals` finds the terminals from the model description (and names them as
``terminalsAndIcons.xml`` does when the FMU has one); :func:`parse` reads a Tx buffer into
:class:`Op` values, or a :class:`FormatError` naming the bytes it could not read; the ``encode_*``
functions write the operations hil, the bus simulation, sends the FMU.
"""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
import zipfile
from typing import NamedTuple

MIME = "application/org.fmi-standard.fmi-ls-bus.can"

FORMAT_ERROR, CAN_TRANSMIT, CANFD_TRANSMIT, CANXL_TRANSMIT = 0x0001, 0x0010, 0x0011, 0x0012
CONFIRM, ARBITRATION_LOST, BUS_ERROR, CONFIGURATION, STATUS, WAKEUP = 0x0020, 0x0030, 0x0031, 0x0040, 0x0041, 0x0042
NAMES = {FORMAT_ERROR: "Format Error", CAN_TRANSMIT: "CAN Transmit", CANFD_TRANSMIT: "CAN FD Transmit",
         CANXL_TRANSMIT: "CAN XL Transmit", CONFIRM: "Confirm", ARBITRATION_LOST: "Arbitration Lost",
         BUS_ERROR: "Bus Error", CONFIGURATION: "Configuration", STATUS: "Status", WAKEUP: "Wakeup"}
#: Bus Error codes and flags; Status kinds; Configuration parameter types and arbitration-lost behaviours.
BIT_ERROR, BIT_STUFFING_ERROR, FORM_ERROR, CRC_ERROR, ACK_ERROR = 1, 2, 3, 4, 5
PRIMARY_ERROR_FLAG, SECONDARY_ERROR_FLAG = 1, 2
ERROR_ACTIVE, ERROR_PASSIVE, BUS_OFF = 1, 2, 3
CAN_BAUDRATE, CANFD_BAUDRATE, CANXL_BAUDRATE, ARBITRATION_LOST_BEHAVIOR = 1, 2, 3, 4
BUFFER_AND_RETRANSMIT, DISCARD_AND_NOTIFY = 1, 2

_HEAD = struct.Struct("<II")
# Whole operations in one (un)pack: the header with a CAN Transmit's fields; the header with an id (Confirm,
# Arbitration Lost). A frame a step is one of each, so these are the hot path.
_TRANSMIT = struct.Struct("<IIIBBH")
_ID_OP = struct.Struct("<III")
_FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


class CanTerminal(NamedTuple):
    name: str          # the terminal: the variables' common prefix (``CanChannel``)
    rx_data: str       # variable names
    tx_data: str
    rx_clock: str
    tx_clock: str


class Op(NamedTuple):
    """One operation: its code and its fields (``id``, ``ide``, ``rtr``, ``brs``, ``esi``, ``data``;
    ``parameter`` and ``value`` for a Configuration; ``status``...)."""

    code: int
    fields: dict


class FormatError(ValueError):
    """A Tx buffer hil cannot read from a given byte on: ``raw`` is the rest, sent back in a Format Error."""

    def __init__(self, why: str, raw: bytes):
        super().__init__(why)
        self.raw = raw


def read_can_terminals(path: str) -> dict[str, CanTerminal]:
    """The CAN bus terminals of an FMI 3.0 FMU, by terminal name (empty when it has none)."""
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    if not (root.get("fmiVersion") or "").startswith("3"):
        return {}
    binaries: dict[str, str] = {}
    clocks: set[str] = set()
    for el in root.iterfind("ModelVariables/*"):
        name = el.get("name", "")
        if el.tag == "Binary" and (el.get("mimeType") or "").split(";")[0].strip() == MIME:
            binaries[name] = el.get("causality", "")
        elif el.tag == "Clock":
            clocks.add(name)
    out: dict[str, CanTerminal] = {}
    for name, causality in binaries.items():
        if causality != "input" or not name.endswith(".Rx_Data"):
            continue
        prefix = name[: -len(".Rx_Data")]
        t = CanTerminal(prefix, name, f"{prefix}.Tx_Data", f"{prefix}.Rx_Clock", f"{prefix}.Tx_Clock")
        if t.tx_data in binaries and t.rx_clock in clocks and t.tx_clock in clocks:
            out[prefix] = t
    return out


def parse(buf: bytes) -> list[Op]:
    """The operations in a Tx buffer, in order; :class:`FormatError` at the first one that is malformed
    (the operations before it are in ``FormatError.ops``)."""
    ops: list[Op] = []
    at, end = 0, len(buf)
    while at < end:
        got = _classic_at(buf, at, end)
        if got is not None:
            length, cid, ide, rtr, n = got
            ops.append(Op(CAN_TRANSMIT, {"id": cid, "ide": ide, "rtr": rtr, "dlc": n,
                                         "data": bytes(buf[at + 16: at + length])}))
            at += length
            continue
        rest = bytes(buf[at:])
        if len(rest) < 8:
            raise _format(ops, f"{len(rest)} byte(s) left at offset {at}, short of an operation header", rest)
        code, length = _HEAD.unpack_from(buf, at)
        if length < 8 or at + length > len(buf):
            raise _format(ops, f"operation 0x{code:04X} at offset {at} says it has {length} bytes "
                               f"({len(buf) - at} left)", rest)
        body = bytes(buf[at + 8: at + length])
        try:
            ops.append(Op(code, _fields(code, body)))
        except (struct.error, ValueError) as exc:
            raise _format(ops, f"{NAMES.get(code, f'operation 0x{code:04X}')} at offset {at}: {exc}",
                          bytes(buf[at: at + length])) from None
        at += length
    return ops


def classic_transmits(buf: bytes) -> list[tuple[int, bool, bool, int, bytes]] | None:
    """The frames of a Tx buffer that holds well-formed classic CAN Transmit operations only (what an ECU
    sends), as ``(id, ide, rtr, dlc, data)``, read without building :class:`Op` values; None when it holds
    anything else (then :func:`parse` it)."""
    out = []
    at, end = 0, len(buf)
    while at < end:
        got = _classic_at(buf, at, end)
        if got is None:
            return None
        length, cid, ide, rtr, n = got
        out.append((cid, ide, rtr, n, bytes(buf[at + 16: at + length])))
        at += length
    return out


def _classic_at(buf: bytes, at: int, end: int) -> tuple[int, int, bool, bool, int] | None:
    """``(length, id, ide, rtr, dlc)`` of the well-formed classic CAN Transmit at ``at`` (one unpack), else None."""
    if end - at < 16:
        return None
    code, length, cid, ide, rtr, n = _TRANSMIT.unpack_from(buf, at)
    if (code == CAN_TRANSMIT and n <= 8 and length == 16 + (0 if rtr else n) and at + length <= end
            and cid < (1 << 29 if ide else 1 << 11)):
        return length, cid, bool(ide), bool(rtr), n
    return None


def _format(ops: list[Op], why: str, raw: bytes) -> FormatError:
    err = FormatError(why, raw)
    err.ops = ops  # type: ignore[attr-defined]
    return err


def _fields(code: int, body: bytes) -> dict:
    if code == CAN_TRANSMIT:
        cid, ide, rtr, n = struct.unpack_from("<IBBH", body)
        data = body[8:]
        if len(data) != (0 if rtr else n):
            raise ValueError(f"dataLength {n} but {len(data)} data bytes")
        if n > 8:
            raise ValueError(f"dataLength {n}: a classic CAN frame carries at most 8 bytes")
        _check_id(cid, ide)
        return {"id": cid, "ide": bool(ide), "rtr": bool(rtr), "dlc": n, "data": b"" if rtr else data}
    if code == CANFD_TRANSMIT:
        cid, ide, brs, esi, n = struct.unpack_from("<IBBBH", body)
        data = body[9:]
        if len(data) != n or n not in _FD_LENGTHS:
            raise ValueError(f"dataLength {n} with {len(data)} data bytes (CAN FD: 0-8, 12, 16, 20, 24, 32, 48, 64)")
        _check_id(cid, ide)
        return {"id": cid, "ide": bool(ide), "brs": bool(brs), "esi": bool(esi), "data": data}
    if code == CONFIGURATION:
        kind = body[0]
        if kind in (CAN_BAUDRATE, CANFD_BAUDRATE, CANXL_BAUDRATE):
            return {"parameter": kind, "value": struct.unpack_from("<I", body, 1)[0]}
        if kind == ARBITRATION_LOST_BEHAVIOR:
            return {"parameter": kind, "value": body[1]}
        raise ValueError(f"unknown configuration parameter type {kind}")
    if code in (CONFIRM, ARBITRATION_LOST):
        return {"id": struct.unpack_from("<I", body)[0]}
    if code == BUS_ERROR:
        cid, error, flag, sender = struct.unpack_from("<IBBB", body)
        return {"id": cid, "error": error, "flag": flag, "sender": bool(sender)}
    if code == STATUS:
        return {"status": body[0]}
    if code == FORMAT_ERROR:
        (n,) = struct.unpack_from("<H", body)
        return {"data": body[2: 2 + n]}
    if code == WAKEUP:
        return {}
    raise ValueError(f"unknown operation code 0x{code:04X}")


def _check_id(cid: int, ide: int) -> None:
    if cid >= (1 << 29 if ide else 1 << 11):
        raise ValueError(f"id 0x{cid:X} does not fit a {'29' if ide else '11'}-bit identifier")


def _op(code: int, body: bytes) -> bytes:
    return _HEAD.pack(code, 8 + len(body)) + body


def encode_transmit(cid: int, data: bytes, *, ide: bool = False, rtr: bool = False, dlc: int | None = None) -> bytes:
    if rtr:
        return _TRANSMIT.pack(CAN_TRANSMIT, 16, cid, ide, True, dlc or 0)
    return _TRANSMIT.pack(CAN_TRANSMIT, 16 + len(data), cid, ide, False, len(data)) + bytes(data)


def encode_fd_transmit(cid: int, data: bytes, *, ide: bool = False, brs: bool = False, esi: bool = False) -> bytes:
    return _op(CANFD_TRANSMIT, struct.pack("<IBBBH", cid, ide, brs, esi, len(data)) + bytes(data))


def encode_confirm(cid: int) -> bytes:
    return _ID_OP.pack(CONFIRM, 12, cid)


def encode_arbitration_lost(cid: int) -> bytes:
    return _ID_OP.pack(ARBITRATION_LOST, 12, cid)


def encode_bus_error(cid: int, error: int, flag: int, sender: bool) -> bytes:
    return _op(BUS_ERROR, struct.pack("<IBBB", cid, error, flag, sender))


def encode_status(status: int) -> bytes:
    return _op(STATUS, bytes([status]))


def encode_format_error(raw: bytes) -> bytes:
    raw = raw[:0xFFFF]
    return _op(FORMAT_ERROR, struct.pack("<H", len(raw)) + raw)


def encode_configuration(parameter: int, value: int) -> bytes:
    if parameter == ARBITRATION_LOST_BEHAVIOR:
        return _op(CONFIGURATION, bytes([parameter, value]))
    return _op(CONFIGURATION, bytes([parameter]) + struct.pack("<I", value))
