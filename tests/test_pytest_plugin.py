"""hil's pytest plugin, run by pytester: scenario files collected as one test per check, the failure's
details, the run folder kept for a failure, the options, the ini globs and the hil_run fixture."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

pytest_plugins = ["pytester"]

SCENARIO = """\
name: first_order
seed: 5
duration: 150ms
rig:
  nodes:
    - {name: plant, type: "tests.nodes:FirstOrder", period: 1ms, params: {tau: 0.02, k: 1.0}}
    - {name: pid, type: pid, period: 1ms, params: {kp: 4.0, ki: 10.0, u_min: -5, u_max: 5}}
wiring: [timeline/ref -> pid/setpoint, plant/y -> pid/measurement, pid/u -> plant/u]
signals: {ref: {initial: 0}}
timeline:
  - {at: 10ms, set: {ref: 1.0}}
  - {at: 0s, fault: {on: pid/measurement, kind: noise, std: 0.05}}
checks:
  - {name: within supply, kind: bounds, signal: pid/u, min: -5, max: 5}
  - {name: tracks tightly, kind: rmse, signal: plant/y, ref: timeline/ref, window: [50ms, 150ms], max: 0.0001}
"""


def test_one_item_per_check_and_a_failure_says_value_limit_definition_and_folder(pytester):
    pytester.makefile(".yaml", s=SCENARIO)
    res = pytester.runpytest_subprocess("s.yaml", "-v", "--junitxml=j.xml")
    res.assert_outcomes(passed=1, failed=1)
    res.stdout.fnmatch_lines(["*s.yaml::within supply PASSED*", "*s.yaml::tracks tightly FAILED*"])
    out = res.stdout.str()
    assert "FAIL tracks tightly: rmse" in out
    assert "limit <= max 0.0001" in out or "limit <= 0.0001" in out
    assert "definition: name: tracks tightly, kind: rmse, signal: plant/y, ref: timeline/ref" in out
    folder = re.search(r"run folder \(kept\): (\S+)", out).group(1)
    assert (pytester.path / folder if not folder.startswith("/") else __import__("pathlib").Path(folder)).joinpath(
        "recording.mcap").exists()
    cases = {c.get("name"): c for c in ET.parse(pytester.path / "j.xml").getroot().iter("testcase")}
    props = {p.get("name"): p.get("value") for p in cases["tracks tightly"].iter("property")}
    assert props["hil_run_dir"] == folder


def test_a_passing_run_leaves_no_folder_unless_asked_and_the_options_reach_the_run(pytester):
    pytester.makefile(".yaml", s=SCENARIO.replace("max: 0.0001", "max: 0.5"))
    res = pytester.runpytest_subprocess("s.yaml")
    res.assert_outcomes(passed=2)
    assert "run folder" not in res.stdout.str()
    res = pytester.runpytest_subprocess("s.yaml", "--hil-seed", "7", "--hil-out", "kept")
    res.assert_outcomes(passed=2)
    resolved = (pytester.path / "kept" / "s" / "scenario.yaml").read_text()
    assert "seed: 7" in resolved and "clock: virtual" in resolved


def test_ini_globs_and_folders_collect_scenarios_but_not_other_yaml(pytester):
    rigs = pytester.mkdir("rigs")
    (rigs / "a.yaml").write_text(SCENARIO.replace("max: 0.0001", "max: 0.5"))
    (rigs / "bench-rig.yaml").write_text("devices:\n  can0: {can: emulated}\n")  # a rig file: no test
    pytester.makeini("[pytest]\nhil_scenarios = rigs/*.yaml\n")
    res = pytester.runpytest_subprocess("--collect-only", "-q")
    assert "rigs/a.yaml::within supply" in res.stdout.str() and "bench-rig" not in res.stdout.str()
    pytester.makeini("[pytest]\n")
    res = pytester.runpytest_subprocess("--collect-only", "-q")  # no glob, no argument: nothing of hil's
    assert "rigs/a.yaml" not in res.stdout.str()
    res = pytester.runpytest_subprocess("rigs", "--collect-only", "-q")  # the folder named: its scenarios
    assert "rigs/a.yaml::tracks tightly" in res.stdout.str()


def test_an_invalid_scenario_is_a_collection_error_naming_file_and_line(pytester):
    pytester.makefile(".yaml", s=SCENARIO.replace("duration: 150ms", "duration: soon"))
    res = pytester.runpytest_subprocess("s.yaml")
    assert res.ret != 0
    res.stdout.fnmatch_lines(["invalid scenario: *s.yaml:3: duration: expected a duration*"])


def test_the_hil_run_fixture_returns_the_result_and_its_signals(pytester):
    pytester.makefile(".yaml", s=SCENARIO)
    pytester.makepyfile(test_rig="""
        def test_gain(hil_run):
            res = hil_run("s.yaml", {"rig.nodes.pid.params.kp": 1.0, "checks": []}, seed=3)
            assert res.passed and res.result.plan.seed == 3
            t, y = res.signals.series("plant/y")
            assert len(t) == 151 and t[-1] == 150_000_000 and 0.5 < y[-1] < 1.5
            strict = hil_run("s.yaml")
            assert not strict.passed and not strict.check("tracks tightly").passed
    """)
    pytester.runpytest_subprocess("test_rig.py").assert_outcomes(passed=1)


def test_pytest_xdist_runs_the_scenarios_on_workers(pytester):
    pytester.makefile(".yaml", a=SCENARIO, b=SCENARIO.replace("max: 0.0001", "max: 0.5"))
    res = pytester.runpytest_subprocess("a.yaml", "b.yaml", "-n", "2", "--dist", "loadfile")
    res.assert_outcomes(passed=3, failed=1)


def test_the_guides_hil_run_example_passes(pytester):
    from tests.conftest import ROOT

    guide = (ROOT / "docs" / "guide.md").read_text()
    src = re.search(r"```python\n(def test_a_softer_gain.*?)```", guide, re.S).group(1)
    pytester.makepyfile(test_guide=src.replace('"scenarios/', f'"{ROOT}/scenarios/'))
    pytester.runpytest_subprocess("test_guide.py").assert_outcomes(passed=1)


def test_a_scenario_that_includes_a_fragment_is_collected_and_the_fragment_is_not(pytester):
    """A fragment (``include:``) holds ``rig:`` but is no scenario: in a ``fragments`` folder it is skipped."""
    frag = pytester.mkdir("rigs").joinpath("fragments")
    frag.mkdir()
    head, _, rest = SCENARIO.partition("rig:\n")
    body, _, tail = rest.partition("signals:")
    (frag / "loop.yaml").write_text("rig:\n" + body)
    (pytester.path / "rigs" / "a.yaml").write_text(head + "include: fragments/loop.yaml\nsignals:" + tail)
    pytester.makeini("[pytest]\nhil_scenarios =\n    rigs/*.yaml\n    rigs/fragments/*.yaml\n")
    res = pytester.runpytest_subprocess("--collect-only", "-q")
    out = res.stdout.str()
    assert "rigs/a.yaml::within supply" in out and "loop.yaml" not in out, out
