"""The X3D paper's experiment (scenarios/x3d_paper): each controller's scenario passes in virtual time, the
LQR one bit-identically in both layouts, and `hil report x3d` puts the paper's Tables 6-8 beside ours."""

from __future__ import annotations

import math
import re

import pytest

from hil.cli import main
from hil.systems.x3d.report import AXES, METRICS, paper_tables, read_run, rankings
from hil.runner import PASSED, run
from hil.scenario import load
from tests.conftest import ROOT

SCENARIOS = ROOT / "scenarios" / "x3d_paper"
CONTROLLERS = ("pid", "lqr", "fuzzy", "mrac")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("x3d_paper")
    for c in CONTROLLERS:
        res = run(load(str(SCENARIOS / f"{c}.yaml")), out_dir=str(out / c))
        assert res.exit_code == PASSED, (c, res.error or [r.message for r in res.results if not r.passed])
    return out


def test_paper_tables_are_complete_and_verbatim():
    paper = paper_tables()
    assert "doi:10.3390/app12189254" in paper["source"]
    for a in AXES:
        for c in CONTROLLERS:
            assert set(paper["tables"][a][c]) == set(METRICS)
    assert paper["tables"]["x"]["lqr"]["settling_time"] == 4.18  # Table 6
    assert paper["tables"]["y"]["mrac"]["peak_time"] == 213.1  # Table 7
    assert paper["tables"]["z"]["fuzzy"]["rise_time"] == 32.75  # Table 8


def test_lqr_meets_the_paper_targets(runs):
    """Issue 11: LQR within 15 % of the paper's settling and rise times on each axis, 0 % overshoot."""
    paper = paper_tables()["tables"]
    lqr = read_run(runs / "lqr")
    assert lqr.controller == "lqr"
    for a in AXES:
        m = lqr.axes[a].metrics
        for k in ("settling_time", "rise_time"):
            assert m[k] == pytest.approx(paper[a]["lqr"][k], rel=0.15), (a, k)
        assert m["overshoot"] < 0.01


@pytest.mark.parametrize("controller", ["lqr", "fuzzy"])
def test_bit_identical_across_layouts(tmp_path, controller):
    """Through the x step (12 s of the scenario: the later checks have no data and fail, the recordings
    must still be the same bytes)."""
    recs = []
    for layout in ("inproc", "procs"):
        res = run(load(str(SCENARIOS / f"{controller}.yaml"), overrides=["duration=12s"]), layout=layout,
                  out_dir=str(tmp_path / layout))
        assert res.error is None and any(r.passed for r in res.results if r.signal == "fc/x")
        recs.append((tmp_path / layout / "recording.mcap").read_bytes())
    assert len(recs[0]) > 100_000 and recs[0] == recs[1]


def test_report_sets_paper_beside_ours(runs, tmp_path):
    assert main(["report", "x3d", *(str(runs / c) for c in CONTROLLERS), "--out", str(tmp_path)]) == 0
    text = (tmp_path / "paper_report.md").read_text()
    names = ("| PID |", "| LQR |", "| Fuzzy Logic |", "| MRAPC with MIT |")
    rows = [line for line in text.splitlines() if line.startswith(names)]
    assert len(rows) == 3 * 4 * 6  # every axis, controller and metric
    assert sum(" | RMS error (m) | " in r for r in rows) == 12
    assert "| LQR | Settling time T_s (s) | 4.18 | 4.34 | +4 % |" in text  # paper, ours, difference
    assert "T_r 32.75 s > T_s 14.21 s" in text  # the paper's inconsistencies are stated, not tuned to
    for a in AXES:
        assert (tmp_path / "plots" / f"x3d_step_{a}.png").stat().st_size > 10_000
    # ours are computed from the recordings: a different run gives different figures
    ours = {c: read_run(runs / c) for c in CONTROLLERS}
    assert ours["pid"].axes["x"].metrics["overshoot"] > 10 > ours["lqr"].axes["x"].metrics["overshoot"]
    ranked = rankings(paper_tables(), ours)
    settling_x = next(r for r in ranked if r["axis"] == "x" and r["metric"] == "settling_time")
    assert settling_x["ours"][0] == "lqr" and not settling_x["consistent"]  # the MRAPC x row contradicts itself
    assert all(math.isfinite(ours["lqr"].axes[a].metrics["settling_time"]) for a in AXES)


def test_report_over_seeds_gives_each_metric_as_mean_interval_and_range_with_a_verdict(tmp_path):
    """`hil report x3d --seeds 2` runs the folder's scenario on seeds 1 and 2; every row is over both."""
    folder = tmp_path / "scenarios"
    folder.mkdir()
    (folder / "lqr.yaml").symlink_to(SCENARIOS / "lqr.yaml")
    out = tmp_path / "report"
    assert main(["report", "x3d", "--scenarios", str(folder), "--seeds", "2", "--workers", "1", "--out", str(out),
                 "-q"]) == 0
    assert sorted(p.name for p in (out / "lqr").iterdir()) == ["seed-1", "seed-2"]
    text = (out / "paper_report.md").read_text()
    assert "| Controller | Metric | Paper | Ours | Difference | Ours vs paper (95 %) | Note |" in text
    rows = [line for line in text.splitlines() if line.startswith("| LQR |")]
    assert len(rows) == 3 * 6
    row = re.compile(r"\| LQR \| Settling time T_s \(s\) \| 4\.18 \| [\d.]+ ± [\d.e-]+ \(range [\d.]+–[\d.]+, 2 seeds\) "
                     r"\| [+-]\d+ % \| (within|above|below) \|")
    assert row.search(text), [r for r in rows if "Settling" in r]
    assert "LQR = 2 runs in" in text


def test_report_of_a_folder_that_is_no_run_is_a_clear_error(tmp_path):
    assert main(["report", "x3d", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
