"""can.wheel_encoders: N wheel encoders on the real virtual CAN bus, decoded by the existing can.bridge with
the shipped wheel_encoders.dbc: counts, wrap-around, SYNC and free-running clocks, seeded errors."""

import math

import pytest

from hil.drivers.can import dbc as dbcs
from hil.drivers.can.bridge import CanBridge
from hil.drivers.can.wheel_encoders import WheelEncoders
from hil.drivers.fmu.node import FmuNode
from hil.node import Node, NodeContext, NodeError
from hil.testing import Harness

CAN0 = {"can0": {"can": "emulated"}}
CPR = 16384


class Angles(Node):
    """Wheel angles phi_n = rate_n * t (or speeds omega_n = rate_n with ``speed=True``)."""

    def __init__(self, name, rates, speed=False):
        super().__init__(name)
        self.rates, self.speed = rates, speed

    def setup(self):
        prefix = "omega" if self.speed else "phi"
        self.outs = [self.output(f"{prefix}_{i}") for i in range(1, len(self.rates) + 1)]

    def step(self, t):
        for o, r in zip(self.outs, self.rates):
            o.publish(value=r if self.speed else r * t / 1e9)


def rig(rates, *, speed=False, seed=0, bridge_period="5ms", **params):
    n = len(rates)
    enc = WheelEncoders("enc", WheelEncoders.Params(device="can0", wheels=n, input="speed" if speed else "angle",
                                                    **params), NodeContext("enc", seed=seed))
    br = CanBridge("br", CanBridge.Params(device="can0", dbc="wheel_encoders", node="OdometryHost",
                                          rx=[f"Wheel{i}" for i in range(1, n + 1)]))
    prefix = "omega" if speed else "phi"
    wires = [f"src/{prefix}_{i} -> enc/{prefix}_{i}" for i in range(1, n + 1)]
    h = Harness([Angles("src", rates, speed), enc, br], wires=wires, devices=CAN0,
                periods={"src": "1ms", "enc": "1ms", "br": bridge_period})
    return h, enc, br


def unwrap(counts):
    total, prev = 0, None
    for c in counts:
        c = int(c)
        if prev is not None:
            total += (c - prev + CPR // 2) % CPR - CPR // 2
        prev = c
    return total


def test_dbc_is_shipped_by_name_with_one_id_per_wheel():
    db = dbcs.load(dbcs.resolve("wheel_encoders", NodeContext("x")))
    assert db.get_message_by_name("Sync").frame_id == 0x080 and db.get_message_by_name("Sync").length == 0
    for n in range(1, 5):
        m = db.get_message_by_name(f"Wheel{n}")
        assert (m.frame_id, m.length) == (0x100 + n, 8)
        c = m.get_signal_by_name("Count")
        assert (c.start, c.length, c.minimum, c.maximum) == (0, 14, 0, CPR - 1)
        assert m.get_signal_by_name("SampleTime").scale == 1e-5


def test_sync_frames_share_the_sample_and_counts_wrap_and_match_the_angle():
    # 60 rad/s: 156 counts a ms, ~0.15 rev between two SYNCs at 5 ms; four wheels, two turning backwards
    rates = [60.0, -60.0, 25.0, -3.0]
    h, enc, br = rig(rates)
    with h:
        h.run(until="1001ms")
    assert br.stats["unknown_id"] == 0 and br.stats["decode_error"] == 0
    assert enc.stats["syncs"] == 200 and enc.stats["sent"] == 800
    for n, rate in enumerate(rates, start=1):
        counts = h.published(f"br/Wheel{n}.Count")
        angles = dict(h.published(f"enc/angle_{n}"))
        assert all(0 <= m.value < CPR for _, m in counts)
        # each frame carries (in the bridge's stamp) the time it was sent, with the angle sampled at the SYNC
        stamps = [round(m.value * 1e9) for _, m in h.published(f"br/Wheel{n}.stamp")]
        for t, (_, m) in zip(stamps, counts):
            assert m.value == math.floor(angles[t].value * CPR / (2 * math.pi)) % CPR
        # the SYNC sent at t0 is answered at t0 + 1 ms with the angle at t0: the plant's sample of t0
        assert all(angles[t].value == pytest.approx(rate * (t - 1_000_000) / 1e9, abs=1e-12) for t in stamps)
        expected = (angles[stamps[-1]].value - angles[stamps[0]].value) * CPR / (2 * math.pi)
        assert unwrap(m.value for _, m in counts) == pytest.approx(expected, abs=1)
    w1 = [m.value for _, m in h.published("br/Wheel1.Count")]
    assert sum(1 for a, b in zip(w1, w1[1:]) if b < a) == 9  # 60 rad/s for ~1 s: 9.5 revolutions
    # one SYNC, one sample: every wheel answers with the same sequence and sample time, flagged OnSync
    for n in (2, 3, 4):
        assert h.values(f"br/Wheel{n}.Sequence") == h.values("br/Wheel1.Sequence")
        assert h.values(f"br/Wheel{n}.SampleTime") == h.values("br/Wheel1.SampleTime")
    assert h.values("br/Wheel1.Sequence")[:3] == [0.0, 1.0, 2.0]
    assert set(h.values("br/Wheel1.OnSync")) == {1.0}
    # sampled at the SYNCs (every 5 ms from 0), in 10 us ticks wrapping every 0.65536 s
    stamps = h.values("br/Wheel1.SampleTime")
    assert stamps[0] == 0.0 and stamps[131] == pytest.approx(0.655)
    assert stamps[132] == pytest.approx(0.660 - 0.65536, abs=1e-9)


def test_free_running_clocks_drift_apart():
    # wheel 2's oscillator runs 2000 ppm fast: over 1 s it samples 1/1.002 ms earlier each period
    h, enc, br = rig([10.0, 10.0], sample_clock="free", sample_period="4ms", drift_ppm=[0.0, 2000.0])
    with h:
        h.run(until="2001ms")
    assert set(h.values("br/Wheel1.OnSync")) == {0.0}
    seq1, seq2 = h.values("br/Wheel1.Sequence"), h.values("br/Wheel2.Sequence")
    # 2 s / 4 ms = 500 samples (+1 at t = 0); the fast clock gets one more in the same 2 s
    assert enc.stats["sent"] == 501 + 502 and len(seq1) == 501 - 1 and len(seq2) == 502 - 1
    assert seq1[:4] == [0.0, 1.0, 2.0, 3.0]
    # each sample carries its own clock's time: both count 4 ms periods (10 us ticks, wrapping)
    assert h.values("br/Wheel2.SampleTime")[10] == pytest.approx(0.040)
    # the true angle each wheel sampled: sample 400 of wheel 1 at 1.6 s, of wheel 2 at 1.6 / 1.002 s (between
    # two steps of the plant), sent at the first step at or after it
    a1, a2 = h.published("enc/angle_1"), h.published("enc/angle_2")
    assert a1[400] == (1_600_000_000, a1[400][1]) and a1[400][1].value == pytest.approx(10.0 * 1.6, abs=1e-9)
    assert a2[400][0] == 1_597_000_000 and a2[400][1].value == pytest.approx(10.0 * 1.6 / 1.002, abs=1e-8)  # the instant in whole ns


def test_radius_error_scales_every_count_by_one_plus_epsilon():
    eps = 0.002
    plain, _, _ = rig([40.0])
    scaled, _, _ = rig([40.0], radius_error=eps)
    with plain, scaled:
        plain.run(until="501ms")
        scaled.run(until="501ms")
    a = h_angle = plain.values("enc/angle_1")[-1]
    assert scaled.values("enc/angle_1")[-1] == pytest.approx(a * (1 + eps), rel=1e-12)
    n0 = unwrap(plain.values("br/Wheel1.Count"))
    n1 = unwrap(scaled.values("br/Wheel1.Count"))
    assert n1 == pytest.approx(n0 * (1 + eps), abs=1) and n1 != n0
    assert h_angle > 0


def test_slip_and_noise_are_seeded():
    def counts(seed, **kw):
        h, _, _ = rig([20.0, 20.0], seed=seed, **kw)
        with h:
            h.run(until="301ms")
        return [h.values(f"br/Wheel{n}.Count") for n in (1, 2)], h.values("enc/angle_1")[-1]

    noisy = dict(noise_counts=3.0, slip=0.1, slip_std=0.05)
    a, angle_a = counts(1, **noisy)
    b, angle_b = counts(1, **noisy)
    c, angle_c = counts(2, **noisy)
    clean, angle_clean = counts(1)
    assert a == b and angle_a == angle_b  # the same seed: the same frames
    assert a != c and angle_a != angle_c
    assert a[0] != a[1]  # each wheel draws its own noise and slip
    # slip 0.1 plus |N(0, 0.05)| (mean 0.04): the encoder sees ~86 % of the motion
    assert angle_a / angle_clean == pytest.approx(1 - 0.1 - 0.05 * math.sqrt(2 / math.pi), abs=0.01)
    assert max(abs(x - y) for x, y in zip(clean[0], clean[1])) == 0


def test_speed_input_is_integrated_as_an_fmu_holds_it():
    h, _, _ = rig([3.0, -7.5], speed=True)
    with h:
        h.run(until="1001ms")
    # the speed published at 0 is seen from 1 ms on and held over each step: angle(t) = rate * (t - 1 ms),
    # sampled at each SYNC (t0), sent at t0 + 1 ms
    for n, rate in ((1, 3.0), (2, -7.5)):
        samples = h.published(f"enc/angle_{n}")
        assert len(samples) == 200 and samples[-1][0] == 996_000_000
        for t, m in samples:
            assert m.value == pytest.approx(rate * max(0, t - 2_000_000) / 1e9, rel=1e-12, abs=1e-15)


def test_five_metres_on_the_deck_plant_is_513306_counts():
    """The odometer_deck FMU drives wheel 2 (and 4, backwards) over exactly 5 m: 5 / (2 pi 25.4 mm) rev."""

    class Drive(Node):
        def setup(self):
            self.o = self.output("vx", unit="m/s")

        def step(self, t):
            self.o.publish(value=2.5 if 0 < t <= 2_000_000_000 else 0.0)

    deck = FmuNode("deck", FmuNode.Params(fmu="odometer_deck"))
    enc = WheelEncoders("enc", WheelEncoders.Params(device="can0"))
    br = CanBridge("br", CanBridge.Params(device="can0", dbc="wheel_encoders", node="OdometryHost"))
    wires = ["drive/vx -> deck/vx"] + [f"deck/phi_{i} -> enc/phi_{i}" for i in range(1, 5)]
    h = Harness([Drive("drive"), deck, enc, br], wires=wires, devices=CAN0,
                periods={"drive": "1ms", "deck": "1ms", "enc": "1ms", "br": "5ms"})
    with h:
        h.run(until="2100ms")
    assert h.values("deck/x_rel")[-1] == pytest.approx(5.0, abs=1e-9)
    expected = 5.0 / (2 * math.pi * 0.0254) * CPR
    assert round(expected) == 513306
    assert unwrap(h.values("br/Wheel2.Count")) == pytest.approx(expected, abs=1)
    assert unwrap(h.values("br/Wheel4.Count")) == pytest.approx(-expected, abs=1)
    # wheels 1 and 3 roll across: a floor of -1e-17 rad (sin(pi) in the plant) may read one count below 0
    assert abs(unwrap(h.values("br/Wheel1.Count"))) <= 1 and abs(unwrap(h.values("br/Wheel3.Count"))) <= 1


def test_bad_configuration_is_named():
    ctx = NodeContext("enc")
    ctx.devices.update(__import__("hil.testing", fromlist=["x"]).emulated_devices(CAN0))
    with pytest.raises(NodeError, match="no message Wheel5"):
        WheelEncoders("enc", WheelEncoders.Params(device="can0", wheels=5), ctx).setup()
    with pytest.raises(ValueError, match="slip must be in"):
        WheelEncoders("enc", WheelEncoders.Params(device="can0", slip=1.0), ctx).setup()
    with pytest.raises(ValueError, match="radius_error: expected one number or 4"):
        WheelEncoders("enc", WheelEncoders.Params(device="can0", radius_error=[0.1, 0.2]), ctx).setup()
