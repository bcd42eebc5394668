"""can.force_sensor: its DBC through the real bridge on the emulated bus -- resolution, torque from the
lever, sequence and sample clock, zero offset and tare, saturation, and the faults a scenario sets
(stuck, drift, dropped frames)."""

import cantools
import pytest

from hil.drivers.can.bridge import CanBridge
from hil.drivers.can.force_sensor import FORCE_DBC, ForceSensor
from hil.testing import Harness

CAN0 = {"can0": {"can": "emulated"}}
QUIET = dict(noise_force=0.0, noise_torque=0.0, offset_force=0.0, offset_torque=0.0)


def rig(**params):
    sensor = ForceSensor("ft", ForceSensor.Params(device="can0", **params))
    bridge = CanBridge("bridge", CanBridge.Params(device="can0", dbc="force_torque", node="RobotController"))
    return Harness([sensor, bridge], devices=CAN0, periods={"ft": "1ms", "bridge": "1ms"}, offsets={"bridge": "0.5ms"})


def test_dbc_is_the_shipped_one_and_strict():
    db = cantools.database.load_file(FORCE_DBC, strict=True)
    force = db.get_message_by_name("FT_Force")
    assert force.get_signal_by_name("Fy").scale == 0.01 and force.get_signal_by_name("Fy").is_signed
    status = db.get_message_by_name("FT_Status")
    assert status.get_signal_by_name("Temperature").offset == -40  # a DBC offset, decoded by the bridge


def test_a_wrench_arrives_through_the_bridge_within_one_lsb_with_the_lever_torque():
    with rig(**QUIET) as h:
        h.feed("ft/fy", 12.345, at=0)
        h.feed("ft/fz", -3.0, at=0)
        h.run(until="20ms")
        fy = h.values("bridge/FT_Force.Fy")
        assert abs(fy[-1] - 12.345) <= 0.01 / 2 + 1e-9
        assert h.values("bridge/FT_Force.Fz")[-1] == pytest.approx(-3.0)
        # lever (0, 0, 0.05) m: Mx = ry fz - rz fy = -0.05 * 12.345
        assert h.values("bridge/FT_Torque.Mx")[-1] == pytest.approx(-0.05 * 12.345, abs=0.001)
        seq = h.values("bridge/FT_Force.Seq")
        assert seq == [float(i) for i in range(len(seq))]  # one frame a sample, none lost
        stamps = h.values("bridge/FT_Force.stamp")
        assert {round(b - a, 9) for a, b in zip(stamps, stamps[1:])} == {0.001}  # its own 1 ms clock
        assert h.values("bridge/FT_Status.Temperature")[0] == 25.0
        assert h.values("bridge/FT_Status.SamplePeriod")[0] == 1000


def test_zero_offset_is_read_until_a_tare_request_zeroes_it():
    with rig(noise_force=0.0, noise_torque=0.0, offset_force=0.5) as h:
        h.feed("ft/fy", 2.0, at=0)
        h.feed("bridge/FT_Command.TareRequest", 0, at=0)
        h.run(until="30ms")
        before = h.values("bridge/FT_Force.Fy")[-1]
        assert abs(before - 2.0) > 0.01  # the untared sensor reads its offset
        assert h.values("bridge/FT_Force.Tared")[-1] == 0
        h.feed("bridge/FT_Command.TareRequest", 1, at="30ms")  # a change tares once
        h.run(until="60ms")
        assert h.values("bridge/FT_Force.Fy")[-1] == pytest.approx(0.0, abs=0.011)
        assert h.values("bridge/FT_Force.Tared")[-1] == 1
        h.feed("ft/fy", 3.0, at="60ms")
        h.run(until="70ms")
        assert h.values("bridge/FT_Force.Fy")[-1] == pytest.approx(1.0, abs=0.011)  # a change, not the offset


def test_saturation_clips_and_is_reported():
    with rig(full_scale_force=5.0, **QUIET) as h:
        h.feed("ft/fy", 7.5, at=0)
        h.run(until="120ms")
        assert h.values("bridge/FT_Force.Fy")[-1] == 5.0
        assert h.values("bridge/FT_Force.Saturated")[-1] == 1
        assert h.values("bridge/FT_Status.OverRange")[-1] == 1
        assert h.values("bridge/FT_Status.ErrorCode")[-1] == 1  # OverRange
        assert h.values("bridge/FT_Status.SaturationCount")[-1] >= 99


def test_stuck_readings_freeze_and_the_sensor_reports_a_gauge_fault_after_stuck_detect():
    sensor_rig = rig(noise_force=0.05, noise_torque=0.0, offset_force=0.0, offset_torque=0.0)
    with sensor_rig as h:
        h.feed("ft/fy", 1.0, at=0)
        h.run(until="20ms")
        moving = h.values("bridge/FT_Force.Fy")
        assert len(set(moving)) > 3  # noise: the readings move
        h.by_name["ft"].set_param("stuck", True)  # what a timeline `param: {ft.stuck: true}` does
        h.feed("ft/fy", 4.0, at="20ms")
        h.run(until="120ms")
        stuck = h.values("bridge/FT_Force.Fy")[len(moving) + 1:]
        assert len(set(stuck)) == 1 and abs(stuck[0] - 1.0) < 0.3  # the force rose to 4 N; the reading did not
        faults = h.values("bridge/FT_Force.Fault")
        assert faults[len(moving) + 40] == 0 and faults[-1] == 1  # detected after 50 ms without change
        assert h.values("bridge/FT_Status.ErrorCode")[-1] == 2  # GaugeFault


def test_drift_grows_a_bias_while_set_and_keeps_it_after():
    with rig(drift=(0.0, 2.0, 0.0), **QUIET) as h:
        h.feed("ft/fy", 1.0, at=0)
        h.run(until="101ms")
        assert h.values("bridge/FT_Force.Fy")[-1] == pytest.approx(1.0 + 2.0 * 0.099, abs=0.011)
        h.by_name["ft"].set_param("drift", (0.0, 0.0, 0.0))
        h.run(until="200ms")
        assert h.values("bridge/FT_Force.Fy")[-1] == pytest.approx(1.2, abs=0.011)


def test_dropped_frames_leave_gaps_in_seq_drawn_from_the_seed():
    def seqs():
        with rig(drop_probability=0.5, **QUIET) as h:
            h.feed("ft/fy", 1.0, at=0)
            h.run(until="200ms")
            return h.values("bridge/FT_Force.Seq"), h.by_name["ft"].stats["dropped"]

    seq, dropped = seqs()
    assert 60 < dropped < 140 and len(seq) == 200 - dropped
    assert any(b - a > 1 for a, b in zip(seq, seq[1:]))  # the gaps show the loss
    assert seqs() == (seq, dropped)  # the same draws every run


def test_bad_parameters_are_named():
    with pytest.raises(Exception, match="drop_probability"):
        rig(drop_probability=1.5).start()
    with pytest.raises(Exception, match="beyond what the DBC's signals carry"):
        rig(full_scale_force=500.0).start()


def test_sensor_faults_scenario_sees_each_fault_through_the_bridge(tmp_path):
    from hil.runner import FAILED, PASSED, run
    from hil.scenario import load
    from tests.conftest import ROOT

    path = str(ROOT / "scenarios" / "force_feedback" / "sensor_faults.yaml")
    res = run(load(path), out_dir=str(tmp_path / "a"))
    assert res.exit_code == PASSED, [r.message for r in res.results if not r.passed]
    # a sensor that never notices its stuck gauge: the check that looks for the report fails
    res = run(load(path, overrides=["rig.nodes.ft.params.stuck_detect=0"]), out_dir=str(tmp_path / "b"))
    assert res.exit_code == FAILED
    assert [r.name for r in res.results if not r.passed] == ["stuck gauge reported"]
