"""Report writers: JUnit XML, report.md with plots, rich tables."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import msgspec
import numpy as np
from rich.console import Console

from hil.checks import ArrayStore, Check, CheckResult, evaluate
from hil.report import PlotSpec, SweepRow, plot_specs, print_summary, print_sweep_summary, write_junit, write_report

MS = 1_000_000


def _run():
    t = np.arange(2000, dtype=np.int64) * MS
    s = t / 1e9
    y = np.where(s >= 0.5, 1 - np.exp(-np.clip(s - 0.5, 0, None) / 0.1), 0.0)
    store = ArrayStore({"plant/speed": (t, y), "timeline/speed_ref": (t[::10], np.where(s[::10] >= 0.5, 1.0, 0.0))})
    checks = msgspec.convert([
        {"kind": "settling_time", "signal": "plant/speed", "ref": "timeline/speed_ref", "window": [0.5, 2], "max": "1s"},
        {"kind": "overshoot", "signal": "plant/speed", "target": 1, "window": [0.5, 2], "max": "5%"},
        {"kind": "bounds", "signal": "plant/speed", "max": 0.9},
        {"kind": "latency", "from": "timeline/speed_ref", "signal": "plant/speed", "threshold": 0.1},
        {"kind": "bounds", "signal": "plant/missing", "max": 1},
    ], list[Check])
    return checks, store, evaluate(checks, store)


def test_junit_parses_with_failure_and_error_counts(tmp_path):
    _, _, results = _run()
    path = write_junit(tmp_path / "junit.xml", "x3d_lqr_step", results, 2.5,
                       properties={"seed": "7", "clock": "virtual"}, error="node 'pid' stalled at t=1.234 s")
    root = ET.parse(path).getroot()
    suite = root.find("testsuite")
    assert suite.get("tests") == "6" and suite.get("failures") == "2" and suite.get("errors") == "1"
    cases = suite.findall("testcase")
    assert [c.get("name") for c in cases][:2] == ["settling_time(plant/speed)", "overshoot(plant/speed)"]
    failed = [c for c in cases if c.find("failure") is not None]
    assert len(failed) == 2 == sum(not r.passed for r in results)
    assert failed[0].find("failure").get("message") == results[2].message
    assert cases[-1].find("error").get("message") == "node 'pid' stalled at t=1.234 s"
    assert {p.get("name"): p.get("value") for p in suite.iter("property")} == {"seed": "7", "clock": "virtual"}


def test_junit_without_failures(tmp_path):
    ok = CheckResult(name="a", kind="bounds", signal="n/p", passed=True, value=1.0, limit="<= 2", unit="",
                     message="fine \x01 <&>")
    root = ET.parse(write_junit(tmp_path / "j.xml", "s", [ok], 0.1)).getroot()
    assert root.get("failures") == "0" and root.get("errors") == "0"
    assert root.find("testsuite/testcase/failure") is None
    assert root.find("testsuite/testcase/system-out").text == "fine ? <&>"


def test_report_writes_markdown_and_plots_deterministically(tmp_path):
    checks, store, results = _run()
    kw = dict(title="x3d_lqr_step", summary={"scenario": "x3d_lqr_step.yaml", "seed": "7", "clock": "virtual"},
              results=results, store=store, plots=plot_specs(checks) + ["timeline/speed_ref"],
              extra_sections={"Faults": "none injected"})
    a = write_report(tmp_path / "a", **kw)
    b = write_report(tmp_path / "b", **kw)
    text = a.read_text()
    assert text == b.read_text()
    assert "**Result: FAILED** — 2 of 5 checks failed." in text
    assert "| settling_time(plant/speed) | plant/speed | 0.392 s (20ms centred median) | <= 1.000 s | PASS |" in text
    assert "## Faults" in text and "plant/missing.value: not plotted" in text
    pngs = sorted(p.name for p in (tmp_path / "a" / "plots").iterdir())
    assert pngs == ["plant_speed.value.png", "timeline_speed_ref.value.png"]
    for name in pngs:
        assert f"(plots/{name})" in text
        data = (tmp_path / "a" / "plots" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        assert data == (tmp_path / "b" / "plots" / name).read_bytes()


def test_plot_specs_merge_checks_per_signal():
    checks, _, _ = _run()
    specs = plot_specs(checks)
    assert [s.signal for s in specs] == ["plant/speed.value", "plant/missing.value"]
    speed = specs[0]
    assert speed.refs == ("timeline/speed_ref.value",) and speed.targets == (1.0,) and speed.limits == (0.9,)
    assert speed.windows == ((500 * MS, 2000 * MS),)
    assert PlotSpec("a/b").refs == ()


def test_print_summary_and_sweep():
    _, _, results = _run()
    console = Console(record=True, width=160, color_system=None)
    print_summary(results, console)
    out = console.export_text()
    assert out.count("PASS") == 3 and "2 of 5 checks failed" in out
    assert "settling_time(plant/speed)" in out and "0.392 s" in out

    console = Console(record=True, width=160, color_system=None)
    print_sweep_summary([SweepRow(params={"kp": 1.5}, passed=5, failed=0, exit_code=0),
                         {"params": {"kp": 3.0, "kd": 0.1}, "passed": 3, "failed": 2, "exit_code": 1}], console)
    out = console.export_text()
    assert "kp" in out and "kd" in out and "check failed" in out and "1 of 2 runs passed" in out
