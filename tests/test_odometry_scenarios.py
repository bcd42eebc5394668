"""scenarios/odometry (Lu et al. 2021 on the emulated rig): the floating deck meets the paper's class with the
gyro baseline worse, a straight leg reads exactly (1 + eps) x 5 m and is bit-identical across process
layouts (CAN between the plant's process and the odometry computer's), and ``hil report odometry`` puts
the paper's tables beside ours."""

from __future__ import annotations

import pytest

from hil.cli import main
from hil.systems.odometry.report import FROM_INPUT, paper_tables, read_run, straight_rows
from hil.runner import PASSED, run
from hil.scenario import load
from tests.conftest import ROOT

SCENARIOS = ROOT / "scenarios" / "odometry"
#: The first 5 m leg of the X runs (and its checks), for the two-layout comparison.
ONE_LEG = ["duration=6s"]


def _failed(res):
    return res.error or [(r.name, r.message) for r in res.results if not r.passed]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("odometry")
    deck = run(load(str(SCENARIOS / "floating_deck.yaml")), out_dir=str(out / "floating_deck"))
    leg = run(load(str(SCENARIOS / "straight_x.yaml"), overrides=ONE_LEG), out_dir=str(out / "straight_x"))
    return out, deck, leg


def test_every_scenario_is_valid():
    names = sorted(p.stem for p in SCENARIOS.glob("*.yaml"))
    assert names == ["floating_deck", "rotate", "s_curve", "square", "straight_x", "straight_y"]
    for name in names:
        assert load(str(SCENARIOS / f"{name}.yaml")).scenario.name == f"odometry_{name}"


def test_floating_deck_is_in_the_papers_class_and_the_gyro_baseline_is_worse(runs):
    _, deck, _ = runs
    assert deck.exit_code == PASSED, _failed(deck)
    by = {r.name: r for r in deck.results}
    paper = paper_tables()["tables"]["floating_deck"]
    worst = by["max error within the paper's acceptable 3 cm"].value
    assert worst <= 0.03 and abs(worst - paper["max_error_cm"] / 100) <= 0.25 * paper["max_error_cm"] / 100
    rms = by["RMSE at most 25 % above the paper's 1.51 cm"].value
    assert abs(rms - paper["rmse_cm"] / 100) <= 0.25 * paper["rmse_cm"] / 100  # at the shipped seed, in its class
    # the gyro reads the world's yaw, not the deck's: both gyro-based estimates are far off
    assert by["the gyro baseline is worse"].value > 10 * rms
    assert by["the gyro-fused EKF is worse"].value > 5 * rms


def test_a_straight_leg_reads_one_plus_eps_and_is_identical_across_layouts(runs, tmp_path):
    out, _, leg = runs
    assert leg.exit_code == PASSED, _failed(leg)
    by = {r.name: r for r in leg.results}
    assert by["leg 1 error 5 m eps (Table A-1 worst row 1.1 cm)"].value == pytest.approx(5 * 1.0022, abs=3e-5)
    procs = run(load(str(SCENARIOS / "straight_x.yaml"), overrides=ONE_LEG), layout="procs",
                out_dir=str(tmp_path / "procs"))
    assert procs.exit_code == PASSED, _failed(procs)
    assert (out / "straight_x" / "recording.mcap").read_bytes() == (tmp_path / "procs" / "recording.mcap").read_bytes()


def test_report_sets_the_paper_beside_ours(runs, capsys):
    out, _, _ = runs
    report_dir = out / "report"
    assert main(["report", "odometry", str(out / "floating_deck"), str(out / "straight_x"),
                 "--out", str(report_dir)]) == 0
    text = (report_dir / "paper_report.md").read_text()
    assert "Lu, G. He" in text and "| Quantity | Paper | Ours | Difference | Note |" in text
    assert "| four-wheel odometer: max error | 2.43 cm |" in text and "| four-wheel odometer: RMSE | 1.51 cm |" in text
    assert "(not run)" in text  # the rotation, the square... were not given
    assert "181.45" in text or "P2 dtheta" in text  # the paper's own contradictions are listed
    for png in ("odometry_floating_deck_trajectory.png", "odometry_floating_deck_error.png",
                "odometry_straight_x_trajectory.png"):
        assert (report_dir / "plots" / png).stat().st_size > 10_000
    # ours come from the recording: leg 1 read 5 m (1 + eps), the paper's row beside it
    rows = straight_rows(read_run(out / "straight_x"), paper_tables()["tables"]["straight_x"], "x")
    assert rows[0].paper == 500.5 and rows[0].ours == pytest.approx(501.10, abs=0.005)
    assert rows[1].paper == 0.5 and rows[1].ours == pytest.approx(1.10, abs=0.005)


def test_report_over_runs_gives_the_interval_and_the_decks_distribution(runs, tmp_path):
    """Several runs of one experiment fold into one row each (here the same deck run twice: no spread), the
    floating deck's max error with its distribution over the runs, and the rows set from an input say so."""
    out, deck, _ = runs
    assert main(["report", "odometry", str(out / "floating_deck"), str(out / "floating_deck"), str(out / "straight_x"),
                 "--out", str(tmp_path / "r")]) == 0
    text = (tmp_path / "r" / "paper_report.md").read_text()
    worst = 100 * next(r.value for r in deck.results if r.name.startswith("max error"))
    assert f"| four-wheel odometer: max error | 2.43 cm | {worst:.2f} ± 0.00 cm (range {worst:.2f}–{worst:.2f}, 2 seeds) |" in text
    assert f"Max error over 2 runs (1 wave seeds 7 × 1 run seeds 1): mean {worst:.2f} cm" in text
    assert f"{int(worst > 2.43)} of 2 above the paper's 2.43 cm" in text
    # eps came from Table 1's worst leg (1.1 cm): that row says it matches by construction, the others do not
    leg = next(line for line in text.splitlines() if line.startswith("| leg 1: error |"))
    assert "set from this row" not in leg
    worst_leg = {"rows": [{"actual": 501.1, "error": 1.1}, {"actual": 500.5, "error": 0.5}]}
    assert straight_rows(read_run(out / "straight_x"), worst_leg, "x")[1].note == FROM_INPUT


def test_report_of_a_run_of_another_scenario_is_a_clear_error(runs, tmp_path, capsys):
    out, _, _ = runs
    other = run(load(str(ROOT / "scenarios" / "plants" / "odometer_deck_open_loop.yaml")), out_dir=str(tmp_path / "o"))
    assert other.exit_code == PASSED
    assert main(["report", "odometry", str(tmp_path / "o"), "--out", str(tmp_path / "r")]) == 2
    assert "none of the odometry experiments" in capsys.readouterr().err
