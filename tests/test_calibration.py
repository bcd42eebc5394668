"""``hil calibrate``: the nine kinematic parameters of the omni base fitted on the paper's training subsets.

Noise-free runs (wheel increments from the exact inverse kinematics, the reference the exact arc of the
true robot) pin the algebra: curved subsets recover planted parameters exactly, straight ones cannot
observe R_a, R_b, R_c. Then the real pipeline from a fresh scenario: a small sweep of flower runs through
the FMU, the odometry node and the SLAM-like reference, and the command's table from its recordings."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hil.cli import main
from hil.systems.omni import calibration as cal
from hil.systems.omni.kinematics import FLOWER, NOMINAL, STRATEGIES, inverse, matrix, wheel_targets
from tests.conftest import ROOT

#: Inside the paper's bounds, off-nominal in every parameter (δ in degrees).
PLANTED = np.array([0.2150, 0.2050, 0.1850, 0.1510, 0.1455, 0.1530, 60.8, 179.1, 301.2])
T, STEPS = 0.01, 286


def synthetic_run(name: str, p_true=PLANTED, replicate: int = 0, exact: bool = False) -> cal.Run:
    """Constant nominal wheel speeds for 286 steps; the reference every 250 ms is the true robot's pose by
    Eq. 4 itself (``exact``: its exact arc, which Eq. 4's Euler steps miss by ~1.5 mm over a 1 rad turn)."""
    w = wheel_targets(*FLOWER[name])
    inc = np.tile(w * T, (STEPS, 1))
    tw = np.linalg.solve(matrix(p_true), w)
    t_gt = np.r_[np.arange(0, STEPS * T, 0.25), STEPS * T]
    k_gt = np.round(t_gt / T).astype(int)
    if not exact:
        from hil.systems.omni.kinematics import integrate

        return cal.Run(name, replicate, t_odo=np.arange(STEPS + 1) * round(T * 1e9), increments=inc,
                       t_gt=k_gt * round(T * 1e9), gt=integrate(inc, inverse(p_true))[k_gt])

    def arc(t):
        vx, vy, om = tw
        if abs(om) < 1e-12:
            return np.array([vx * t, vy * t, 0.0])
        th = om * t
        return np.array([(vx * math.sin(th) - vy * (1 - math.cos(th))) / om,
                         (vx * (1 - math.cos(th)) + vy * math.sin(th)) / om, th])

    return cal.Run(name, replicate, t_odo=np.arange(STEPS + 1) * round(T * 1e9), increments=inc,
                   t_gt=np.round(t_gt * 1e9).astype(np.int64), gt=np.array([arc(t) for t in t_gt]))


def runs_of(strategy: str) -> list[cal.Run]:
    return [synthetic_run(n) for n in STRATEGIES[strategy]]


@pytest.mark.parametrize("strategy", ["STB", "STD"])
def test_curved_subsets_recover_planted_parameters_exactly(strategy):
    f = cal.fit(runs_of(strategy), "ls")
    assert np.abs(f.params - PLANTED).max() < 1e-6 and f.cf_cal < 1e-9
    valid = [synthetic_run(n, replicate=1) for n in FLOWER]
    assert cal.metrics(valid, f.Minv)["cf"] < 1e-8 < cal.metrics(valid, inverse(NOMINAL))["cf"]
    # against the exact arc (what the plant does) Eq. 4's own discretisation error is absorbed: a floor
    f = cal.fit([synthetic_run(n, exact=True) for n in STRATEGIES[strategy]], "ls")
    assert 1e-4 < f.cf_cal < 3e-3 and np.abs(f.params[:6] - PLANTED[:6]).max() < 3e-4


def test_differential_evolution_finds_the_same_optimum():
    f = cal.fit(runs_of("STB"), "de", seed=1)
    assert np.abs(f.params[:6] - PLANTED[:6]).max() < 1e-6 and np.abs(f.params[6:] - PLANTED[6:]).max() < 1e-4
    assert f.cf_cal < 1e-5


def test_straight_runs_cannot_observe_the_centre_wheel_distances():
    """STC fits its own runs perfectly yet misses R_a, R_b, R_c and validates badly; the Jacobian of its
    final poses has rank 6 at the nominal robot, the three missing directions entirely along R."""
    o = cal.observability(runs_of("STC"), NOMINAL)
    assert o["rank"] == 6
    share = o["unobservable_share"]
    assert sum(share[k] for k in ("R_a", "R_b", "R_c")) == pytest.approx(3.0, abs=1e-6)
    assert cal.observability(runs_of("STB"), NOMINAL)["rank"] == 9
    f = cal.fit(runs_of("STC"), "ls")
    assert f.cf_cal < 1e-3  # its own final poses: nearly fitted (R only enters at second order)
    assert np.abs(f.params[3:6] - PLANTED[3:6]).max() < 2e-4 < 5e-3 < np.abs(f.params[:3] - PLANTED[:3]).max()
    valid = [synthetic_run(n, replicate=1) for n in FLOWER]
    assert cal.metrics(valid, f.Minv)["cf"] > 10 * cal.fit(runs_of("STB"), "ls").cf_cal + 1e-3


def test_split_and_metrics_follow_the_paper():
    runs = [synthetic_run(n, replicate=k) for n in ("R1", "G1") for k in range(4)]
    train, valid, k = cal.split(runs)
    assert k == 2 and {r.replicate for r in train} == {0, 1} and {r.replicate for r in valid} == {2, 3}
    with pytest.raises(ValueError, match="2 repetitions"):
        cal.split([synthetic_run("R1")])
    m = cal.run_metrics(synthetic_run("G1"), inverse(NOMINAL))
    # the final pose error is CF's: distance and angle (radians inside CF)
    assert m["cf"] == pytest.approx(math.hypot(m["final_dist"], math.radians(m["final_angle_deg"])), rel=1e-12)
    assert m["max_dist"] >= m["rms_dist"] > 0


def test_calibrate_reproduces_its_table_from_a_fresh_scenario(tmp_path):
    """The real pipeline on a small subset: 9 trajectories (STA and STB) x 2 repetitions through the sweep,
    then the table. The curved subset recovers the planted robot (within the reference's noise) and more
    than halves the validation cost; the straight one cannot (the paper's ranking)."""
    from ruamel.yaml import YAML

    yaml = YAML()
    doc = yaml.load((ROOT / "scenarios" / "omni_calibration" / "flower.yaml").read_text())
    doc["sweep"]["params"]["rig.nodes.planner.params.trajectory"] = list(STRATEGIES["STA"] + STRATEGIES["STB"])
    doc["sweep"]["seeds"] = 2
    scenario = tmp_path / "flower_small.yaml"
    with open(scenario, "w") as f:
        yaml.dump(doc, f)
    out = tmp_path / "cal"
    code = main(["calibrate", str(scenario), "--strategies", "STA,STB", "--methods", "ls", "--workers", "1",
                 "--out", str(out), "-q"])
    assert code == 0
    table = json.loads((out / "calibration.json").read_text())
    rows = {r["label"]: r for r in table["rows"]}
    assert set(rows) == {"None", "STA-LS1", "STB-LS1"} and table["n_validation"] == 9
    assert rows["STB-LS1"]["improvement_cf"] > 0.5 > rows["STA-LS1"]["improvement_cf"]
    fitted = rows["STB-LS1"]["fit"]["params"]
    planted = table["planted"]
    assert all(abs(fitted[k] - planted[k]) < 0.01 for k in ("R_a", "R_b", "R_c"))  # within 1 cm of 21.6 cm
    assert all(abs(fitted[k] - planted[k]) < 0.003 for k in ("r_a", "r_b", "r_c"))
    md = (out / "calibration.md").read_text()
    assert "STB-LS1" in md and "unobservable" in md
    # a second time from the same recordings: the same table
    assert main(["calibrate", str(out / "runs"), "--strategies", "STA,STB", "--methods", "ls", "--out",
                 str(tmp_path / "again"), "-q"]) == 0
    assert json.loads((tmp_path / "again" / "calibration.json").read_text()) == table
    # the paper beside it: hil report omni reads this table and the runs beside it
    assert main(["report", "omni", str(out), "--out", str(tmp_path / "report")]) == 0
    report = (tmp_path / "report" / "paper_report.md").read_text()
    assert "| STB-LS1 | STB-Fmin1 | CF_VAL | 0.0691 |" in report and "0.1242" in report
    assert "curved subsets (STB, STD, STE) better than every straight one (STA, STC): paper yes, ours yes" in report
    # the calibrated row of Table 6 is where the reference's noise came from: it says so, the others do not
    t6 = [line for line in report.splitlines() if line.startswith(("| RMS distance |", "| max angle |"))]
    assert t6 and all(("noise was read from this row" in line) == ("| calibrated (paper" in line) for line in t6)
    assert (tmp_path / "report" / "plots" / "omni_flower.png").stat().st_size > 10_000


def test_calibrate_names_a_folder_without_runs(tmp_path, capsys):
    assert main(["calibrate", str(tmp_path)]) == 2
    assert "no recorded runs" in capsys.readouterr().err


def test_hil_report_omni_runs_the_folders_sweep(tmp_path):
    """Given no run folder, ``hil report omni`` runs its scenarios as ``hil run`` would: a sweep runs its
    points (before: one run of the base scenario, which no calibration can use)."""
    from ruamel.yaml import YAML

    yaml = YAML()
    doc = yaml.load((ROOT / "scenarios" / "omni_calibration" / "flower.yaml").read_text())
    doc["sweep"]["params"]["rig.nodes.planner.params.trajectory"] = ["B2"]
    doc["sweep"]["seeds"] = 2
    (tmp_path / "scenarios").mkdir()
    with open(tmp_path / "scenarios" / "flower.yaml", "w") as f:
        yaml.dump(doc, f)
    out = tmp_path / "report"
    assert main(["report", "omni", "--scenarios", str(tmp_path / "scenarios"), "--out", str(out), "--seeds", "2",
                 "-q"]) == 0
    # the sweep is one replicate of the experiment: it runs once a seed, each calibrated on its own
    tables = []
    for k in (1, 2):
        assert len(list((out / "flower" / f"seed-{k}" / "points").iterdir())) == 2
        tables.append(json.loads((out / "flower" / f"seed-{k}" / "calibration.json").read_text()))
        assert tables[-1]["n_validation"] == 1 and "STB-DE1" in {r["label"] for r in tables[-1]["rows"]}
    assert tables[0] != tables[1]  # the reference's noise differs with the seed
    report = (out / "paper_report.md").read_text()
    # ours over the two experiments: mean ± interval (range, seeds) and the verdict from the interval
    t6 = [line for line in report.splitlines() if line.startswith("| RMS distance | uncalibrated |")]
    assert t6 and "(range " in t6[0] and "2 seeds)" in t6[0] and any(v in t6[0] for v in ("within", "above", "below"))
