"""The generated per-message codecs (hil.drivers.can.codec) against cantools, signal for signal.

Every message of the shipped DBCs, and a DBC of the edge cases (big-endian, signed, scale and offset, integer
scale, choices, both byte orders in one frame, a 64-byte CAN FD frame, an extended ID) must give cantools'
bytes and cantools' values -- the same type, the same float bits -- for random payloads and values, in and
out of range; multiplexed and float messages are cantools' own (``fast`` False) and still agree.
"""

import math
import random

import cantools
import pytest

from hil.drivers.can import dbc as dbcs
from hil.drivers.can.codec import codec

EDGE_DBC = """VERSION ""
BS_:
BU_: A B
BO_ 300 BigEndian: 8 A
 SG_ Speed : 7|16@0- (0.01,-5) [-300|300] "m/s" B
 SG_ Temp : 23|8@0+ (0.5,-40) [-40|87.5] "degC" B
 SG_ Mode : 29|3@0+ (1,0) [0|7] "" B
 SG_ Odd : 26|11@0- (3,100) [-2972|3169] "" B
 SG_ Flag : 63|1@0+ (1,0) [0|1] "" B
BO_ 301 Mixed: 8 A
 SG_ Lo : 0|12@1- (0.25,1.5) [-510|513] "" B
 SG_ Hi : 39|12@0+ (1,0) [0|4095] "" B
 SG_ Step : 44|20@1+ (2,-7) [-7|2097143] "" B
BO_ 2147484000 Extended: 3 A
 SG_ Gear : 0|4@1+ (1,0) [0|8] "" B
 SG_ Torque : 4|20@1- (0.1,0) [-52428.8|52428.7] "N.m" B
BO_ 302 Wide: 64 A
 SG_ First : 0|32@1- (1e-05,0) [-21474|21474] "" B
 SG_ Far : 480|32@1+ (1,0) [0|4294967295] "" B
 SG_ Last : 511|8@0+ (1,0) [0|255] "" B
BO_ 303 Unbounded: 2 A
 SG_ Raw : 0|10@1- (1,0) [0|0] "" B
 SG_ Scaled : 10|6@1+ (0.3,0.1) [0|0] "" B
BO_ 304 Muxed: 8 A
 SG_ Selector M : 0|8@1+ (1,0) [0|3] "" B
 SG_ Alpha m0 : 8|16@1- (0.1,0) [-100|100] "" B
 SG_ Beta m1 : 8|8@1+ (1,0) [0|255] "" B
BO_ 305 Floaty: 8 A
 SG_ Value : 0|32@1- (1,0) [-1e9|1e9] "" B
 SG_ Count : 32|8@1+ (1,0) [0|255] "" B
BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","StandardCAN_FD","ExtendedCAN_FD";
BA_ "VFrameFormat" BO_ 302 14;
VAL_ 300 Mode 0 "Off" 1 "Idle" 2 "Run" 7 "Error" ;
VAL_ 301 Hi 4095 "Invalid" ;
SIG_VALTYPE_ 305 Value : 1;
"""


def _edge_db():
    return cantools.database.load_string(EDGE_DBC, "dbc", strict=False)


def _messages():
    out = []
    for path in dbcs.builtin().values():
        out += [(f"{path.rsplit('/', 1)[-1]}:{m.name}", m) for m in dbcs.load(path).messages]
    out += [(f"edge:{m.name}", m) for m in _edge_db().messages]
    return out


MESSAGES = _messages()
IDS = [n for n, _ in MESSAGES]


def _same(a, b) -> bool:
    """The same value: type and bits (repr tells -0.0 from 0.0, and every float's last digit)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    return type(a) is type(b) and repr(a) == repr(b)


def _outcome(f, *args, **kwargs):
    try:
        return "ok", f(*args, **kwargs)
    except Exception as exc:  # noqa: BLE001 - the point is to compare whatever both raise
        return type(exc), str(exc)


def _value(rng: random.Random, s, spread: float = 1.0):
    """A value for signal ``s``: in its range mostly, sometimes past it; ints for integer signals."""
    lo = s.minimum if s.minimum is not None else -(2 ** (s.length - 1)) * s.scale
    hi = s.maximum if s.maximum is not None else (2 ** s.length - 1) * s.scale
    if lo == hi == 0:  # a DBC range of [0|0]: none given
        lo, hi = (-(2 ** (s.length - 1)) if s.is_signed else 0) * s.scale + s.offset, 2 ** (s.length - 1) * s.scale
    width = (hi - lo) * spread
    v = rng.uniform(lo - (width - (hi - lo)) / 2, hi + (width - (hi - lo)) / 2)
    if s.scale == 1 and s.offset == 0 and rng.random() < 0.7:
        return int(round(v))
    return v


@pytest.mark.parametrize("name,message", MESSAGES, ids=IDS)
def test_decode_is_cantools(name, message):
    c = codec(message)
    rng = random.Random(name)
    payloads = [bytes(message.length), b"\xff" * message.length]
    payloads += [bytes(rng.getrandbits(8) for _ in range(message.length)) for _ in range(500)]
    for data in payloads + [bytearray(p) for p in payloads[:20]]:
        want = _outcome(message.decode, data, decode_choices=False)
        got = _outcome(c.decode, data)
        assert want[0] == got[0] and (want[0] != "ok" or _same(got[1], want[1])), (name, data.hex(), want, got)
    for data in (b"", bytes(message.length + 1), bytes(max(0, message.length - 1))):  # wrong lengths: cantools' error
        assert _outcome(c.decode, data) == _outcome(message.decode, data, decode_choices=False)


@pytest.mark.parametrize("name,message", MESSAGES, ids=IDS)
@pytest.mark.parametrize("strict", [True, False])
def test_encode_is_cantools(name, message, strict):
    c = codec(message)
    rng = random.Random(f"{name}/{strict}")
    signals = message.signals
    cases = []
    for k in range(600):  # in range, then up to 1.5x the range's width (out of range, overflowing fields)
        spread = 1.0 if k < 300 else 1.5
        cases.append({s.name: _value(rng, s, spread) for s in signals})
    for s in signals:  # edges, exactly and just past them, NaN, infinity, -0.0, a bool, a choice name, a missing signal
        base = {t.name: (t.minimum if t.minimum is not None else 0) for t in signals}
        for v in (s.minimum, s.maximum, (s.minimum or 0) - abs(s.scale) * 1e-7, (s.maximum or 0) + abs(s.scale) * 2e-6,
                  math.nan, math.inf, -0.0, True):
            if v is not None:
                cases.append({**base, s.name: v})
        if s.choices:
            cases.append({**base, s.name: str(next(iter(s.choices.values())))})
        cases.append({t.name: base[t.name] for t in signals if t is not s})
        cases.append({**base, "NotASignal": 1})
    for values in cases:
        want = _outcome(message.encode, dict(values), strict=strict)
        got = _outcome(c.encode, dict(values), strict=strict)
        assert want == got, (name, values, want, got)


def test_the_shipped_messages_are_generated_and_the_rest_falls_back():
    shipped = [m for n, m in MESSAGES if not n.startswith("edge:") and m.signals]
    assert shipped and all(codec(m).fast for m in shipped)
    edge = {m.name: codec(m).fast for m in _edge_db().messages}
    assert edge == {"BigEndian": True, "Mixed": True, "Extended": True, "Wide": True, "Unbounded": True,
                    "Muxed": False, "Floaty": False}


def test_round_trip_of_a_choice_and_a_big_endian_signed_value():
    m = _edge_db().get_message_by_name("BigEndian")
    c = codec(m)
    data = c.encode({"Speed": -123.45, "Temp": 21.5, "Mode": 2, "Odd": -2000, "Flag": 1})
    assert data == m.encode({"Speed": -123.45, "Temp": 21.5, "Mode": "Run", "Odd": -2000, "Flag": 1})
    assert c.decode(data) == {"Speed": -123.45, "Temp": 21.5, "Mode": 2, "Odd": -2000, "Flag": 1}
