"""Refactors change no byte: the recordings of a representative set of shipped scenarios (CAN, CAN error
states, an FMU plant, the force sensor, MAVLink with the X3D, a Kalman filter) against the SHA-256 digests in
tests/data/recording_digests.json, in one process and across processes.

A change meant to alter a recording regenerates the file (`python bench/recording_digests.py --only NAME
--update tests/data/recording_digests.json`) and says why in its commit. The digests hold only in the
environment they were made in (the numerical libraries, the compiler of the FMUs): elsewhere the test is
skipped, saying what differs.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import ROOT

DIGESTS = ROOT / "tests" / "data" / "recording_digests.json"
SCRIPT = ROOT / "bench" / "recording_digests.py"
REPRESENTATIVE = ["motor_speed_pid", "motor_speed_kf", "can/bus_faults", "plants/dc_motor_open_loop",
                  "force_feedback/sensor_faults", "x3d_hover"]


@pytest.mark.parametrize("layout, names", [("inproc", REPRESENTATIVE), ("procs", ["motor_speed_pid", "x3d_hover"])])
def test_shipped_recordings_are_byte_identical_to_the_recorded_digests(layout, names):
    done = subprocess.run([sys.executable, SCRIPT, "--layout", layout, "--check", DIGESTS, "--only", *names],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    if done.returncode == 3:
        pytest.skip(done.stdout.strip())
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.count("same ") == len(names), done.stdout
