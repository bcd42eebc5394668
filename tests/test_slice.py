"""The vertical slice (CAN, emulated motor, encoder speed, PID): passes, and is bit-identical across runs and
process layouts; its FMU-motor variant computes the same physics."""

from __future__ import annotations

import numpy as np

from hil.record import RecordingSignals, read_samples
from hil.runner import PASSED, run
from hil.scenario import load
from tests.conftest import ROOT, RT_SETTINGS, assert_held_or_lost, real_time_run

SLICE = ROOT / "scenarios" / "motor_speed_pid.yaml"


def test_default_scenario_passes_and_repeats_bit_for_bit(tmp_path):
    loaded = load(SLICE)
    a = run(loaded, out_dir=str(tmp_path / "a"))
    b = run(loaded, out_dir=str(tmp_path / "b"))
    assert a.exit_code == b.exit_code == PASSED, [r.message for r in a.results if not r.passed]
    assert (tmp_path / "a/recording.mcap").read_bytes() == (tmp_path / "b/recording.mcap").read_bytes()
    # The CAN log of the driver holds every frame both ways, with simulated timestamps (from LOG_EPOCH).
    import can

    from hil.drivers.can.port import LOG_EPOCH

    frames = list(can.LogReader(str(tmp_path / "a/can/can0.bridge.log")))
    assert len(frames) >= 7900 and frames[0].timestamp - LOG_EPOCH < 0.002


def test_slice_layouts_identical_over_udp_multicast(tmp_path):
    """procs: four node processes, CAN over loopback udp_multicast; same bytes as one process."""
    loaded = load(SLICE, overrides=["duration=1.2s", "checks=[]"])
    a = run(loaded, layout="inproc", out_dir=str(tmp_path / "inproc"))
    b = run(loaded, layout="procs", out_dir=str(tmp_path / "procs"))
    assert a.exit_code == b.exit_code == PASSED, (a.error, b.error)
    sa, sb = read_samples(a.recording), read_samples(b.recording)
    assert sorted(sa) == sorted(sb) and all(sa[t] == sb[t] for t in sa)
    assert (tmp_path / "inproc/recording.mcap").read_bytes() == (tmp_path / "procs/recording.mcap").read_bytes()


def test_fmu_motor_matches_the_built_in_model(tmp_path):
    """The dc_motor FMU (RK4) and the motor ECU's exact discretisation agree; the loop behaves the same."""
    a = run(load(SLICE), out_dir=str(tmp_path / "builtin"))
    b = run(load(ROOT / "scenarios" / "motor_speed_pid_fmu.yaml"), out_dir=str(tmp_path / "fmu"))
    assert a.exit_code == b.exit_code == PASSED
    wa = RecordingSignals.from_file(a.recording).series("motor/omega")[1]
    wb = RecordingSignals.from_file(b.recording).series("motor/omega")[1]
    assert len(wa) == len(wb) == 4001
    assert np.max(np.abs(wa - wb)) < 1e-3 and np.max(np.abs(wa)) > 19


def test_slice_passes_in_real_time(tmp_path):
    """The same scenario, paced by the monotonic clock in one process (SCHED_FIFO where allowed): every
    check passes, or -- the machine too busy to hold 1 kHz -- the run says real time was lost, never that
    the controller failed."""
    res = real_time_run(lambda i: run(load(SLICE, overrides=RT_SETTINGS), clock="realtime", out_dir=str(tmp_path / f"rt{i}")),
                        lambda r: r.exit_code == PASSED)
    assert_held_or_lost(res)
    assert 3.9 < res.wall_s < 8.0 and set(res.stats) == {"timeline", "motor", "bridge", "speed", "pid"}


def test_slice_passes_in_real_time_across_processes(tmp_path):
    """Real time, one process per node (CAN over loopback udp_multicast), each under SCHED_FIFO where
    allowed: the checks pass, or the run ends as REALTIME_LOST (never a check failure). Speed is estimated
    over the frames' own stamps, so receive jitter between processes does not fool it."""
    res = real_time_run(lambda i: run(load(SLICE, overrides=RT_SETTINGS), clock="realtime", layout="procs",
                                      out_dir=str(tmp_path / f"rtp{i}")),
                        lambda r: r.exit_code == PASSED)
    assert_held_or_lost(res)
    assert set(res.stats) == {"motor", "bridge", "speed", "pid"}
    if RT_SETTINGS:  # every process applied the settings to its own loop, and said what it got
        assert set(res.realtime) == {"runner", "motor", "bridge", "speed", "pid"}
        assert all("scheduling: asked SCHED_FIFO 80, got SCHED_FIFO 80" in r["settings"] for r in res.realtime.values())
    if res.exit_code == PASSED:  # held: within the default budget (1 % of each node's steps late)
        assert all(s["late"] <= 0.01 * 4001 for s in res.stats.values())
