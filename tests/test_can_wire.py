"""Bits on the wire (drivers/can/wire.py): the CRCs against their catalogue check values, the stuff count
against a literal bit-by-bit stuffer, the known bounds of a classic frame, and FD's two bit rates."""

import random

import pytest

from hil.drivers.can import wire


def _bits(data: bytes) -> str:
    return "".join(f"{b:08b}" for b in data)


def test_crcs_match_their_catalogue_check_values():
    # the CRC catalogue (reveng): CRC-15/CAN 0x059E, CRC-17/CAN-FD 0x04F03, CRC-21/CAN-FD 0x0ED841 for "123456789"
    s = _bits(b"123456789")
    assert (wire.crc(s, wire.CRC15), wire.crc(s, wire.CRC17), wire.crc(s, wire.CRC21)) == (0x059E, 0x04F03, 0x0ED841)


def _literal_stuff_count(bits: str) -> int:
    return len(wire._stuffed(bits)) - len(bits)


def test_stuff_bits_agree_with_a_literal_stuffer():
    rng = random.Random(5)
    for _ in range(2000):
        fd = rng.random() < 0.5
        n = rng.choice(wire.FD_LENGTHS) if fd else rng.randrange(9)
        data = bytes(rng.choice((0, 0xFF, 0x0F, rng.randrange(256))) for _ in range(n))
        ext = rng.random() < 0.3
        aid = rng.randrange(1 << 29) if ext else rng.randrange(1 << 11)
        got = wire.frame_bits(aid, data, extended=ext, fd=fd, brs=fd)
        head, nominal = wire._header(aid, ext, False, fd, fd, False, n)
        if not fd:
            raw = head + _bits(data) + f"{wire.crc(head + _bits(data), wire.CRC15):015b}"  # bit by bit
            assert got.stuff == _literal_stuff_count(raw)
            assert got.total == len(raw) + got.stuff + wire.TRAILER_BITS
        else:
            raw = head + _bits(data)
            dynamic = _literal_stuff_count(raw)
            if wire._stuffed(raw)[-1] != raw[-1]:  # a stuff bit due right after the data: the fixed one
                dynamic -= 1
            crc_len = 17 if n <= 16 else 21
            fixed = 6 if crc_len == 17 else 7
            assert got.stuff == dynamic + fixed
            assert got.total == len(raw) + dynamic + 4 + crc_len + fixed + wire.TRAILER_BITS
            assert got.arbitration == nominal + _literal_stuff_count(head[:nominal]) + wire.TRAILER_BITS


def test_classic_frame_lengths_stay_within_the_known_bounds():
    """A standard 8-byte frame is 111 bits without stuff bits and at most 135 with them (Tindell et al.:
    8n + 47 + floor((34 + 8n - 1) / 4)), intermission included."""
    rng = random.Random(1)
    lengths = [wire.frame_bits(rng.randrange(2048), bytes(rng.randrange(256) for _ in range(8))).total
               for _ in range(3000)]
    assert min(lengths) >= 111 and max(lengths) <= 135
    assert wire.frame_bits(0x7FF, b"\xff" * 8).total > 111  # all ones: stuffed
    # the worst cases the formula names: every stuff bit taken, e.g. ID 0 with alternating 0x0F/0xF0 runs
    assert max(wire.frame_bits(0, bytes([b] * 8)).total for b in range(256)) <= 135


def test_fd_data_phase_goes_at_the_data_rate_with_brs_only():
    data = bytes(range(64))
    brs = wire.frame_bits(0x123, data, fd=True, brs=True)
    plain = wire.frame_bits(0x123, data, fd=True, brs=False)
    assert brs.total == plain.total and plain.data == 0
    assert brs.arbitration == 30 and brs.data > 64 * 8 + 21  # data, stuff count and the CRC-21 at the data rate
    t_brs = wire.wire_ns(brs, 1_000_000, 5_000_000)
    assert t_brs == -(-(brs.arbitration * 1000 * 5 + brs.data * 1000) // 5)
    assert wire.wire_ns(plain, 1_000_000, 5_000_000) == plain.total * 1000
    assert t_brs < wire.wire_ns(plain, 1_000_000, 5_000_000) / 3
    assert wire.frame_bits(0x123, bytes(60), fd=True) == wire.frame_bits(0x123, bytes(64), fd=True)  # padded
    with pytest.raises(ValueError):
        wire.frame_bits(0x123, bytes(9))


def test_a_messages_bits_are_its_frames_bits():
    """``message_bits`` (cached per frame, a shorter key for classic data frames) gives what ``frame_bits``
    gives for the same frame: classic, remote, FD, with or without BRS and ESI."""
    import can

    rng = random.Random(11)
    for _ in range(3000):
        fd = rng.random() < 0.3
        remote = not fd and rng.random() < 0.15
        ext = rng.random() < 0.5
        aid = rng.randrange(1 << 29) if ext else rng.randrange(1 << 11)
        n = rng.choice(wire.FD_LENGTHS) if fd else rng.randrange(9)
        data = b"" if remote else bytes(rng.choice((0, 0xFF, rng.randrange(256))) for _ in range(n))
        brs, esi, dlc = rng.random() < 0.5, rng.random() < 0.5, rng.randrange(9) if remote else None
        msg = can.Message(arbitration_id=aid, is_extended_id=ext, is_remote_frame=remote, is_fd=fd, dlc=dlc,
                          bitrate_switch=brs, error_state_indicator=esi, data=data, check=False)
        assert wire.message_bits(msg) == wire.frame_bits(aid, data, extended=ext, remote=remote, fd=fd, brs=brs,
                                                         esi=esi, dlc=msg.dlc)


def test_the_classic_stuff_count_is_the_literal_stuffers_for_remote_frames_and_long_ids_too():
    """``classic_stuff`` (a classic frame's header a bit at a time, in C compiled) and the header of an ID too long
    for its format (the literal header's path) count what the literal stuffer counts; a remote frame has no data."""
    rng = random.Random(3)
    for _ in range(2000):
        ext, remote = rng.random() < 0.5, rng.random() < 0.3
        aid = rng.randrange(1 << 29) if ext else rng.randrange(1 << 11)
        if rng.random() < 0.1:  # an ID its format cannot hold (python-can's check=False allows it)
            aid = rng.randrange(1 << 29, 1 << 31) if ext else rng.randrange(1 << 11, 1 << 14)
        n = rng.randrange(9)
        data = b"" if remote else bytes(rng.choice((0, 0xFF, rng.randrange(256))) for _ in range(n))
        head, _ = wire._header(aid, ext, remote, False, False, False, n)
        raw = head + _bits(data) + f"{wire.crc(head + _bits(data), wire.CRC15):015b}"
        got = wire.frame_bits(aid, data, extended=ext, remote=remote, dlc=n)
        assert got.stuff == _literal_stuff_count(raw)
        assert got.total == len(raw) + 8 * (n if remote else 0) + got.stuff + wire.TRAILER_BITS
        if not aid >> (29 if ext else 11):
            assert wire.classic_stuff(aid, ext, remote, n, data) == got.stuff
            assert wire.classic_stuff(aid, ext, remote, n, bytearray(data)) == got.stuff
