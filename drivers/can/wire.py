"""Bits on the wire of one CAN frame (ISO 11898-1:2015), stuff bits included, and the time they take.

A classic frame (CAN 2.0: SOF, identifier, RTR/SRR/IDE, r0/r1, DLC, data, CRC-15) is bit-stuffed from SOF
to the end of the CRC sequence: after five equal bits a complementary one is inserted. Its CRC is part of
the stuffed stream, so the stuff count depends on it and :func:`frame_bits` computes it. A CAN FD frame
(ISO CAN FD: FDF, BRS, ESI, DLC up to 64 bytes) is stuffed dynamically from SOF to the end of the data,
then carries the stuff count (3 Gray-coded bits + parity) and a CRC-17 (up to 16 data bytes) or CRC-21 with
*fixed* stuff bits (one before the stuff count, then one after every 4 bits), so its length does not depend
on the CRC value (``CRC17``/``CRC21`` are the polynomials, for reference). A dynamic stuff bit due right
after the last data bit is counted as that first fixed one. With BRS set, the bits after the BRS bit up to
the CRC delimiter go at the data bit rate (counted from the bit after BRS: the sample-point shift is not
modelled).

Every frame ends with CRC delimiter, ACK slot, ACK delimiter, 7 bits EOF and 3 bits intermission (which the
counts here include: the bus is busy for them). An error frame is the bits sent up to the error, a 6-bit
error flag, an 8-bit delimiter and the intermission, at the nominal rate.
"""

from __future__ import annotations

from functools import lru_cache, partial
from typing import NamedTuple

#: Data lengths a CAN FD DLC can code (a payload is padded up to the next one).
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
#: Bits after the CRC sequence (CRC delimiter, ACK slot, ACK delimiter, EOF 7, intermission 3).
TRAILER_BITS = 1 + 1 + 1 + 7 + 3
#: Error flag (6) + error delimiter (8) + intermission (3): what an error adds after the failing bit.
ERROR_FRAME_BITS = 6 + 8 + 3
#: An error-passive transmitter waits this many more bits after an error or a frame (suspend transmission).
SUSPEND_BITS = 8
#: Bus-off recovery: 128 occurrences of 11 consecutive recessive bits.
BUS_OFF_RECOVERY_BITS = 128 * 11

CRC15 = (15, 0x4599)
CRC17 = (17, 0x1685B)
CRC21 = (21, 0x102899)


class FrameBits(NamedTuple):
    """A frame's length on the wire: bits at the nominal rate, bits at the data rate (FD with BRS), stuff bits."""

    arbitration: int
    data: int
    stuff: int

    @property
    def total(self) -> int:
        return self.arbitration + self.data


#: ``FrameBits(...)`` without NamedTuple's Python-level ``__new__`` (its fields in a tuple).
_frame_bits = partial(tuple.__new__, FrameBits)


def crc(bits: str, spec: tuple[int, int], init: int = 0) -> int:
    """The CAN CRC (width, polynomial) of a bit string, MSB first (ISO 11898-1's shift register)."""
    width, poly = spec
    top, mask = 1 << (width - 1), (1 << width) - 1
    reg = init
    for b in bits:
        nxt = (b == "1") ^ bool(reg & top)
        reg = (reg << 1) & mask
        if nxt:
            reg ^= poly
    return reg


def _table(width: int, poly: int) -> list[int]:
    out = []
    for i in range(256):
        reg = i << (width - 8)
        for _ in range(8):
            reg = ((reg << 1) ^ poly) if reg & (1 << (width - 1)) else (reg << 1)
        out.append(reg & ((1 << width) - 1))
    return out


_CRC15_TABLE = _table(*CRC15)


def dlc_length(length: int) -> int:
    """The payload length a CAN FD frame carries for ``length`` bytes of data (padded to a DLC step)."""
    for n in FD_LENGTHS:
        if n >= length:
            return n
    raise ValueError(f"a CAN FD frame carries at most 64 bytes, not {length}")


def _dlc(length: int) -> int:
    return FD_LENGTHS.index(length) if length > 8 else length


def _header(arbitration_id: int, extended: bool, remote: bool, fd: bool, brs: bool, esi: bool,
            length: int) -> tuple[str, int]:
    """SOF to DLC as a bit string (0 dominant), and how many of its bits go at the nominal rate."""
    rtr = "0" if fd else ("1" if remote else "0")  # FD: RRS, always dominant
    if extended:
        bits = "0" + f"{arbitration_id >> 18:011b}" + "11" + f"{arbitration_id & 0x3FFFF:018b}" + rtr
    else:
        bits = "0" + f"{arbitration_id:011b}" + rtr + "0"
    if fd:
        bits += "10" + ("1" if brs else "0")  # FDF, res, BRS
        nominal = len(bits)
        bits += "1" if esi else "0"
    else:
        bits += "00" if extended else "0"  # r1 r0, or r0
        nominal = None
    bits += f"{_dlc(length):04b}"
    return bits, len(bits) if nominal is None else nominal


# Stuffing as a state machine: the state is the last bit and how many equal bits end the stream (1..4; 0 at
# SOF). A whole byte is one table lookup: (state after it, stuff bits it needs, whether one is due right
# after its last bit).
def _bit(state: int, b: int) -> tuple[int, bool]:
    if state == 0:
        return 1 + 4 * b, False
    v, run = (state - 1) // 4, (state - 1) % 4 + 1
    if b != v:
        return 1 + 4 * b, False
    if run == 4:  # the fifth equal bit: a complementary stuff bit follows, and starts a run of one
        return 1 + 4 * (1 - v), True
    return state + 1, False


def _byte_table(nbits: int = 8) -> list[list[tuple[int, int, bool]]]:
    table = []
    for state in range(9):
        row = []
        for byte in range(1 << nbits):
            st, count, last = state, 0, False
            for i in range(nbits - 1, -1, -1):
                st, last = _bit(st, (byte >> i) & 1)
                count += last
            row.append((st, count, last))
        table.append(row)
    return table


_STUFF = _byte_table()


def _stuff_bits(state: int, bits: str) -> tuple[int, int, bool]:
    """(state, stuff bits, one due right at the end) after ``bits`` from ``state``."""
    count, last = 0, False
    for ch in bits:
        state, last = _bit(state, ch == "1")
        count += last
    return state, count, last


def _stuff_bytes(state: int, data: bytes) -> tuple[int, int, bool]:
    count, last = 0, False
    for byte in data:
        state, n, last = _STUFF[state][byte]
        count += n
    return state, count, last


@lru_cache(maxsize=4096)
def _head(arbitration_id: int, extended: bool, remote: bool, fd: bool, brs: bool, esi: bool,
          length: int) -> tuple[int, int, int, int, int, bool, int]:
    """SOF..DLC of a frame: (its bits, bits at the nominal rate, stuff bits among those, stuff bits in the
    rest, stuffing state after it, a stuff bit due right at its end, the CRC-15 register after it)."""
    head, nominal = _header(arbitration_id, extended, remote, fd, brs, esi, length)
    state, s_nominal, last = _stuff_bits(0, head[:nominal])
    state, s_rest, last_rest = _stuff_bits(state, head[nominal:])
    return (len(head), nominal, s_nominal, s_rest, state, last_rest if nominal < len(head) else last,
            crc(head, CRC15))


def _classic_bits(arbitration_id: int, extended: bool, remote: bool, length: int, payload: bytes) -> FrameBits:
    """A classic frame's bits (``payload``: its data, empty for a remote frame; ``length`` its DLC)."""
    if arbitration_id >> (29 if extended else 11) or arbitration_id < 0:  # (an ID its format cannot hold)
        n_head, _, s_nominal, s_rest, state, _, reg = _head(arbitration_id, extended, remote, False, False, False,
                                                            length)
        stuff = _tail_stuff(state, reg, payload) + s_nominal + s_rest
    else:
        n_head = 39 if extended else 19
        stuff = classic_stuff(arbitration_id, extended, remote, length, payload)
    return _frame_bits((n_head + 8 * length + 15 + stuff + TRAILER_BITS, 0, stuff))


#: The stuffing tables flat (``_STUFF``'s, and the first 7 bits' of a CRC-15: state | stuff bits << 4), and a standard
#: data frame's header by ID and DLC (``_header_stuff``, 0 until computed): C arrays compiled (wire.pxd).
_STUFF_FLAT = [st | n << 4 for row in _STUFF for st, n, _ in row]
_STUFF7_FLAT = [st | n << 4 for row in _byte_table(7) for st, n, _ in row]
_HEADS = [0] * (2048 * 9)


def _stuff_bit(state: int, b: int) -> int:
    """``_bit`` as one integer: the state after bit ``b``, plus 16 if a stuff bit follows it."""
    if state == 0 or b != (state - 1) >> 2:
        return 1 + 4 * b
    if (state - 1) & 3 == 3:  # the fifth equal bit
        return 17 + 4 * (1 - b)
    return state + 1


def classic_stuff(arbitration_id: int, extended: bool, remote: bool, length: int, payload) -> int:
    """The stuff bits of a classic frame whose ID fits its format (11 or 29 bits), ``payload`` its data bytes
    (empty for a remote frame), ``length`` its DLC (the medium's every frame, in C compiled)."""
    if extended or remote:
        head = _header_stuff(arbitration_id, extended, remote, length)
    else:
        if not (0 <= arbitration_id < 2048 and 0 <= length <= 8):  # (the table's bounds: unchecked in C)
            raise ValueError(f"not a classic standard frame's ID and DLC: {arbitration_id}, {length}")
        head = _HEADS[arbitration_id * 9 + length]
        if head == 0:
            head = _HEADS[arbitration_id * 9 + length] = _header_stuff(arbitration_id, False, False, length)
    return (head >> 5 & 15) + _tail_stuff(head >> 1 & 15, head >> 9, payload)


def _header_stuff(arbitration_id: int, extended: bool, remote: bool, length: int) -> int:
    """SOF to DLC of a classic frame a bit at a time: 1 | the stuffing state after it << 1 | its stuff bits << 5 |
    the CRC-15 register after it << 9."""
    rtr = 1 if remote else 0
    if extended:  # SOF, base ID, SRR, IDE, extended ID, RTR, r1, r0, DLC
        head = (arbitration_id >> 18) << 27 | 3 << 25 | (arbitration_id & 0x3FFFF) << 7 | rtr << 6 | length
        n = 39
    else:  # SOF, ID, RTR, IDE, r0, DLC
        head = arbitration_id << 7 | rtr << 6 | length
        n = 19
    state = stuff = reg = 0
    for i in range(n - 1, -1, -1):
        b = head >> i & 1
        reg = ((reg << 1) & 0x7FFF) ^ (0x4599 if b ^ (reg >> 14) else 0)
        state = _stuff_bit(state, b)
        stuff += state >> 4
        state &= 15
    return 1 | state << 1 | stuff << 5 | reg << 9


def _tail_stuff(state: int, reg: int, payload) -> int:
    """The stuff bits of a classic frame's data and CRC, from the stuffing ``state`` and CRC register ``reg``
    after its header: the CRC and the stuffing of a byte one table lookup each, the CRC's 15 bits two."""
    stuff = 0
    data = payload if type(payload) is bytearray else bytearray(payload)  # (a C loop over its bytes compiled)
    for byte in data:
        reg = ((reg << 8) & 0x7FFF) ^ _CRC15_TABLE[((reg >> 7) ^ byte) & 0xFF]
        state = _STUFF_FLAT[state * 256 + byte]
        stuff += state >> 4
        state &= 15
    state = _STUFF7_FLAT[state * 128 + (reg >> 8)]
    return stuff + (state >> 4) + (_STUFF_FLAT[(state & 15) * 256 + (reg & 0xFF)] >> 4)


def frame_bits(arbitration_id: int, data: bytes = b"", *, extended: bool = False, remote: bool = False,
               fd: bool = False, brs: bool = False, esi: bool = False, dlc: int | None = None) -> FrameBits:
    """The bits this frame takes on the wire (intermission included); see the module docstring."""
    if fd:
        length = dlc_length(len(data))
        payload = bytes(data) + b"\x00" * (length - len(data))  # python-can pads with zeros too
    else:
        if len(data) > 8:
            raise ValueError(f"a classic CAN frame carries at most 8 bytes, not {len(data)}")
        length = len(data) if dlc is None else min(int(dlc), 8) if remote else len(data)
        return _classic_bits(arbitration_id, extended, remote, length, b"" if remote else bytes(data))
    n_head, nominal, s_nominal, s_rest, state, at_end, reg = _head(arbitration_id, extended, remote, fd, brs, esi,
                                                                   length)
    # dynamic stuffing SOF..data; the stuff bits of the bits up to BRS go at the nominal rate
    s_data = s_rest
    if payload:
        _, n, at_end = _stuff_bytes(state, payload)
        s_data += n
    if at_end:  # a stuff bit due right after the data is the fixed one before the stuff count
        s_data -= 1
    crc_len = 17 if length <= 16 else 21
    fixed = (4 + crc_len + 3) // 4  # stuff count (4) + CRC: one fixed stuff bit before and after each 4 bits
    tail = 4 + crc_len + fixed  # stuff count field, CRC, fixed stuff bits
    n_data = n_head - nominal + 8 * length + s_data + tail
    n_arb = nominal + s_nominal + TRAILER_BITS
    if not brs:
        return FrameBits(n_arb + n_data, 0, s_nominal + s_data + fixed)
    return FrameBits(n_arb, n_data, s_nominal + s_data + fixed)


def _stuffed(bits: str) -> str:
    """``bits`` with stuff bits inserted, bit by bit (the literal rule, which the tests check against)."""
    out, run, last = [], 0, ""
    for b in bits:
        run = run + 1 if b == last else 1
        last = b
        out.append(b)
        if run == 5:
            last = "1" if b == "0" else "0"
            out.append(last)
            run = 1
    return "".join(out)


def wire_ns(bits: FrameBits, bitrate: int, data_bitrate: int | None = None) -> int:
    """Nanoseconds the bus is busy for ``bits`` (rounded up to whole ns, exact in integers)."""
    dbr = data_bitrate or bitrate
    num = bits.arbitration * 10**9 * dbr + bits.data * 10**9 * bitrate
    den = bitrate * dbr
    return -(-num // den)


def bits_ns(n: int, bitrate: int) -> int:
    """Nanoseconds of ``n`` bits at the nominal rate (rounded up)."""
    return -(-n * 10**9 // bitrate)


#: Classic data frames' bits by (ID, extended, data): every frame of a run comes here, twice (its sender's
#: replica of the medium and its receiver's), and periodic frames repeat their payloads. A plain dict (a
#: lookup is half an ``lru_cache`` call), emptied when it reaches :data:`CLASSIC_CACHE` entries.
CLASSIC_BITS: dict[tuple[int, bool, bytes], FrameBits] = {}
CLASSIC_CACHE = 4096


def message_bits(msg) -> FrameBits:
    """:func:`frame_bits` of a ``can.Message``."""
    if not (msg.is_fd or msg.is_remote_frame):  # a classic data frame: its ID and data say it all
        key = (msg.arbitration_id, msg.is_extended_id, bytes(msg.data))
        bits = CLASSIC_BITS.get(key)
        return bits if bits is not None else classic_bits_of(key)
    return _cached(msg.arbitration_id, bytes(msg.data), msg.is_extended_id, msg.is_remote_frame, msg.is_fd,
                   msg.bitrate_switch, msg.error_state_indicator, msg.dlc)


def classic_bits_of(key: tuple[int, bool, bytes]) -> FrameBits:
    aid, extended, data = key
    if len(data) > 8:
        raise ValueError(f"a classic CAN frame carries at most 8 bytes, not {len(data)}")
    if len(CLASSIC_BITS) >= CLASSIC_CACHE:
        CLASSIC_BITS.clear()
    bits = CLASSIC_BITS[key] = _classic_bits(aid, extended, False, len(data), data)
    return bits


@lru_cache(maxsize=4096)  # periodic frames repeat their payloads; positional: the cheapest key
def _cached(aid: int, data: bytes, extended: bool, remote: bool, fd: bool, brs: bool, esi: bool, dlc: int) -> FrameBits:
    return frame_bits(aid, data, extended=extended, remote=remote, fd=fd, brs=brs, esi=esi, dlc=dlc)
