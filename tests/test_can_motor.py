"""can.motor_encoder: closed-form steady state, wrap-around, watchdog, noise determinism, slip; the whole
slice (bridge -> motor ECU -> bridge -> encoder.speed) on the real virtual bus."""

import math

import pytest

from hil.drivers.can.bridge import CanBridge
from hil.drivers.can.dbc import MOTOR_DBC
from hil.drivers.can.motor_encoder import MotorEncoder
from hil.drivers.can.port import LOG_EPOCH
from hil.estimation.encoder import EncoderSpeed
from hil.node import Node, NodeContext
from hil.testing import Harness

CAN0 = {"can0": {"can": "emulated"}}


class Const(Node):
    """A voltage source: ``v`` until ``t_off`` (then it stops publishing)."""

    def __init__(self, name, v, t_off=None):
        super().__init__(name)
        self.v, self.t_off = v, t_off

    def setup(self):
        self.o = self.output("v", unit="V")

    def step(self, t):
        if self.t_off is None or t < self.t_off:
            self.o.publish(value=self.v)


class Bridge(CanBridge):
    """A controller bridge that goes silent (neither reads nor sends) from ``silent_from`` on."""

    silent_from = None

    def step(self, t):
        if self.silent_from is None or t < self.silent_from:
            super().step(t)


def harness(nodes, wires=(), **kw):
    """Every node at 1 ms, as the slice runs."""
    return Harness(nodes, wires=wires, devices=CAN0, periods={n.name: "1ms" for n in nodes}, **kw)


def through(h, t_ns):
    """Every step up to and including ``t_ns``."""
    h.run(until=t_ns + 1)


def trace(h, port):
    return [(t, msg.value) for t, msg in h.published(port)]


def slice_(v=12.0, seed=0, t_off=None, **motor):
    ctl = Bridge("ctl", CanBridge.Params(device="can0", dbc=MOTOR_DBC, node="ControllerECU"), NodeContext("ctl", seed=seed))
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0", **motor), NodeContext("motor", seed=seed))
    sp = EncoderSpeed("speed")
    h = harness([Const("cmd", v, t_off), ctl, me, sp],
                ["cmd/v -> ctl/MotorCommand.Voltage", "ctl/EncoderFeedback.Count -> speed/count"])
    return h, ctl, me


def test_steady_state_matches_closed_form():
    h, ctl, me = slice_(12.0)
    with h:
        through(h, 1_000_000_000)
    p = me.params
    omega_ss = p.Kt * 12.0 / (p.R * p.b + p.Kt * p.Ke)
    assert 20.0 < omega_ss < 40.0
    assert h.values("motor/omega")[-1] == pytest.approx(omega_ss, rel=1e-9)
    assert h.values("motor/current")[-1] == pytest.approx(p.b * omega_ss / p.Kt, rel=1e-6)
    assert h.values("motor/voltage")[-1] == 12.0
    # the encoder speed, averaged over the last 0.5 s, recovers omega (quantisation 2 pi / 16384 per ms)
    speed = h.values("speed/speed")[-500:]
    assert sum(speed) / len(speed) == pytest.approx(omega_ss, rel=1e-3)
    assert ctl.stats["received"] == 1000 and ctl.stats["unknown_id"] == 0


def test_count_wraps_and_matches_ground_truth():
    h, ctl, me = slice_(12.0)
    with h:
        through(h, 1_000_000_000)
    counts = trace(h, "ctl/EncoderFeedback.Count")
    theta = dict(trace(h, "motor/theta"))
    assert all(0 <= c < 16384 for _, c in counts)
    wraps = sum(1 for (_, a), (_, b) in zip(counts, counts[1:]) if b < a)
    assert wraps >= 4  # 29 rad/s for 1 s, minus the run-up: 4.5 revolutions
    for t, c in counts:  # the frame decoded at t was sent at t - 1 ms with the state of that step
        assert c == math.floor(theta[t - 1_000_000] * 16384 / (2 * math.pi)) % 16384
    unwrapped = h.values("speed/angle")[-1]
    # encoder.speed at 1 s holds the count the bridge published at 999 ms, sent by the motor at 998 ms
    assert unwrapped == pytest.approx(theta[998_000_000], abs=2 * math.pi / 16384)


def test_negative_voltage_wraps_downwards():
    h, _, _ = slice_(-12.0)
    with h:
        through(h, 200_000_000)
    assert h.values("motor/omega")[-1] < -20
    assert h.values("speed/angle")[-1] < -4.5  # about -29 rad/s for 0.2 s, minus the run-up


def test_watchdog_drops_to_zero_volts_and_flags_a_fault():
    h, ctl, me = slice_(12.0, command_timeout="20ms")
    # the controller goes silent at 100 ms: its last frame goes at 99 ms, so the motor last receives a
    # command at 100 ms and the watchdog (> 20 ms without one) trips at 121 ms
    ctl.silent_from = 100_000_000
    with h:
        through(h, 200_000_000)
    volts = trace(h, "motor/voltage")
    assert all(v == 12.0 for t, v in volts if 10_000_000 <= t <= 120_000_000)
    assert all(v == 0.0 for t, v in volts if t > 120_000_000)
    assert me.stats["commands"] == 100  # the frames of 0 .. 99 ms, received at 1 .. 100 ms
    assert me.fault and me.stats["watchdog_trips"] == 1


def test_enable_bit_off_means_zero_volts():
    ctl = CanBridge("ctl", CanBridge.Params(device="can0", dbc=MOTOR_DBC, node="ControllerECU"))
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0"))
    with harness([Const("cmd", 12.0), Const("en", 0.0), ctl, me],
                 ["cmd/v -> ctl/MotorCommand.Voltage", "en/v -> ctl/MotorCommand.Enable"]) as h:
        through(h, 50_000_000)
    assert h.values("motor/voltage")[-1] == 0.0 and h.values("motor/omega")[-1] == 0.0


def test_noise_is_deterministic_per_seed():
    def counts(seed):
        h, _, _ = slice_(6.0, seed=seed, noise_counts=4.0)
        with h:
            through(h, 100_000_000)
        return h.values("ctl/EncoderFeedback.Count")

    assert counts(1) == counts(1)
    assert counts(1) != counts(2)


def test_count_noise_is_one_normal_draw_a_reading():
    """The ECU draws its noise a block at a time; each reading's noise is still ``rng.normal(0, std)`` of
    the node's generator, one draw a reading, in order (so recordings are those of one call a reading)."""
    h, _, me = slice_(0.0, seed=5, noise_counts=3.0)  # the shaft stays at 0: a count is its noise
    with h:
        through(h, 600_000_000)  # 601 readings: past two blocks of draws
    rng = me.ctx.rng
    expected = [int(round(rng.normal(0.0, 3.0))) % 16384 for _ in range(600)]
    assert h.values("ctl/EncoderFeedback.Count") == expected  # (published a step after each reading)


def test_slip_loses_a_fraction_of_the_motion():
    h, _, me = slice_(12.0, slip=0.25)
    with h:
        through(h, 200_000_000)
    assert me.theta_enc == pytest.approx(0.75 * me.theta, rel=1e-12)
    angle = h.values("speed/angle")[-1]
    assert angle == pytest.approx(0.75 * dict(trace(h, "motor/theta"))[198_000_000], abs=2 * math.pi / 16384)


def test_can_logs_are_written_and_readable(tmp_path):
    import can

    ctl = CanBridge("ctl", CanBridge.Params(device="can0", dbc=MOTOR_DBC, node="ControllerECU"),
                    NodeContext("ctl", out_dir=str(tmp_path)))
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0", can_log=True), NodeContext("motor", out_dir=str(tmp_path)))
    with harness([ctl, me]) as h:
        through(h, 9_000_000)
    # read after close: closing the devices flushes the logs
    frames = list(can.LogReader(str(tmp_path / "can" / "can0.ctl.log")))
    tx = [m for m in frames if not m.is_rx]
    rx = [m for m in frames if m.is_rx]
    sim = [round(m.timestamp - LOG_EPOCH, 6) for m in tx]  # the log counts simulated time from LOG_EPOCH
    assert sim == [k / 1000 for k in range(10)] and {m.arbitration_id for m in tx} == {0x101}
    assert [round(m.timestamp - LOG_EPOCH, 6) for m in rx] == [k / 1000 for k in range(9)]
    assert {m.arbitration_id for m in rx} == {0x181}
    motor_log = list(can.LogReader(str(tmp_path / "can" / "can0.motor.log")))
    assert sum(not m.is_rx for m in motor_log) == 10


def test_emulated_ecu_writes_no_log_by_default(tmp_path):
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0"), NodeContext("motor", out_dir=str(tmp_path)))
    with harness([me]) as h:
        through(h, 2_000_000)
    assert me.stats["sent"] == 3  # it ran
    assert not (tmp_path / "can" / "can0.motor.log").exists()
