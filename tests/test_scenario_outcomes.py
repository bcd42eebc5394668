"""Outputs that tell the truth about a scenario: a run that broke does not PASS its checks, and what
`hil list` shows is the nodes' and scenarios' own text, verbatim."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from hil.runner.run import FAULT, run
from hil.scenario import load
from tests.conftest import hil_cli

CRASH = """\
name: crash
duration: 1s
rig:
  nodes:
    - {name: source, type: "tests.nodes:Counter", period: 1ms}
    - {name: wedged, type: "tests.nodes:Crash", period: 1ms, params: {at_step: 30}}
checks:
  - {kind: bounds, signal: source/out, min: 0, max: 1000}
"""


def test_a_crashed_runs_checks_are_not_evaluable(write_scenario, tmp_path):
    """The bounds check holds over the 29 ms before the crash; it must not PASS a 1 s scenario."""
    res = run(load(write_scenario(CRASH)), out_dir=str(tmp_path / "o"))
    assert res.exit_code == FAULT
    (check,) = res.results
    assert not check.passed and not check.evaluable and check.verdict == "NOT EVALUABLE"
    assert "not evaluable" in check.message and "stayed within" in check.message  # what the data say so far
    suite = ET.parse(tmp_path / "o/junit.xml").getroot().find("testsuite")
    assert suite.get("skipped") == "1" and suite.get("failures") == "0" and suite.get("errors") == "1"
    assert "NOT EVALUABLE" in (tmp_path / "o/report.md").read_text()
    assert "PASS" not in (tmp_path / "o/report.md").read_text().split("## Checks")[1].split("## Plots")[0]


def test_hil_list_shows_text_verbatim(tmp_path):
    """Docstrings and descriptions are shown as written: rich markup in them is text, not styling."""
    (tmp_path / "s.yaml").write_text('name: s\ndescription: "Gains [kp, ki] in [1/s] :100: [/]"\nduration: 1s\n'
                                     "rig: {nodes: [{name: a, type: pid, period: 1ms}]}\n")
    (tmp_path / "bad.yaml").write_text("name: s\nduration: [/]\nrig: {}\n")
    proc = hil_cli("list", "scenarios", "--dir", tmp_path)
    assert proc.returncode == 0, proc.stderr
    text = " ".join(proc.stdout.split())
    assert "Gains [kp, ki] in [1/s] :100: [/]" in text and "invalid:" in text
    proc = hil_cli("list", "nodes")
    assert proc.returncode == 0 and "Traceback" not in proc.stderr
