"""hil's pytest plugin (entry point ``pytest11``): scenario files as tests, and a fixture for Python tests
against a rig.

- ``pytest scenarios/motor_speed_pid.yaml`` (a scenario file named on the command line, a folder named on
  it, or the ``hil_scenarios`` ini globs / ``--hil-scenarios GLOB``) collects a scenario as one test item
  per check, ``path.yaml::check name``. The scenario runs once, in virtual time unless told otherwise, when
  its first item runs; a failed item says the check's verdict, value, limit, the check's definition and
  the run folder, which is then kept (and named as the ``hil_run_dir`` property in pytest's JUnit). A
  sweep is one item, failing with its failing points.
- ``--hil-seed``, ``--hil-clock``, ``--hil-layout``: as ``hil run``'s; ``--hil-out DIR`` keeps every run
  folder there (default: a temporary folder, removed when every check of the run passed).
- The ``hil_run`` fixture: ``res = hil_run("scenarios/x.yaml", {"rig.nodes.pid.params.kp": 1.2}, seed=3)``
  runs it in ``tmp_path`` and returns the run's result with its recorded signals
  (``res.signals.series("speed/speed")``).

With pytest-xdist, ``-n auto --dist loadfile`` keeps a scenario's items on one worker (one run each);
plain ``-n auto`` also works but may run a scenario on several workers.
"""

from __future__ import annotations

import fnmatch
import os
import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

_SCENARIO = re.compile(r"^(rig|include):", re.M)  # (a scenario may take its rig from a fragment)


def pytest_addoption(parser) -> None:
    group = parser.getgroup("hil", "hil scenarios as tests")
    group.addoption("--hil-scenarios", action="append", default=[], metavar="GLOB",
                    help="collect the scenario files matching GLOB (relative to the rootdir) as tests")
    group.addoption("--hil-seed", type=int, default=None, help="seed of every scenario run (default: its own)")
    group.addoption("--hil-clock", choices=["virtual", "realtime"], default=None,
                    help="clock of every scenario run (default: the scenario's)")
    group.addoption("--hil-layout", choices=["inproc", "procs"], default=None,
                    help="process layout of every scenario run (default: the scenario's)")
    group.addoption("--hil-out", default=None, metavar="DIR",
                    help="keep every run folder under DIR (default: a temporary folder, kept only on failure)")
    parser.addini("hil_scenarios", type="linelist", default=[],
                  help="globs (relative to the rootdir) of scenario files to collect as tests")


def _globs(config) -> list[str]:
    return list(config.getini("hil_scenarios")) + list(config.getoption("hil_scenarios"))


def _named(config, path: Path) -> bool:
    """``path`` was named on the command line, or lies in a folder that was (not pytest's testpaths)."""
    if config.args_source != pytest.Config.ArgsSource.ARGS:
        return False
    for arg in config.args:
        target = Path(config.invocation_params.dir, arg.split("::")[0]).resolve()
        if path == target or target in path.parents:
            return True
    return False


def pytest_collect_file(file_path: Path, parent):
    if file_path.suffix not in (".yaml", ".yml"):
        return None
    config = parent.config
    rel = os.path.relpath(file_path, config.rootpath)
    if not (_named(config, file_path.resolve()) or any(fnmatch.fnmatch(rel, g) for g in _globs(config))):
        return None
    try:
        text = file_path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None
    if not _SCENARIO.search(text) or "fragments" in file_path.parts:  # a rig file, a router's config, a
        return None  # fragment that scenarios include (include:) ...: not a scenario
    return ScenarioFile.from_parent(parent, path=file_path)


class ScenarioFile(pytest.File):
    """A scenario file: one item per check (a sweep: one item)."""

    def collect(self):
        from hil.scenario.errors import ScenarioError
        from hil.scenario.loader import load

        try:
            loaded = load(str(self.path))
        except ScenarioError as exc:
            raise self.CollectError(f"invalid scenario: {exc}") from None
        self.run = _ScenarioRun(self.path, loaded, self.config)
        if loaded.sweep.params or loaded.sweep.seeds > 1:
            yield CheckItem.from_parent(self, name="sweep", index=None)
            return
        if not loaded.scenario.checks:
            yield CheckItem.from_parent(self, name="run", index=None)
            return
        for i, check in enumerate(loaded.scenario.checks):
            yield CheckItem.from_parent(self, name=check.name, index=i)


class CheckFailed(Exception):
    """A check of a scenario run failed, or the run did not finish."""


class CheckItem(pytest.Item):
    def __init__(self, *, index: int | None, **kwargs):
        super().__init__(**kwargs)
        self.index = index
        self.add_marker(pytest.mark.hil_scenario)

    def runtest(self) -> None:
        run = self.parent.run
        outcome = run.outcome()
        if outcome.run_dir:
            self.user_properties.append(("hil_run_dir", outcome.run_dir))
        if self.index is None:  # a sweep, or a scenario without checks: the run's own verdict
            if outcome.exit_code != 0:
                raise CheckFailed(outcome.describe())
            return
        if outcome.error and not outcome.results:
            raise CheckFailed(outcome.describe())
        r = outcome.results[self.index]
        if not r.passed:
            from hil.checks import fmt_value

            raise CheckFailed("\n".join([
                f"{r.verdict} {r.name}: {r.message}",
                f"value {fmt_value(r.value, r.unit)}, limit {r.limit}",
                f"definition: {_definition(run.loaded.document['checks'][self.index])}",
                *([f"run-time fault: {outcome.error}"] if outcome.error else []),
                f"run folder (kept): {outcome.run_dir}",
            ]))

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, CheckFailed):
            return str(excinfo.value)
        return super().repr_failure(excinfo, style)

    def reportinfo(self):
        return self.path, None, self.name


def _definition(check: dict) -> str:
    """A check as the scenario states it, one line of YAML flow."""
    def flow(v):
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k}: {flow(x)}" for k, x in v.items()) + "}"
        if isinstance(v, list):
            return "[" + ", ".join(flow(x) for x in v) + "]"
        return str(v)

    return flow(dict(check))[1:-1]


@dataclass
class _Outcome:
    exit_code: int
    results: list
    error: str | None
    run_dir: str | None

    def describe(self) -> str:
        from hil.runner.run import FAULT, INVALID

        what = {INVALID: "invalid input", FAULT: "run-time fault"}.get(self.exit_code, f"exit code {self.exit_code}")
        failed = [f"  {r.verdict} {r.name}: {r.message}" for r in self.results if not r.passed]
        return "\n".join([f"the run ended with {what}" + (f": {self.error}" if self.error else ""), *failed,
                          f"run folder (kept): {self.run_dir}"])


class _ScenarioRun:
    """One run of a scenario file, made when its first item runs, shared by its items."""

    def __init__(self, path: Path, loaded, config):
        self.path, self.loaded, self.config = path, loaded, config
        self._outcome: _Outcome | None = None

    def outcome(self) -> _Outcome:
        if self._outcome is None:
            self._outcome = self._run()
        return self._outcome

    def _folder(self) -> tuple[str, bool]:
        """(where the run goes, whether to keep it whatever the verdict)."""
        base = self.config.getoption("hil_out")
        name = re.sub(r"[^A-Za-z0-9._-]+", "_", os.path.relpath(self.path.with_suffix(""), self.config.rootpath))
        if base:
            out = Path(base) / name
            if out.exists():
                shutil.rmtree(out)
            return str(out), True
        return tempfile.mkdtemp(prefix=f"hil-{name[-40:]}-"), False

    def _run(self) -> _Outcome:
        opt = self.config.getoption
        out, keep = self._folder()
        if self.loaded.sweep.params or self.loaded.sweep.seeds > 1:
            from hil.scenario.loader import load
            from hil.sweep import run_sweep

            sets = [f"{k}={v}" for k, v in (("seed", opt("hil_seed")), ("clock", opt("hil_clock")),
                                            ("layout", opt("hil_layout"))) if v is not None]
            res = run_sweep(load(str(self.path), overrides=sets), out, workers=1, progress=False)
            failed = [r for r in res.ordered if r.exit_code != 0]
            error = None if not failed else "; ".join(
                f"point {r.params} seed {r.seed}: exit {r.exit_code}" for r in failed[:10])
            outcome = _Outcome(res.exit_code, [], error, out)
        else:
            from hil.runner.run import run

            res = run(self.loaded, seed=opt("hil_seed"), clock=opt("hil_clock"), layout=opt("hil_layout"),
                      out_dir=out)
            outcome = _Outcome(res.exit_code, res.results, res.error, out)
        if outcome.exit_code == 0 and not keep:
            shutil.rmtree(out, ignore_errors=True)
            outcome.run_dir = None
        return outcome


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", "hil_scenario: a check of a hil scenario file (collected by hil's plugin)")


def pytest_report_header(config) -> str | None:
    globs = _globs(config)
    return f"hil: scenario files collected from {', '.join(globs)}" if globs else None


@dataclass
class HilRun:
    """What ``hil_run`` returns: the run's result, its folder and its recorded signals."""

    result: Any
    out_dir: Path
    signals: Any

    @property
    def passed(self) -> bool:
        return self.result.exit_code == 0

    def check(self, name: str):
        """The result of the check called ``name``."""
        for r in self.result.results:
            if r.name == name:
                return r
        raise KeyError(f"no check {name!r}; the run has {[r.name for r in self.result.results]}")


@pytest.fixture
def hil_run(tmp_path, request):
    """Run a scenario: ``hil_run(path, overrides={"rig.nodes.pid.params.kp": 1.2}, seed=None, clock=None,
    layout=None)`` -> :class:`HilRun` (``.result``, ``.out_dir``, ``.signals.series(ref)``, ``.check(name)``)."""
    from hil.record import RecordingSignals
    from hil.runner.run import run
    from hil.scenario.loader import load

    count = 0

    def hil_run(scenario: str | os.PathLike, overrides: dict[str, Any] | None = None, *, seed: int | None = None,
                clock: str | None = None, layout: str | None = None) -> HilRun:
        nonlocal count
        count += 1
        path = Path(scenario)
        if not path.is_absolute():
            path = Path(request.config.invocation_params.dir) / path
        sets = [f"{k}={_yaml(v)}" for k, v in (overrides or {}).items()]
        out = tmp_path / f"run{count}"
        res = run(load(str(path), overrides=sets), seed=seed, clock=clock, layout=layout, out_dir=str(out))
        recording = out / "recording.mcap"
        signals = RecordingSignals.from_file(str(recording)) if recording.exists() else None
        return HilRun(res, out, signals)

    return hil_run


def _yaml(value: Any) -> str:
    """An override's value as ``--set`` reads it (YAML flow)."""
    import json

    return value if isinstance(value, str) else json.dumps(value)
