"""What a pip user starts from: the examples hil ships (hil run example:NAME), hil init's starter set, and
hil list readable at 80 columns."""

from __future__ import annotations

import os
import re
import subprocess
import sys

from hil import examples, registry
from hil import devices as device_kinds
from tests.conftest import ROOT


def _hil(*args, cwd, columns: int = 80):
    env = {**os.environ, "COLUMNS": str(columns)}
    return subprocess.run([sys.executable, "-m", "hil.cli", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=240, env=env)


def test_the_examples_are_the_scenarios_folder_without_rig_files():
    assert examples.folder().resolve() == (ROOT / "scenarios").resolve()
    names = examples.names()
    assert {"motor_speed_pid", "plants/dc_motor_open_loop", "sweeps/pid_gains", "x3d_gcs"} <= set(names)
    assert not [n for n in names if n.startswith("rigs/")]
    assert examples.resolve("example:motor_speed_pid") == examples.folder() / "motor_speed_pid.yaml"
    for rel in examples.STARTER:
        assert (examples.folder() / rel).is_file(), rel


def test_hil_run_example_from_any_folder(tmp_path):
    proc = _hil("run", "example:motor_speed_pid", "--out", "out", "-q", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out" / "report.html").is_file()
    proc = _hil("run", "example:nope", cwd=tmp_path)
    assert proc.returncode == 2 and "example:nope: no example 'nope'" in proc.stderr


def test_hil_init_copies_a_starter_set_that_runs_from_its_folder(tmp_path):
    proc = _hil("init", "starter", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    starter = tmp_path / "starter"
    assert sorted(p.relative_to(starter).as_posix() for p in starter.rglob("*") if p.is_file()) == sorted(examples.STARTER)
    proc = _hil("validate", "motor_speed_pid.yaml", "--rig", "rigs/bench-socketcan.yaml", cwd=starter)
    assert proc.returncode == 0 and "3 nodes" in proc.stdout, proc.stderr  # the emulated motor stays out
    proc = _hil("run", "motor_speed_pid.yaml", "--out", "runs/a", "-q", cwd=starter)
    assert proc.returncode == 0, proc.stderr
    again = _hil("init", "starter", cwd=tmp_path)
    assert again.returncode == 2 and "already exist" in again.stderr
    assert _hil("init", "starter", "--force", cwd=tmp_path).returncode == 0


def test_hil_list_fits_80_columns_with_a_summary_for_every_type_and_kind(tmp_path):
    proc = _hil("list", cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert max(len(line.rstrip()) for line in lines) <= 80
    assert "…" not in proc.stdout  # nothing truncated
    for name in [*registry.available(), *device_kinds.available()]:
        row = next((line for line in lines if re.match(rf"│ {re.escape(name)} +│", line)), None)
        assert row is not None, name
        assert re.match(rf"│ {re.escape(name)} +│ +\S", row), f"{name}: empty summary"
    assert "device kinds" in proc.stdout and "scenarios in scenarios" in proc.stdout
    # outside the source tree: the examples are listed, as hil run takes them
    elsewhere = _hil("list", "scenarios", cwd=tmp_path)
    assert "example:motor_speed_pid " in elsewhere.stdout and "example:rigs" not in elsewhere.stdout
    wide = _hil("list", "nodes", "--classes", cwd=ROOT, columns=200)
    assert "hil.drivers.mavlink.x3d:EmulatedX3D" in wide.stdout
