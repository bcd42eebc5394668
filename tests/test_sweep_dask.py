"""Sweeps on the real Dask engine: an external `dask scheduler` with two `dask worker` processes on
loopback (ports chosen by the OS), one of them killed mid-sweep, and an embedded LocalCluster; every point
must equal the in-process sweep's, recording digest included."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from distributed import Client

from tests.conftest import hil_cli
from tests.test_sweep import NOISY

DASK = str(Path(sys.executable).parent / "dask")
SWEEP = "sweep:\n  params: {rig.nodes.pid.params.kp: [1.0, 4.0]}\n  seeds: 4\n"


def _points(out: Path) -> dict[int, dict]:
    return {r["point"]["index"]: r for r in map(json.loads, (out / "points.jsonl").read_text().splitlines())}


def _outcome(points: dict[int, dict]) -> dict[int, tuple]:
    """What must not depend on where a point ran: its seed, exit code, metrics and recording digest."""
    return {i: (r["point"]["seed"], r["exit_code"], [(c["name"], c["value"]) for c in r["results"]], r["digest"])
            for i, r in points.items()}


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep") / "noisy.yaml"
    path.write_text(NOISY.replace("duration: 150ms", "duration: 400ms") + SWEEP)
    return path


@pytest.fixture(scope="module")
def reference(scenario, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "o"
    proc = hil_cli("sweep", scenario, "--workers", "1", "--out", out)
    assert proc.returncode == 1, proc.stderr  # kp 1 fails its check: exit 1, every point run
    points = _points(out)
    assert len(points) == 8 and len({r["digest"] for r in points.values()}) == 8
    return _outcome(points)


def _start(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=log.open("w"), start_new_session=True)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _wait_for(cond, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def test_external_scheduler_with_a_worker_killed_mid_sweep(scenario, reference, tmp_path):
    sched_file = tmp_path / "scheduler.json"
    procs = [_start([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                     "--scheduler-file", str(sched_file)], tmp_path / "scheduler.log")]
    try:
        _wait_for(sched_file.exists, 30, "the scheduler file")
        # No nanny: a killed worker stays dead, and the scheduler must move its points to the other one.
        workers = [_start([DASK, "worker", "--scheduler-file", str(sched_file), "--nthreads", "1", "--no-nanny",
                           "--no-dashboard", "--host", "127.0.0.1", "--name", f"w{i}"], tmp_path / f"w{i}.log")
                   for i in range(2)]
        procs += workers
        _wait_for(lambda: all("Registered to" in (tmp_path / f"w{i}.log").read_text() for i in range(2)), 30,
                  "two workers")
        out = tmp_path / "o"
        # The client is connected before the sweep starts: on a loaded machine, connecting after the first
        # point could take longer than the rest of the sweep, and w1 would never be seen running a point.
        with Client(scheduler_file=str(sched_file), timeout="30s") as client:
            w1 = next(a for a, w in client.scheduler_info()["workers"].items() if w["name"] == "w1")
            sweep = subprocess.Popen([sys.executable, "-m", "hil.cli", "sweep", str(scenario), "--scheduler",
                                      str(sched_file), "--out", str(out)], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
            procs.append(sweep)
            running: list[str] = []

            def w1_is_running() -> bool:
                assert sweep.poll() is None, "the sweep ended before w1 was seen running a point"
                running.extend(client.processing().get(w1, ()))
                return bool(running)

            _wait_for(w1_is_running, 120, "a point on w1")
            os.killpg(workers[1].pid, signal.SIGKILL)  # mid-run: the scheduler says w1 is running `running`
        stdout, stderr = sweep.communicate(timeout=90)
        assert sweep.returncode == 1, stderr
        points = _points(out)
        assert _outcome(points) == reference
        # The points w1 was running when it died were run again, on w0.
        for key in running:
            assert points[int(key.rsplit("-", 1)[1])]["host"].endswith(f":{workers[0].pid}")
        assert "on tcp://127.0.0.1:" in " ".join(stderr.split())
    finally:
        for p in reversed(procs):
            _stop(p)


def test_local_cluster_gives_the_same_points(scenario, reference, tmp_path):
    out = tmp_path / "o"
    proc = hil_cli("sweep", scenario, "--workers", "2", "--out", out)
    assert proc.returncode == 1, proc.stderr
    points = _points(out)
    assert _outcome(points) == reference
    assert len({r["host"] for r in points.values()}) == 2  # both worker processes ran points
    assert "local Dask cluster of 2 worker processes" in " ".join(proc.stderr.split())


WEDGED = """\
name: wedged
duration: 100ms
stall_timeout: 0.3
rig:
  nodes:
    - {name: good, type: "tests.nodes:Counter", period: 1ms}
    - {name: bad, type: "tests.nodes:Fault", period: 1ms, params: {phase: step, do: raise, at_step: 10}}
wiring:
  - good/out -> good/inp
sweep:
  params: {rig.nodes.bad.params.do: [spin, hang]}
"""


def test_a_stalled_node_on_a_worker_is_its_points_fault_not_a_lost_point(tmp_path):
    """spin (Python) is interrupted on the worker's thread; hang (blocked in C) gets the last resort, which
    ends the worker after writing the run's outputs: both points are exit 3 naming the node."""
    import dask

    from hil.runner import FAULT
    from hil.scenario import load
    from hil.sweep import run_sweep

    path = tmp_path / "wedged.yaml"
    path.write_text(WEDGED)
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):  # one death is enough here
        res = run_sweep(load(path), str(tmp_path / "o"), workers=2, progress=False)
    assert not res.lost and len(res.results) == 2
    for r in res.ordered:
        assert r.exit_code == FAULT and "'bad'" in r.error and "did not return within 0.3 s" in r.error, r.error
    spin, hang = res.ordered
    assert "worker process was ended" not in spin.error  # interrupted, its worker kept
    assert "ignores interruption" in hang.error and "worker process was ended" in hang.error
