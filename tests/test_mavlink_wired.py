"""The X3D as a wiring of nodes: the plant FMU in an ``fmu`` node, the emulated PX4 autopilot in a
``mavlink.autopilot`` node over the ``mavlink`` device, and the paper's controllers in place of the
autopilot's flight control on the same ports. ``mavlink.x3d`` (the same parts with the FMU in-process) keeps
its recordings byte for byte (bench/recording_digests.py); the wiring adds one period of loop delay, so its
trajectory is close to, not equal to, x3d_hover's: the test states how close."""

from __future__ import annotations

import time

import numpy as np
from hil.drivers.mavlink.emulated import COMMAND_PORTS, STATE_PORTS, EmulatedAutopilot
from hil.drivers.mavlink.vehicle import MavlinkVehicle
from hil.record.reader import RecordingSignals
from hil.runner import PASSED, run
from hil.scenario import load
from hil.testing import Harness
from tests.conftest import ROOT

WIRED = ROOT / "scenarios" / "x3d_wired.yaml"
WIRED_PID = ROOT / "scenarios" / "x3d_wired_pid.yaml"
HOVER = ROOT / "scenarios" / "x3d_hover.yaml"


def _run(path, out, layout="inproc"):
    res = run(load(str(path)), layout=layout, out_dir=str(out))
    assert res.exit_code == PASSED, res.error or [r for r in res.results if not r.passed]
    return RecordingSignals.from_file(str(out / "recording.mcap"))


def test_the_autopilot_node_alone_arms_and_commands_a_climb():
    """The autopilot with a driver and the plant's state fed by hand: the driver arms it and takes off, its
    commands go out on the ports a plant (or a paper controller) uses."""
    ap = EmulatedAutopilot("x3d", EmulatedAutopilot.Params(device="x3d"))
    drv = MavlinkVehicle("fc", MavlinkVehicle.Params(device="x3d", arm=True, takeoff=True, takeoff_altitude=3.0,
                                                     tlog=False))
    h = Harness([ap, drv], devices={"x3d": {"mavlink": "emulated"}}, run_id=f"ap-{time.monotonic_ns()}",
                periods={"x3d": "5ms", "fc": "10ms"})
    try:
        assert set(ap.inputs) == set(STATE_PORTS) | {"on_ground"}
        assert {n for n, _ in COMMAND_PORTS} <= set(ap.outputs)
        for n in STATE_PORTS:  # level, at rest on the ground
            h.feed(f"x3d/{n}", 1.0 if n == "qw" else (9.807 if n == "az" else 0.0))
        h.feed("x3d/on_ground", 1.0)
        h.run(until="2s")
        assert ap.pilot.armed and ap.pilot.mode == "takeoff" and ap.pilot.target[2] == 3.0
        assert h.values("x3d/armed")[-1] == 1.0 and h.values("x3d/armed")[0] == 0.0
        thrust = h.values("x3d/thrust")
        assert thrust[0] == 0.0 and 5.29578 < thrust[-1] <= 10.59  # disarmed: off; then climbing
        assert max(abs(v) for v in h.values("x3d/p_cmd")) < 1e-9  # straight up
        assert drv.ep.counts["packets_rx"] > 100 and drv.last_hb_rx is not None
    finally:
        h.close()


def test_the_wired_x3d_flies_x3d_hover_close_to_the_in_process_one_and_repeats(tmp_path):
    wired = _run(WIRED, tmp_path / "a")
    _run(WIRED, tmp_path / "b", layout="procs")
    assert (tmp_path / "a" / "recording.mcap").read_bytes() == (tmp_path / "b" / "recording.mcap").read_bytes()
    hover = _run(HOVER, tmp_path / "hover")
    worst = {}
    for n in ("x", "y", "z", "vz", "roll", "pitch"):
        t, v = hover.series(f"x3d/{n}_enu")
        tw, vw = wired.series(f"plant/{n}")
        assert np.all(np.isin(t, tw))  # the plant's 5 ms samples include every 20 ms truth sample
        worst[n] = float(np.max(np.abs(v - vw[np.isin(tw, t)])))
    # the command reaches the plant one period (5 ms) later than in mavlink.x3d: millimetres in altitude
    assert worst["z"] < 0.01 and worst["vz"] < 0.02, worst
    assert worst["z"] > 0.0, "one period of loop delay must show; identical would mean no delay"


def test_a_paper_controller_replaces_the_autopilots_flight_control_on_the_same_ports(tmp_path):
    rec = _run(WIRED_PID, tmp_path / "pid")
    t, x = rec.series("plant/x")
    assert abs(x[np.searchsorted(t, 25 * 10**9)] - 1.0) < 0.1  # 1 m east at 25 s
    # the autopilot still serves its telemetry, disarmed: its own thrust stays 0
    _, thrust = rec.series("x3d/thrust")
    assert np.all(thrust == 0.0)
    _, ctl_thrust = rec.series("ctl/thrust")
    assert np.max(ctl_thrust) > 5.0
