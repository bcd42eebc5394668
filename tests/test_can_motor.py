"""can.motor_encoder: closed-form steady state, wrap-around, watchdog, noise determinism, slip; the whole
slice (bridge -> motor ECU -> bridge -> encoder.speed) on the real virtual bus."""

import math

import pytest

from hil.drivers.can.bridge import CanBridge
from hil.drivers.can.dbc import MOTOR_DBC
from hil.drivers.can.motor_encoder import MotorEncoder
from hil.drivers.can.testing import Lockstep, context, virtual_device
from hil.estimation.encoder import EncoderSpeed
from hil.node import Node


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


def slice_(v=12.0, seed=0, t_off=None, **motor):
    dev = {"can0": virtual_device()}
    ctl = CanBridge("ctl", CanBridge.Params(device="can0", dbc=MOTOR_DBC, node="ControllerECU"), context("ctl", dev, seed=seed))
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0", **motor), context("motor", dev, seed=seed))
    sp = EncoderSpeed("speed", ctx=context("speed", {}))
    ls = Lockstep([Const("cmd", v, t_off), ctl, me, sp])
    ls.wire("cmd/v", "ctl/MotorCommand.Voltage")
    ls.wire("ctl/EncoderFeedback.Count", "speed/count")
    return ls, ctl, me


def test_steady_state_matches_closed_form():
    ls, ctl, me = slice_(12.0)
    ls.run(1_000_000_000)
    ls.stop()
    p = me.params
    omega_ss = p.Kt * 12.0 / (p.R * p.b + p.Kt * p.Ke)
    assert 20.0 < omega_ss < 40.0
    assert ls.values("motor", "omega")[-1] == pytest.approx(omega_ss, rel=1e-9)
    assert ls.values("motor", "current")[-1] == pytest.approx(p.b * omega_ss / p.Kt, rel=1e-6)
    assert ls.values("motor", "voltage")[-1] == 12.0
    # the encoder speed, averaged over the last 0.5 s, recovers omega (quantisation 2 pi / 16384 per ms)
    speed = ls.values("speed", "speed")[-500:]
    assert sum(speed) / len(speed) == pytest.approx(omega_ss, rel=1e-3)
    assert ctl.stats["received"] == 1000 and ctl.stats["unknown_id"] == 0


def test_count_wraps_and_matches_ground_truth():
    ls, ctl, me = slice_(12.0)
    ls.run(1_000_000_000)
    ls.stop()
    counts = ls.trace[("ctl", "EncoderFeedback.Count")]
    theta = dict(ls.trace[("motor", "theta")])
    assert all(0 <= c < 16384 for _, c in counts)
    wraps = sum(1 for (_, a), (_, b) in zip(counts, counts[1:]) if b < a)
    assert wraps >= 4  # 29 rad/s for 1 s, minus the run-up: 4.5 revolutions
    for t, c in counts:  # the frame decoded at t was sent at t - 1 ms with the state of that step
        assert c == math.floor(theta[t - 1_000_000] * 16384 / (2 * math.pi)) % 16384
    unwrapped = ls.values("speed", "angle")[-1]
    # encoder.speed at 1 s holds the count the bridge published at 999 ms, sent by the motor at 998 ms
    assert unwrapped == pytest.approx(theta[998_000_000], abs=2 * math.pi / 16384)


def test_negative_voltage_wraps_downwards():
    ls, _, _ = slice_(-12.0)
    ls.run(200_000_000)
    ls.stop()
    assert ls.values("motor", "omega")[-1] < -20
    assert ls.values("speed", "angle")[-1] < -4.5  # about -29 rad/s for 0.2 s, minus the run-up


def test_watchdog_drops_to_zero_volts_and_flags_a_fault():
    ls, ctl, me = slice_(12.0, command_timeout="20ms")
    ls.run(100_000_000)
    ls.nodes.remove(ctl)  # the controller goes silent: the motor last receives a command at 100 ms
    ctl.stop()
    ls.run(200_000_000)
    ls.stop()
    volts = ls.trace[("motor", "voltage")]
    assert all(v == 12.0 for t, v in volts if 10_000_000 <= t <= 120_000_000)
    assert all(v == 0.0 for t, v in volts if t > 120_000_000)
    assert me.fault and me.stats["watchdog_trips"] == 1


def test_enable_bit_off_means_zero_volts():
    dev = {"can0": virtual_device()}
    ctl = CanBridge("ctl", CanBridge.Params(device="can0", dbc=MOTOR_DBC, node="ControllerECU"), context("ctl", dev))
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0"), context("motor", dev))
    ls = Lockstep([Const("cmd", 12.0), Const("en", 0.0), ctl, me])
    ls.wire("cmd/v", "ctl/MotorCommand.Voltage")
    ls.wire("en/v", "ctl/MotorCommand.Enable")
    ls.run(50_000_000)
    ls.stop()
    assert ls.values("motor", "voltage")[-1] == 0.0 and ls.values("motor", "omega")[-1] == 0.0


def test_noise_is_deterministic_per_seed():
    def counts(seed):
        ls, _, _ = slice_(6.0, seed=seed, noise_counts=4.0)
        ls.run(100_000_000)
        ls.stop()
        return ls.values("ctl", "EncoderFeedback.Count")

    assert counts(1) == counts(1)
    assert counts(1) != counts(2)


def test_slip_loses_a_fraction_of_the_motion():
    ls, _, me = slice_(12.0, slip=0.25)
    ls.run(200_000_000)
    ls.stop()
    assert me.theta_enc == pytest.approx(0.75 * me.theta, rel=1e-12)
    angle = ls.values("speed", "angle")[-1]
    assert angle == pytest.approx(0.75 * dict(ls.trace[("motor", "theta")])[198_000_000], abs=2 * math.pi / 16384)


def test_can_logs_are_written_and_readable(tmp_path):
    import can

    dev = {"can0": virtual_device()}
    ctl = CanBridge("ctl", CanBridge.Params(device="can0", dbc=MOTOR_DBC, node="ControllerECU"),
                    context("ctl", dev, out_dir=str(tmp_path)))
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0", can_log=True), context("motor", dev, out_dir=str(tmp_path)))
    ls = Lockstep([ctl, me])
    ls.run(9_000_000)
    ls.stop()
    frames = list(can.LogReader(str(tmp_path / "can" / "can0.ctl.log")))
    tx = [m for m in frames if not m.is_rx]
    rx = [m for m in frames if m.is_rx]
    assert [m.timestamp for m in tx] == [k / 1000 for k in range(10)] and {m.arbitration_id for m in tx} == {0x101}
    assert [m.timestamp for m in rx] == [k / 1000 for k in range(9)] and {m.arbitration_id for m in rx} == {0x181}
    motor_log = list(can.LogReader(str(tmp_path / "can" / "can0.motor.log")))
    assert sum(not m.is_rx for m in motor_log) == 10


def test_emulated_ecu_writes_no_log_by_default(tmp_path):
    dev = {"can0": virtual_device()}
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0"), context("motor", dev, out_dir=str(tmp_path)))
    Lockstep([me]).run(2_000_000)
    me.stop()
    assert not (tmp_path / "can" / "can0.motor.log").exists()
