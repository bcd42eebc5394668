"""The import contracts (pyproject ``[tool.importlinter]``, docs/architecture.md) over hil as installed, drivers
included: each is KEPT by the shipped code and BROKEN when one offending import is added to a copy of the
installed tree. (In the editable checkout ``hil.drivers.*`` exist only through setuptools' import finder,
which import-linter does not see: ``.ci/lint-imports`` lints an installed copy, as these tests do.)"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from tests.conftest import ROOT

LINT = Path(sys.executable).with_name("lint-imports")
CONFIG = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
CONTRACTS = {c["name"]: c for c in CONFIG["contracts"]}
CORE_LAYERS = "hil's core layers: each imports only the layers below it"
NO_DRIVER = "the framework imports no driver and no seed system (they register through entry points)"
INDEPENDENT = "drivers are independent of each other (a plant model both need lives in hil.drivers.plant)"
DRIVER_DEPS = "drivers use only the node, exchange, devices, bus and time layers (and hil.drivers.plant)"
SYSTEMS = "the seed systems are independent of each other"


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """hil installed (no dependencies) into a folder of its own, from a clean copy of the sources."""
    tmp = tmp_path_factory.mktemp("installed")
    shutil.copytree(ROOT, tmp / "src", ignore=shutil.ignore_patterns(
        ".venv", ".git", "build", "runs", "*.egg-info", "__pycache__", ".pytest_cache", "*.fmu"))
    res = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-compile", "--target",
                          str(tmp / "site"), str(tmp / "src")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    assert (tmp / "site" / "hil" / "drivers" / "can" / "port.py").is_file()
    return tmp / "site"


def lint(site: Path) -> dict[str, str]:
    """Each contract's verdict (KEPT or BROKEN) for the tree ``site``, linted as .ci/lint-imports does."""
    res = subprocess.run([str(LINT), "--config", str(ROOT / "pyproject.toml"), "--no-cache"], cwd=site,
                         capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(site)})
    text = " ".join(res.stdout.split())  # rich wraps long contract names
    verdicts = {name: m.group(1) for name in CONTRACTS
                if (m := re.search(re.escape(name) + r" (KEPT|BROKEN)", text))}
    assert len(verdicts) == len(CONTRACTS), res.stdout + res.stderr
    assert (res.returncode == 0) == all(v == "KEPT" for v in verdicts.values()), res.stdout
    return verdicts


def test_the_shipped_tree_keeps_every_contract(installed):
    assert set(lint(installed).values()) == {"KEPT"}


OFFENCES = [
    # (file in the installed tree, the import added, the contracts it breaks)
    ("hil/engine/loop.py", "import hil.drivers.can.port", {NO_DRIVER}),
    # (and the systems' independence: omni's report -> hil.report.paper -> x3d's, an indirect import)
    ("hil/report/paper.py", "import hil.systems.x3d.report", {NO_DRIVER, CORE_LAYERS, SYSTEMS}),
    ("hil/drivers/mavlink/wire.py", "import hil.drivers.can.port", {INDEPENDENT}),
    ("hil/drivers/can/port.py", "import hil.cli", {DRIVER_DEPS}),
    ("hil/drivers/fmu/node.py", "import hil.engine.loop", {DRIVER_DEPS}),
    ("hil/drivers/plant/__init__.py", "import hil.drivers.mavlink.wire", {INDEPENDENT}),  # the shared layer sits below
    ("hil/systems/x3d/report.py", "import hil.systems.omni.runs", {SYSTEMS}),
]


@pytest.mark.parametrize("where, line, broken", OFFENCES, ids=[f"{w}: {l}" for w, l, _ in OFFENCES])
def test_an_offending_import_breaks_its_contract(installed, tmp_path, where, line, broken):
    site = tmp_path / "site"
    shutil.copytree(installed, site)
    path = site / where
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a", encoding="utf-8") as f:
        f.write(f"\n{line}  # the offence\n")
    verdicts = lint(site)
    assert {name for name, v in verdicts.items() if v == "BROKEN"} == broken, verdicts


def test_every_package_of_hil_is_placed_in_the_contracts():
    """A new top-level package of hil must be named: as framework (it may import no driver or system) and, unless
    it is one of the layers a driver may use, as forbidden to drivers."""
    installed_names = {"examples"}  # hil.examples is scenarios/ (package-dir): not a folder of hil/
    names = {p.stem for p in (ROOT / "hil").iterdir() if (p.suffix == ".py" and p.stem != "__init__")
             or (p.is_dir() and (p / "__init__.py").is_file())} | installed_names
    framework = {f"hil.{n}" for n in names} - {"hil.drivers", "hil.systems"}
    assert set(CONTRACTS[NO_DRIVER]["source_modules"]) == framework
    driver_may_use = {"hil.exchange", "hil.node", "hil.devices", "hil.bus", "hil.time"}
    assert set(CONTRACTS[DRIVER_DEPS]["forbidden_modules"]) == framework - driver_may_use | {"hil.systems"}
    drivers = {p.name for p in (ROOT / "drivers").iterdir() if (p / "__init__.py").is_file()}
    layers = CONTRACTS[INDEPENDENT]["layers"]
    assert {s.strip() for s in layers[0].split("|")} == drivers - {"plant"} and layers[1] == "(plant)"
    systems = {p.name for p in (ROOT / "hil" / "systems").iterdir() if (p / "__init__.py").is_file()}
    assert set(CONTRACTS[SYSTEMS]["modules"]) == {f"hil.systems.{s}" for s in systems}


def test_a_command_plugin_that_fails_or_takes_a_core_name_is_skipped_with_a_warning(monkeypatch, capsys):
    """hil.commands entry points add subcommands after the core's; a broken one does not take hil down."""
    import importlib.metadata as md

    from hil.cli import build_parser

    real = md.entry_points

    def entry_points(group=None, **kw):
        found = list(real(group=group, **kw))
        if group == "hil.commands":
            found += [md.EntryPoint("broken", "no_such_module_xyz:register", group),
                      md.EntryPoint("run", "hil.systems.omni.command:register", group)]
        return found

    monkeypatch.setattr(md, "entry_points", entry_points)
    parser = build_parser()
    err = capsys.readouterr().err
    assert "command 'broken' (no_such_module_xyz:register) is unavailable: ModuleNotFoundError" in err
    assert "command 'run' of hil.systems.omni.command:register is skipped" in err
    commands = parser._subparsers._group_actions[0].choices
    assert {"fmu", "import", "calibrate", "run"} <= set(commands) and "broken" not in commands
    assert commands["run"].get_default("fn").__name__ == "cmd_run"  # the core's, not the plugin's
