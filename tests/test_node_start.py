"""How a procs run starts its node processes (``hil.runner.launch``): forked from the runner where that is
safe, else fresh interpreters; the recording is the same bytes either way, and forking is refused where it
is unsafe (other threads, Zenoh started in the process)."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

import pytest

from hil.runner.launch import START_ENV, fork_unsafe, start_method
from tests.conftest import ROOT

SLICE = ROOT / "scenarios" / "motor_speed_pid.yaml"
GROUPS = ["--set", "rig.nodes.motor.process=plant", "--set", "rig.nodes.bridge.process=plant",
          "--set", "rig.nodes.speed.process=control", "--set", "rig.nodes.pid.process=control"]


def _hil_run(out, start: str, *extra: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, **{START_ENV: start})
    return subprocess.run([sys.executable, "-m", "hil.cli", "run", str(SLICE), "--layout", "procs", "--set", "duration=300ms",
                           "--set", "checks=[]", "--out", str(out), "-q", *extra], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=240)


@pytest.mark.parametrize("groups", [False, True], ids=["one node a process", "two process groups"])
def test_forked_and_fresh_node_processes_record_the_same_bytes(tmp_path, groups):
    """`hil run` forks its node processes (asked for: it fails if it cannot) or starts fresh interpreters;
    the recordings are byte-identical, and the same as one process."""
    extra = GROUPS if groups else []
    forked, fresh = _hil_run(tmp_path / "fork", "fork", *extra), _hil_run(tmp_path / "exec", "exec", *extra)
    assert forked.returncode == 0, forked.stderr
    assert fresh.returncode == 0, fresh.stderr
    one = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(SLICE), "--set", "duration=300ms", "--set", "checks=[]",
                          "--out", str(tmp_path / "inproc"), "-q"], cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert one.returncode == 0, one.stderr
    recorded = {k: (tmp_path / k / "recording.mcap").read_bytes() for k in ("fork", "exec", "inproc")}
    assert recorded["fork"] == recorded["exec"] == recorded["inproc"]
    logs = sorted(p.name for p in (tmp_path / "fork" / "logs").iterdir())
    assert logs == (["control.log", "plant.log"] if groups else ["bridge.log", "motor.log", "pid.log", "speed.log"])


def test_a_bad_start_method_is_invalid_input(tmp_path):
    proc = _hil_run(tmp_path / "o", "spawn")
    assert proc.returncode == 2, proc.stderr
    assert f"{START_ENV}: 'spawn' is not one of auto, fork, exec" in " ".join(proc.stderr.split())


def test_no_fork_beside_another_thread(monkeypatch):
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert "other threads" in fork_unsafe()
        monkeypatch.setenv(START_ENV, "auto")
        assert start_method() == "exec"
        monkeypatch.setenv(START_ENV, "fork")
        with pytest.raises(ValueError, match="cannot be forked here: other threads run"):
            start_method()
    finally:
        stop.set()
        t.join()


def test_no_fork_once_zenoh_has_started_in_the_process():
    """A Zenoh session opened (and closed) leaves the runtime's threads: a fork after it would hang."""
    code = ("import zenoh; from hil.runner.launch import fork_unsafe; a = fork_unsafe(); "
            "c = zenoh.Config(); c.insert_json5('scouting/multicast/enabled', 'false'); c.insert_json5('listen/endpoints', '[]'); "
            "s = zenoh.open(c); s.close(); print(a); print(fork_unsafe())")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    before, after = proc.stdout.strip().splitlines()
    assert before == "None"
    assert "native threads run in this process" in after
