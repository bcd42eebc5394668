"""Packaging: the built wheel holds every driver and the FMU sources; pyproject lists every package; a node
module beside its scenario is found from any working directory (the rule of ``hil.registry.resolve``)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _env_without_source_tree() -> dict[str, str]:
    """The environment minus PYTHONPATH (conftest puts the repository on it): hil comes from its install."""
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    return env


def _tracked(*folders: str) -> list[Path]:
    """The committed files under ``folders`` (what a clean clone builds) that are still on disk."""
    out = subprocess.run(["git", "ls-tree", "-r", "--name-only", "HEAD", "--", *folders], cwd=ROOT,
                         capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip("not a git checkout")
    return [ROOT / line for line in out.stdout.splitlines() if (ROOT / line).is_file()]


def test_pyproject_lists_every_package_folder():
    """A package folder missing from [tool.setuptools] packages would be missing from the wheel only."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    mapped = {pkg: ROOT / folder for pkg, folder in cfg["package-dir"].items()}
    assert mapped["hil.drivers.plant.sources"] == ROOT / "fmus"
    wanted = set()
    for py in _tracked("hil", "drivers"):
        if py.suffix != ".py":
            continue
        rel = py.parent.relative_to(ROOT).parts
        wanted.add(".".join(("hil", *rel) if rel[0] == "drivers" else rel))
    assert wanted - listed == set(), "add these to [tool.setuptools] packages in pyproject.toml"
    assert all((ROOT / folder).is_dir() for folder in cfg["package-dir"].values())


def test_wheel_holds_drivers_dbc_and_fmu_sources(tmp_path):
    # Built from a clean copy: setuptools reuses build/lib of an in-tree build, which may hold stale files.
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".venv", ".git", "build", "runs", "*.egg-info", "__pycache__", ".pytest_cache", "*.so", "_compiled.json"))
    # (HIL_COMPILE=0: the pure wheel, quick; .ci/wheel builds and runs the compiled one, setup.py)
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path / "dist"),
                           str(src)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "HIL_COMPILE": "0"})
    assert proc.returncode == 0, proc.stderr
    (wheel,) = (tmp_path / "dist").glob("hil-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {
        "hil/cli.py",
        "hil/drivers/__init__.py",
        "hil/drivers/can/bridge.py",
        "hil/drivers/can/dbc/motor.dbc",
        "hil/drivers/plant/build.py",
        "hil/drivers/fmu/node.py",
        "hil/drivers/mavlink/x3d.py",
        "hil/drivers/plant/sources/__init__.py",
        "hil/drivers/plant/sources/common/fmi2_cs.h",
        "hil/drivers/plant/sources/dc_motor/modelDescription.xml",
        "hil/drivers/plant/sources/dc_motor/sources/dc_motor.c",
        "hil/drivers/plant/sources/dc_motor/fmi3/modelDescription.xml",
        "hil/drivers/plant/sources/dc_motor/fmi3/buildDescription.xml",
        "hil/drivers/plant/sources/dc_motor/fmi3/sources/dc_motor_fmi3.c",
        "hil/drivers/plant/sources/x3d/sources/x3d.c",
        "hil/examples/__init__.py",  # the example scenarios (scenarios/): hil run example:NAME, hil init
        "hil/examples/README.md",
        "hil/examples/motor_speed_pid.yaml",
        "hil/examples/sweeps/pid_gains.yaml",
        "hil/examples/rigs/bench-socketcan.yaml",
        "hil/record/layouts/motor_speed_pid.json",  # the Foxglove layouts
        "hil/record/layouts/x3d.json",
        "hil/pytest_plugin.py",
        "hil/drivers/fmu/command.py",  # hil fmu, hil import (hil.commands)
        "hil/systems/omni/command.py",  # hil calibrate
        "hil/systems/x3d/data/x3d_shakeel2022.json",  # each paper's numbers, in its system
        "hil/systems/odometry/data/odometry_lu2021.json",
        "hil/systems/omni/data/omni_palacin2022.json",
        "hil/systems/force_feedback/data/force_feedback_huang2024.json",
    }
    assert expected - names == set()
    # Every FMU source and every driver module of the checkout is in it, nothing from outside hil/.
    for f in _tracked("drivers", "fmus"):
        rel = f.relative_to(ROOT)
        if rel.parts[0] == "fmus" and f.suffix in (".xml", ".c", ".h"):
            assert "hil/drivers/plant/sources/" + "/".join(rel.parts[1:]) in names
        elif rel.parts[0] == "drivers" and f.suffix in (".py", ".dbc"):
            assert "hil/" + rel.as_posix() in names
    assert {n.split("/")[0] for n in names} == {"hil", wheel.name.split("-py3")[0] + ".dist-info"}
    entry_points = zipfile.ZipFile(wheel).read(wheel.name.split("-py3")[0] + ".dist-info/entry_points.txt").decode()
    assert "[pytest11]\nhil = hil.pytest_plugin" in entry_points
    # Drivers and systems reach the core through entry points only (docs/architecture.md).
    for line in ("fmu = hil.drivers.fmu.node:FmuNode", "x3d.pid = hil.systems.x3d.cascade:X3DPID",
                 "calibrate = hil.systems.omni.command:register", "x3d = hil.systems.x3d.report:write_report"):
        assert line in entry_points


SCENARIO = """\
name: local_nodes
duration: 10ms
rig:
  nodes:
    - {name: src, type: "mynodes:Ramp", period: 1ms}
    - {name: gain, type: "mynodes:Gain", period: 1ms, params: {k: 3.0}}
wiring:
  - src/y -> gain/u
"""

NODES = '''\
"""Node types that live beside their scenario."""

from hil.node import Node, Params


class Ramp(Node):
    def setup(self):
        self.y = self.output("y")

    def step(self, t_ns):
        self.y.publish(value=t_ns / 1e9)


class Gain(Node):
    class Params(Params):
        k: float = 2.0

    def setup(self):
        self.u = self.input("u")
        self.y = self.output("y")

    def step(self, t_ns):
        if self.u.msg is not None:
            self.y.publish(value=self.params.k * self.u.value)
'''


def _scenario_with_local_nodes(folder: Path) -> Path:
    folder.mkdir(parents=True)
    (folder / "mynodes.py").write_text(NODES)
    path = folder / "local.yaml"
    path.write_text(SCENARIO)
    return path


def test_node_module_beside_the_scenario_resolves_from_another_cwd(tmp_path):
    scenario = _scenario_with_local_nodes(tmp_path / "scn")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "validate", str(scenario)], cwd=elsewhere,
                          env=_env_without_source_tree(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # ... and relative to the working directory too.
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "validate", "scn/local.yaml"], cwd=tmp_path,
                          env=_env_without_source_tree(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    # The module is found beside the scenario, not anywhere else: elsewhere it is an invalid type (exit 2).
    (elsewhere / "other.yaml").write_text(SCENARIO)
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "validate", "other.yaml"], cwd=elsewhere,
                          env=_env_without_source_tree(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "mynodes" in proc.stdout + proc.stderr


def test_node_module_beside_the_scenario_in_node_processes(tmp_path):
    """Node processes load the scenario through the same loader, so they find the module too."""
    scenario = _scenario_with_local_nodes(tmp_path / "scn")
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(scenario), "--layout", "procs", "-q",
                           "--out", str(tmp_path / "out")], cwd=tmp_path, env=_env_without_source_tree(),
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_same_module_name_beside_two_scenarios_in_one_process(tmp_path):
    from hil import registry

    a = _scenario_with_local_nodes(tmp_path / "a")
    b = _scenario_with_local_nodes(tmp_path / "b")
    (b.parent / "mynodes.py").write_text(NODES.replace("k: float = 2.0", "k: float = 5.0"))
    path_before = list(sys.path)
    try:
        gain_a = registry.resolve("mynodes:Gain", search_path=[str(a.parent)])
        gain_b = registry.resolve("mynodes:Gain", search_path=[str(b.parent)])
        assert gain_a.Params().k == 2.0 and gain_b.Params().k == 5.0
        assert registry.resolve("mynodes:Gain", search_path=[str(b.parent)]) is gain_b  # imported once
        assert sys.path == path_before
    finally:
        sys.modules.pop("mynodes", None)
        registry._FROM_FOLDER.pop("mynodes", None)
