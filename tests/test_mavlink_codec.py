"""The planned MAVLink codec (drivers.mavlink.codec) against pymavlink, for every message of the common dialect:
the same frames byte for byte (truncated payloads, CRC extra, signing) and the same message objects field for
field, after packing and after decoding; pymavlink keeps what the codec does not take."""

from __future__ import annotations

import inspect
import math
import random

import pytest
from pymavlink.dialects.v20 import common as M

from hil.drivers.mavlink import codec

pytestmark = pytest.mark.skipif(not codec.ENABLED, reason="the codec needs fastcrc (pymavlink's C CRC)")

_INT = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767), "uint16_t": (0, 65535),
        "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1), "int64_t": (-2**63, 2**63 - 1),
        "uint64_t": (0, 2**64 - 1)}
CLASSES = sorted(M.mavlink_map.values(), key=lambda c: c.id)


def _value(rng: random.Random, ftype: str, n: int, zero: bool):
    if ftype == "char":
        text = bytes(rng.choice(b"abcXYZ_09") for _ in range(rng.randint(0, n))) if not zero else b""
        return text
    one = (lambda: 0) if zero else (
        (lambda: rng.choice([0.0, rng.uniform(-1e6, 1e6), -0.0, math.inf, 1e-30, math.nan]))
        if ftype in ("float", "double") else (lambda: rng.randint(*_INT[ftype]) if rng.random() < 0.8 else 0))
    return [one() for _ in range(n)] if n else one()


def _args(cls, rng: random.Random, trailing_zeros: int = 0) -> list:
    """Constructor arguments (``fieldnames`` order); the last ``trailing_zeros`` wire fields zero."""
    arrays = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    zero_fields = set(cls.ordered_fieldnames[len(cls.ordered_fieldnames) - trailing_zeros:])
    return [_value(rng, t, arrays[f], f in zero_fields) for f, t in zip(cls.fieldnames, cls.fieldtypes)]


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


def _assert_same_object(ours, theirs) -> None:
    assert type(ours) is type(theirs)
    mine, ref = dict(vars(ours)), dict(vars(theirs))
    h_mine, h_ref = mine.pop("_header"), ref.pop("_header")
    assert type(h_mine) is type(h_ref) and list(vars(h_mine).items()) == list(vars(h_ref).items())
    assert list(mine) == list(ref)  # (the same attributes in the same order: vars, to_dict and repr list them so)
    for k in ref:
        assert _same(mine[k], ref[k]), (theirs.get_type(), k, mine[k], ref[k])


def _mav(seq: int, key: bytes | None = None, link_id: int = 0, ts: int = 0) -> M.MAVLink:
    mav = M.MAVLink(None, 42, 7)
    mav.seq = seq
    if key is not None:
        mav.signing.secret_key, mav.signing.sign_outgoing = key, True
        mav.signing.link_id, mav.signing.timestamp = link_id, ts
    return mav


@pytest.mark.parametrize("generated", [False, True], ids=["plan", "generated"])
@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.msgname)
def test_every_message_packs_and_decodes_as_pymavlink(cls, generated, monkeypatch):
    # generated: a frequent message's decode by the function generated for it (codec.GENERATE_AFTER)
    monkeypatch.setattr(codec, "GENERATE_AFTER", 1 if generated else 10**9)
    codec.plan_of(cls).make, codec.plan_of(cls).decoded = None, 0
    rng = random.Random(cls.id)
    n = len(cls.ordered_fieldnames)
    for trial, zeros in enumerate([0, 0, 0, 1, n // 2, n]):
        args = _args(cls, rng, zeros)
        seq = rng.randint(0, 255)
        theirs, ours = cls(*args), cls(*args)
        frame = theirs.pack(_mav(seq))
        assert codec.pack(ours, _mav(seq)) == frame
        _assert_same_object(ours, theirs)
        # decoding the frame: the same object pymavlink's decode makes, through the planned path
        ref = _mav(0).decode(bytearray(frame))
        rx = _mav(0)
        state = dict(vars(rx))
        got = codec.decode(rx, frame)
        assert got is not None
        _assert_same_object(got, ref)
        assert vars(rx) == state  # (pymavlink's decode of an unsigned frame moves no counter of the parser either)
        assert _same(list(got.to_dict().items()), list(ref.to_dict().items())) and got.get_type() == ref.get_type()


def test_the_constructors_defaults_are_its_signatures():
    for cls in CLASSES:
        params = list(inspect.signature(cls.__init__).parameters.values())[1:]
        assert codec._defaults(cls) == tuple(p.default for p in params), cls.msgname


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.msgname)
def test_a_frame_unpacked_gives_the_values_of_pymavlinks_object(cls):
    rng = random.Random(cls.id + 2)
    plain = "c" not in cls.native_format.decode()[1:]
    at = codec.field_index(cls)
    n = len(cls.ordered_fieldnames)
    for zeros in (0, 1, n // 2, n):
        frame = cls(*_args(cls, rng, zeros)).pack(_mav(rng.randint(0, 255)))
        ref = _mav(0).decode(bytearray(frame))
        got = codec.decode(_mav(0), frame, frozenset({cls.id}))
        if not plain:  # (a string: its object, as without unpack)
            _assert_same_object(got, ref)
            continue
        mid, system, values = got
        assert (mid, system) == (cls.id, 42) and type(values) is tuple
        assert _same(values, codec.values(ref))
        for name in cls.fieldnames:  # (each field where field_index says, an array element by element)
            v = getattr(ref, name)
            assert _same(list(values[at[name]:at[name] + len(v)]) if isinstance(v, list) else values[at[name]], v)
    assert not isinstance(codec.decode(_mav(0), frame, frozenset({cls.id + 1})), tuple)  # (another id: the object)


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.msgname)
def test_a_message_framed_from_its_fields_is_the_objects_frame(cls):
    rng = random.Random(cls.id + 1)
    plain = "c" not in cls.native_format.decode()[1:]
    n = len(cls.ordered_fieldnames)
    for zeros in (0, 0, 1, n // 2, n):
        args, seq = _args(cls, rng, zeros), rng.randint(0, 255)
        frame = cls(*args).pack(_mav(seq))
        got = codec.pack_fields(cls, tuple(args), _mav(seq))
        assert got == (frame if plain else None)  # (a string field: the object's own __init__ and pack)
        # the fields with defaults left out take the constructor's defaults
        defaults = [p for p in inspect.signature(cls.__init__).parameters.values()
                    if p.default is not inspect.Parameter.empty]
        if plain and defaults:
            short = args[:len(args) - len(defaults)]
            assert codec.pack_fields(cls, tuple(short), _mav(seq)) == cls(*short).pack(_mav(seq))


def test_framing_from_fields_leaves_signing_and_bad_values_to_the_object():
    args = (2, 12, 0, 0, 3, 3)
    assert codec.pack_fields(M.MAVLink_heartbeat_message, args, _mav(1, bytes(range(32)))) is None
    assert codec.pack_fields(M.MAVLink_heartbeat_message, (2, 12, 300, 0, 3, 3), _mav(1)) is None  # 300: no uint8
    assert codec.pack_fields(M.MAVLink_heartbeat_message, args[:2], _mav(1)) is None  # missing fields
    assert codec.pack_fields(M.MAVLink_heartbeat_message, args, _mav(1)) == \
        M.MAVLink_heartbeat_message(*args).pack(_mav(1))


@pytest.mark.parametrize("cls", [M.MAVLink_attitude_message, M.MAVLink_statustext_message,
                                 M.MAVLink_battery_status_message, M.MAVLink_param_value_message,
                                 M.MAVLink_heartbeat_message], ids=lambda c: c.msgname)
def test_signed_frames_are_pymavlinks_and_decoding_them_is_left_to_it(cls):
    rng = random.Random(7)
    key = bytes(range(32))
    for _ in range(5):
        args, seq, link, ts = _args(cls, rng), rng.randint(0, 255), rng.randint(0, 255), rng.randint(0, 2**48 - 2)
        mine, ref = _mav(seq, key, link, ts), _mav(seq, key, link, ts)
        theirs, ours = cls(*args), cls(*args)
        frame = theirs.pack(ref)
        assert codec.pack(ours, mine) == frame
        assert mine.signing.timestamp == ref.signing.timestamp == ts + 1
        _assert_same_object(ours, theirs)
        assert codec.decode(_mav(0), frame) is None  # signed: pymavlink checks the signature
        assert codec.decode(_mav(0, key), cls(*args).pack(_mav(seq))) is None  # a key: pymavlink's unsigned policy


def test_what_the_codec_leaves_to_pymavlink():
    mav = _mav(3)
    frame = bytearray(M.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6).pack(mav))
    assert codec.decode(_mav(0), bytes(frame)) is not None
    bad_crc = bytes(frame[:-1] + bytes([frame[-1] ^ 1]))
    assert codec.decode(_mav(0), bad_crc) is None
    with pytest.raises(M.MAVError, match="CRC"):
        _mav(0).decode(bytearray(bad_crc))
    unknown = bytearray(frame)
    unknown[7:10] = (0xF0, 0xFF, 0x00)  # an id the dialect does not define
    assert codec.decode(_mav(0), bytes(unknown)) is None
    assert isinstance(_mav(0).decode(unknown), M.MAVLink_unknown)
    assert codec.decode(_mav(0), bytes(frame[:-3])) is None  # wrong length
    longer = bytearray(frame[:-2]) + b"\x07\x09"  # a payload longer than the dialect's (a newer sender's)
    longer[1] += 2
    longer += bytes(2)
    longer[-2:] = (M.mcrf4xx(bytes(longer[1:-2]) + bytes((M.MAVLink_attitude_message.crc_extra,)), 0xFFFF)).to_bytes(2, "little")
    _assert_same_object(codec.decode(_mav(0), bytes(longer)), _mav(0).decode(bytearray(longer)))
    v1 = M.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(_mav(0), force_mavlink1=True)
    assert codec.decode(_mav(0), v1) is None  # MAVLink 1: pymavlink's


def test_a_value_that_does_not_fit_raises_pymavlinks_error():
    theirs, ours = M.MAVLink_heartbeat_message(2, 12, 300, 0, 3, 3), M.MAVLink_heartbeat_message(2, 12, 300, 0, 3, 3)
    with pytest.raises(Exception) as ref:
        theirs.pack(_mav(0))
    with pytest.raises(type(ref.value)):
        codec.pack(ours, _mav(0))


def _endpoint_run(monkeypatch, enabled: bool, datagrams: list[bytes]):
    from hil.drivers.mavlink.endpoint import MavEndpoint
    from hil.drivers.mavlink.link import MemoryTransport

    monkeypatch.setattr(codec, "ENABLED", enabled)
    ep = MavEndpoint(MemoryTransport("test"), device="x3d", system_id=255, component_id=190)
    got = [m for d in datagrams for m in ep._parse(d, True)]
    mav = ep.mav
    return got, dict(ep.counts), (mav.total_bytes_received, mav.total_packets_received, mav.total_receive_errors)


def test_an_endpoint_counts_and_takes_the_same_with_and_without_the_codec(monkeypatch):
    """Good frames (one lost in sequence), a bad CRC, an unknown id, garbage, a MAVLink 1 frame and a truncated
    one: the codec's short way and pymavlink's give the same messages and the same counters."""
    sender = _mav(0)
    frames = []
    for i in range(6):
        frames.append(M.MAVLink_attitude_message(i, 0.1 * i, 0, 0, 0, 0, 0).pack(sender))
        sender.seq = (sender.seq + (2 if i == 3 else 1)) % 256
    bad_crc = bytearray(frames[1])
    bad_crc[-1] ^= 0x55
    unknown = bytearray(frames[2])
    unknown[7:10] = (0xF0, 0xFF, 0x00)
    v1 = M.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(M.MAVLink(None, 9, 9), force_mavlink1=True)
    datagrams = [*frames[:3], bytes(bad_crc), bytes(unknown), b"\x00garbage", v1, frames[3][:-4], *frames[3:]]
    fast = _endpoint_run(monkeypatch, True, datagrams)
    slow = _endpoint_run(monkeypatch, False, datagrams)
    assert fast[1] == slow[1] and fast[2] == slow[2]
    assert fast[1]["seq_lost"] == 1 and fast[1]["bad_crc"] == 1 and fast[1]["unknown_id"] == 1
    assert fast[1]["truncated"] + fast[1]["bad_length"] >= 1
    assert len(fast[0]) == len(slow[0]) == 7
    for a, b in zip(*(fast[0], slow[0])):
        _assert_same_object(a, b)
