"""Sweeps: the grid, seeds, the merged report, faults that do not stop a sweep, and resumption (in this
process); the real Dask engine is in test_sweep_dask.py."""

from __future__ import annotations

import hashlib
import json
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest

from hil.scenario import load
from hil.sweep import expand, point_seed
from tests.conftest import ROOT, hil_cli

NOISY = """\
name: noisy
seed: 5
duration: 150ms
rig:
  nodes:
    - {name: plant, type: "tests.nodes:FirstOrder", period: 1ms, params: {tau: 0.02, k: 1.0}}
    - {name: pid, type: pid, period: 1ms, params: {kp: 2.0, ki: 10.0, u_min: -5, u_max: 5}}
wiring: [timeline/ref -> pid/setpoint, plant/y -> pid/measurement, pid/u -> plant/u]
signals: {ref: {initial: 0}}
timeline:
  - {at: 10ms, set: {ref: 1.0}}
  - {at: 0s, fault: {on: pid/measurement, kind: noise, std: 0.05}}
checks:
  - {name: tracks, kind: rmse, signal: plant/y, ref: timeline/ref, window: [50ms, 150ms], max: 0.3}
outputs: {report: false}
"""

SWEEP = """\
sweep:
  params: {rig.nodes.pid.params.kp: [1.0, 4.0]}
  seeds: 3
"""


def _points(out):
    return {r["point"]["index"]: r for r in map(json.loads, (out / "points.jsonl").read_text().splitlines())}


def test_grid_cross_zip_and_seeds(write_scenario):
    crossed = expand(load(write_scenario(NOISY + "sweep:\n  rig.nodes.pid.params.kp: [1, 2]\n"
                                                 "  rig.nodes.pid.params.ki: [5, 6, 7]\n")))  # the short form
    assert [tuple(p.params.values()) for p in crossed] == [(1, 5), (1, 6), (1, 7), (2, 5), (2, 6), (2, 7)]
    zipped = expand(load(write_scenario(NOISY + "sweep:\n  params: {rig.nodes.pid.params.kp: [1, 2], "
                                                "rig.nodes.pid.params.ki: [5, 6]}\n  mode: zip\n  seeds: 2\n")))
    assert [(tuple(p.params.values()), p.replicate) for p in zipped] == [((1, 5), 0), ((1, 5), 1), ((2, 6), 0), ((2, 6), 1)]
    seeds = [p.seed for p in zipped]
    assert len(set(seeds)) == 4
    # A stable hash of the sweep's seed and the point: the same in every process and release (not hash()).
    assert point_seed(5, {"rig.nodes.pid.params.kp": 1, "rig.nodes.pid.params.ki": 5}, 0) == seeds[0] == 4035239246
    assert point_seed(6, {"rig.nodes.pid.params.kp": 1, "rig.nodes.pid.params.ki": 5}, 0) != seeds[0]


@pytest.mark.parametrize("sweep, line, message", [
    ("sweep:\n  params: {rig.nodes.pid.params.kp: [1, 2], duration: [1s]}\n  mode: zip\n", 1, "as many values each"),
    ("sweep:\n  params: {rig.nodes.nope.params.kp: [1]}\n", 1, "is not a place in the scenario"),
    ("sweep:\n  params: {rig.nodes.pid.params.kp: [1]}\n  metric: nope\n", 2, "no check named 'nope'"),
    ("sweep:\n  params: {rig.nodes.pid.params.kp: [1]}\n  seeds: 0\n", 2, "seeds must be 1 or more"),
    ("sweep:\n  rig.nodes.pid.params.kp: 1\n", 1, "takes a list of values, got 1"),
])
def test_sweep_section_errors_name_the_line(write_scenario, sweep, line, message):
    path = write_scenario(NOISY + sweep)
    proc = hil_cli("sweep", path, "--workers", "1")
    assert proc.returncode == 2, proc.stderr
    text = proc.stderr.replace("\n", "")
    assert message in text and f"{path.name}:{NOISY.count(chr(10)) + 1 + line}:" in text


def test_a_sweep_over_seeds_checks_each_seed_not_each_document(write_scenario, monkeypatch):
    """2,000 swept seeds: validated as seeds (12-18 s quiet, minutes under load, when each was a whole document);
    a bad one is still named by its index."""
    from hil.scenario import loader
    from hil.scenario import ScenarioError

    calls = []
    real = loader._validate
    monkeypatch.setattr(loader, "_validate", lambda *a, **k: calls.append(1) or real(*a, **k))
    seeds = list(range(2000))
    load(write_scenario(NOISY + f"sweep:\n  params: {{seed: {seeds}}}\n"))
    assert len(calls) == 1  # the document once; the seeds by their type
    seeds[1234] = -3
    with pytest.raises(ScenarioError) as exc:
        load(write_scenario(NOISY + f"sweep:\n  params: {{seed: {seeds}}}\n"))
    assert exc.value.path == "sweep.params.seed[1234]" and ">= 0" in exc.value.message


def test_sweep_in_process_report_junit_and_resume(write_scenario, tmp_path):
    path = write_scenario(NOISY + SWEEP)
    out = tmp_path / "o"
    proc = hil_cli("sweep", path, "--workers", "1", "--out", out)
    assert proc.returncode == 1, proc.stderr  # kp 1 tracks too loosely: a check failed
    done = _points(out)
    assert [done[i]["exit_code"] for i in range(6)] == [1, 1, 1, 0, 0, 0]
    assert len({r["digest"] for r in done.values()}) == 6  # every point its own seed: its own noise
    for i, r in done.items():
        assert (out / "points" / f"{i:04d}" / "recording.mcap").exists() and r["run_dir"].endswith(f"{i:04d}")
    report = (out / "report.md").read_text()
    assert "| rig.nodes.pid.params.kp | passed |" in report and "| 1.0 | ❌ 0/3 |" in report and "| 4.0 | ✅ 3/3 |" in report
    assert (out / "plots/tracks-rig.nodes.pid.params.kp.png").stat().st_size > 1000  # the metric vs kp
    suites = ET.parse(out / "junit.xml").getroot()
    assert [s.get("name") for s in suites] == [f"noisy[kp={kp}#{rep}]" for kp in (1.0, 4.0) for rep in range(3)]
    assert suites.get("tests") == "6" and suites.get("failures") == "3"

    # Interrupted after two points (the third half written): a resume runs only the other four.
    lines = (out / "points.jsonl").read_text().splitlines(keepends=True)
    (out / "points.jsonl").write_text("".join(lines[:2]) + lines[2][:40])
    kept = {json.loads(x)["point"]["index"] for x in lines[:2]}
    stamps = {i: (out / "points" / f"{i:04d}" / "recording.mcap").stat().st_mtime_ns for i in range(6)}
    proc = hil_cli("sweep", path, "--workers", "1", "--resume", out)
    assert proc.returncode == 1, proc.stderr
    again = _points(out)
    assert {i: r["digest"] for i, r in again.items()} == {i: r["digest"] for i, r in done.items()}
    for i in range(6):
        rerun = (out / "points" / f"{i:04d}" / "recording.mcap").stat().st_mtime_ns != stamps[i]
        assert rerun == (i not in kept), i
    assert "2 points resumed" in (out / "report.md").read_text()

    # A changed scenario is another sweep: resuming it into this folder would mix results.
    changed = write_scenario((NOISY + SWEEP).replace("seed: 5", "seed: 6"))
    proc = hil_cli("sweep", changed, "--workers", "1", "--resume", out)
    assert proc.returncode == 2 and "holds another sweep" in " ".join(proc.stderr.split())


def test_a_faulting_point_is_reported_and_the_sweep_goes_on(write_scenario, tmp_path):
    """A node that cannot open its hardware faults its point (exit 3); the other points still run."""
    text = NOISY.replace("rig:\n  nodes:\n", "rig:\n  nodes:\n    - {name: hw, type: \"tests.nodes:Counter\", period: 1ms}\n")
    path = write_scenario(text + 'sweep:\n  rig.nodes.hw.type: ["tests.nodes:Counter", "tests.nodes:FailOpen", '
                                 '"tests.nodes:Counter"]\n')
    out = tmp_path / "o"
    proc = hil_cli("sweep", path, "--workers", "1", "--out", out)
    assert proc.returncode == 3, proc.stderr
    done = _points(out)
    assert [done[i]["exit_code"] for i in range(3)] == [0, 3, 0]
    assert "hw" in done[1]["error"]
    assert "run-time fault" in (out / "report.md").read_text()
    suites = ET.parse(out / "junit.xml").getroot()
    assert suites.get("errors") == "1" and suites[1].find("testcase[@name='run']/error") is not None


def test_hil_run_on_a_sweep_goes_through_the_sweep(write_scenario, tmp_path):
    path = write_scenario(NOISY + SWEEP.replace("seeds: 3", "seeds: 1"))
    proc = hil_cli("run", path, "--out", tmp_path / "o", "--seed", "9", "-q")
    assert proc.returncode == 1, proc.stderr
    done = _points(tmp_path / "o")
    assert [r["point"]["seed"] for r in done.values()] == [point_seed(9, {"rig.nodes.pid.params.kp": kp}, 0)
                                                           for kp in (1.0, 4.0)]
    assert "1 of 2 runs passed" in proc.stdout


def test_run_folders_uploaded_to_an_fsspec_url(write_scenario, tmp_path):
    """With --runs URL each point runs in a scratch folder and its folder is uploaded (here file://, the
    same code path as s3:// or gcs:// with their fsspec packages)."""
    path = write_scenario(NOISY + SWEEP.replace("seeds: 3", "seeds: 1"))
    store = tmp_path / "store"
    proc = hil_cli("sweep", path, "--workers", "1", "--out", tmp_path / "o", "--runs", f"file://{store}")
    assert proc.returncode == 1, proc.stderr
    done = _points(tmp_path / "o")
    for i, r in done.items():
        assert r["run_dir"] == f"file://{store}/{i:04d}"
        recording = (store / f"{i:04d}" / "recording.mcap").read_bytes()
        assert hashlib.sha256(recording).hexdigest() == r["digest"]
        assert (store / f"{i:04d}" / "junit.xml").exists()
    assert not (tmp_path / "o" / "points").exists()
    # A resume puts the rest where the sweep put its first points, without being told again.
    manifest = tmp_path / "o/points.jsonl"
    manifest.write_text(manifest.read_text().splitlines(keepends=True)[0])
    proc = hil_cli("sweep", path, "--workers", "1", "--resume", tmp_path / "o")
    assert proc.returncode == 1, proc.stderr
    assert _points(tmp_path / "o")[1]["run_dir"] == f"file://{store}/0001"
    assert not (tmp_path / "o" / "points").exists()


def test_the_shipped_sweep(tmp_path):
    """scenarios/sweeps/pid_gains.yaml: 3 kp x 2 ki x 3 seeds; one of its points run through `hil sweep`."""
    shipped = ROOT / "scenarios/sweeps/pid_gains.yaml"
    points = expand(load(shipped))
    assert len(points) == 18 and len({p.seed for p in points}) == 18
    proc = hil_cli("sweep", shipped, "--workers", "1", "--out", tmp_path / "o", "--set", "sweep.seeds=1",
                   "--set", "sweep.params={rig.nodes.pid.params.kp: [0.8], rig.nodes.pid.params.ki: [12.0]}")
    assert proc.returncode == 0, proc.stderr
    assert "**1 of 1 runs passed.**" in (tmp_path / "o/report.md").read_text()
    assert len(list((tmp_path / "o/plots").glob("tracks_the_ruckig_profile-*.png"))) == 2


def test_ctrl_c_stops_the_sweep_and_resume_finishes_it(write_scenario, tmp_path):
    """Ctrl-C mid-point: exit 130, the interrupted point is not recorded as done, and --resume runs it and
    the rest, giving the same points as an uninterrupted sweep."""
    path = write_scenario(NOISY.replace("duration: 150ms", "duration: 4s") + SWEEP)  # Ctrl-C lands in a run
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "sweep", str(path), "--workers", "1", "--out", str(out)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not ((out / "points.jsonl").exists() and (out / "points.jsonl").read_text().count("\n") >= 1):
        assert time.monotonic() < deadline and proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "--resume" in stderr
    done = _points(out)
    assert 1 <= len(done) < 6 and all(r["exit_code"] in (0, 1) for r in done.values())
    proc = hil_cli("sweep", path, "--workers", "1", "--resume", out)
    assert proc.returncode == 1, proc.stderr
    assert sorted(_points(out)) == list(range(6))
    assert f"{len(done)} points resumed" in (out / "report.md").read_text()
