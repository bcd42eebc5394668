"""The three-wheel omni base of Palacín et al. 2022: exact algebra against the paper (Eq. 6/7, Table A1),
the odometry node (Eq. 4) on wrapping encoder counts, and one flower run end to end — the plant's true
path is the exact arc of its planted kinematics, the odometry is Eq. 4 with the nominal ones, and the
recording is bit-identical across process layouts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.systems.omni import kinematics as omni
from hil.systems.omni.kinematics import FLOWER, NOMINAL, FlowerPlanner, OmniOdometry, integrate, inverse, matrix
from hil.runner import PASSED, run
from hil.scenario import load
from hil.testing import Harness
from tests.conftest import ROOT

FLOWER_YAML = ROOT / "scenarios" / "omni_calibration" / "flower.yaml"

EQ7 = np.array([[-0.0854478398400646, 0.0, 0.0854478398400646],
                [0.0493333333333333, -0.0986666666666667, 0.0493333333333333],
                [0.2529914529914529, 0.2529914529914529, 0.2529914529914529]])


def test_nominal_inverse_is_eq7_and_the_closed_form_is_the_inverse():
    assert np.abs(inverse(NOMINAL) - EQ7).max() < 1e-15
    rng = np.random.default_rng(3)
    for _ in range(20):
        p = rng.uniform(omni.LOWER, omni.UPPER)
        assert np.allclose(inverse(p), np.linalg.inv(matrix(p)), rtol=0, atol=1e-13)
    assert np.allclose(omni.inverses(np.array([NOMINAL, NOMINAL])), EQ7, atol=1e-15)


@pytest.mark.parametrize("name,rpm", [("R1", (-19.557, 0.0, 19.557)), ("R4", (11.291, -22.583, 11.291)),
                                      ("G1", (-15.154, 4.404, 23.961)), ("G8", (15.695, 15.695, -18.179)),
                                      ("B6", (18.179, -15.695, -15.695)), ("B12", (-26.986, 6.888, 6.888))])
def test_table_a1_wheel_speeds_are_the_nominal_inverse_kinematics(name, rpm):
    v, alpha, w = FLOWER[name]
    assert np.abs(omni.wheel_targets(v, alpha, w) * 60 / (2 * math.pi) - rpm).max() <= 5e-4
    assert len(FLOWER) == 36 and sum(omni.STRATEGIES["STB"].count(n) for n in FLOWER) == 6


def test_vectorised_odometry_is_the_step_by_step_eq4():
    rng = np.random.default_rng(0)
    d = rng.normal(0, 0.05, (50, 3))
    Minv = inverse(NOMINAL)
    x = np.array([0.3, -0.2, 1.0])
    poses = [x.copy()]
    for inc in d:
        vx, vy, om = Minv @ inc
        c, s = math.cos(x[2]), math.sin(x[2])
        x = x + np.array([c * vx - s * vy, s * vx + c * vy, om])
        poses.append(x.copy())
    assert np.abs(integrate(d, Minv, (0.3, -0.2, 1.0)) - np.array(poses)).max() < 1e-14


def test_odometry_node_unwraps_counts_and_integrates_eq4():
    """A CCW arc from wheel counts that wrap past 16384: the pose is Eq. 4 of the unwrapped increments,
    ``wheels`` is Δφ/T and goes out only at steps that integrated."""
    n = 16384
    w = omni.wheel_targets(0.35, 90.0, 0.35)  # G4, rad/s
    T = 0.01
    phi0 = np.array([16000.0, 100.0, 16300.0]) * 2 * math.pi / n  # near the wrap
    steps = 40
    node = OmniOdometry("odom", OmniOdometry.Params(counts_per_rev=n))
    with Harness(node, periods={"odom": "10ms"}) as h:
        counts = []
        for k in range(steps):
            c = np.floor((phi0 + w * T * k) * n / (2 * math.pi)) % n
            counts.append(c)
            for wheel, value in zip("abc", c):
                h.feed(wheel, float(value), at=f"{10 * k}ms")
        h.run(until=f"{10 * steps + 1}ms")
        unwrapped = np.cumsum(np.vstack([np.zeros(3), ((np.diff(np.array(counts), axis=0) + n // 2) % n) - n // 2]),
                              axis=0)
        expected = integrate(np.diff(unwrapped, axis=0) * 2 * math.pi / n, inverse(NOMINAL))
        last = h.last("pose")
        assert abs(last.x - expected[-1, 0]) < 1e-12 and abs(last.psi - expected[-1, 2]) < 1e-12
        assert last.psi == pytest.approx(0.35 * T * (steps - 1), rel=2e-3)  # wrapped counts did not jump a turn
        wheels = h.published("wheels")
        assert len(wheels) == steps - 1 and len(h.published("pose")) == steps
        assert np.allclose(wheels[-1][1].values, w, rtol=0, atol=2 * math.pi / n / T)  # within a count per step


def test_planner_errors_name_the_parameter():
    from hil.node import NodeError

    with pytest.raises(NodeError, match="R1..R12"):
        FlowerPlanner("p", FlowerPlanner.Params(trajectory="X9")).setup()
    with pytest.raises(NodeError, match="3 rows"):
        OmniOdometry("o", OmniOdometry.Params(inverse=[[1.0, 2.0]])).setup()


def _exact_arc(tw: np.ndarray, t: float) -> np.ndarray:
    vx, vy, om = tw
    th = om * t
    return np.array([(vx * math.sin(th) - vy * (1 - math.cos(th))) / om,
                     (vx * (1 - math.cos(th)) + vy * math.sin(th)) / om, th])


def test_flower_run_plants_true_kinematics_and_is_identical_across_layouts(tmp_path):
    from hil.record.reader import RecordingSignals
    from hil.systems.omni.runs import planted, read_run

    a = run(load(str(FLOWER_YAML)), out_dir=str(tmp_path / "a"))
    assert a.exit_code == PASSED, a.error or [r.message for r in a.results if not r.passed]
    # four node processes: the encoders and the host's bridge apart (CAN between processes), the rest paired
    grouped = [f"rig.nodes.{n}.process={p}" for n, p in (("planner", "plant"), ("base", "plant"),
                                                         ("odom", "robot"), ("truth", "robot"))]
    b = run(load(str(FLOWER_YAML), overrides=grouped), layout="procs", out_dir=str(tmp_path / "b"))
    assert b.exit_code == PASSED, b.error
    assert (tmp_path / "a" / "recording.mcap").read_bytes() == (tmp_path / "b" / "recording.mcap").read_bytes()

    r, doc = read_run(tmp_path / "a")
    p_true = planted(doc)
    assert p_true[1] == pytest.approx(0.215735) and p_true[8] == pytest.approx(301.5735, abs=1e-7)
    # the plant moved by the exact arc of the TRUE kinematics for the 2.857 s of the command
    targets = omni.wheel_targets(*FLOWER["G4"])
    sig = RecordingSignals.from_file(str(tmp_path / "a" / "recording.mcap"))
    x = sig.series("base/x")[1][-1], sig.series("base/y")[1][-1], sig.series("base/psi")[1][-1]
    t_r = round(1.0 / 0.35, 2)  # moving on the 10 ms grid: the steps in [0.1 s, 0.1 s + d / v)
    assert np.abs(np.array(x) - _exact_arc(np.linalg.solve(matrix(p_true), targets), t_r)).max() < 1e-9
    # the odometry is Eq. 4 with the nominal kinematics over the same wheel increments
    assert np.abs(integrate(r.increments, inverse(NOMINAL), r.start) - r.odometry).max() < 1e-12
    assert np.abs(r.odometry[-1] - _exact_arc(np.linalg.solve(matrix(NOMINAL), targets), t_r)).max() < 2e-3
    # the reference: every 200-300 ms, the last one after the stop
    gaps = np.diff(r.t_gt) / 1e6
    assert gaps.min() >= 200 and gaps.max() <= 310 and r.t_gt[-1] / 1e9 > 0.1 + 1.0 / 0.35


def test_odometry_with_the_true_kinematics_follows_the_plant(tmp_path):
    """The calibration's output put on the robot (odom's R, r, delta_deg): with the planted values the
    odometry stays on the true path to Eq. 4's own discretisation (about a millimetre), where the
    nominal kinematics drift by centimetres."""
    from hil.systems.omni.runs import planted

    doc_run = run(load(str(FLOWER_YAML)), out_dir=str(tmp_path / "nominal"))
    from ruamel.yaml import YAML

    p = planted(YAML(typ="safe").load((tmp_path / "nominal" / "scenario.yaml").read_text()))
    p = [float(v) for v in p]
    sets = [f"rig.nodes.odom.params.R={p[0:3]}", f"rig.nodes.odom.params.r={p[3:6]}",
            f"rig.nodes.odom.params.delta_deg={p[6:9]}"]
    true_run = run(load(str(FLOWER_YAML), overrides=sets), out_dir=str(tmp_path / "true"))
    err = {r.name: r.value for r in true_run.results}
    nominal = {r.name: r.value for r in doc_run.results}
    assert max(err.values()) < 2e-3 < 0.01 < max(nominal.values())


def test_the_papers_tables_recompute_where_the_paper_is_consistent():
    """hil/systems/omni/data/omni_palacin2022.json: Table 4's improvements follow from its CF_VAL (within
    rounding), Table 5's percentages from its values, Eq. 17 is Table 4's STE-GA5 row — and Table 5 does
    not give Eq. 17, whose parameters put R_b above the paper's own bound (the known inconsistency)."""
    from hil.report.paper import paper_data

    d = paper_data("omni_palacin2022", "hil.systems.omni")
    rows = {r["label"]: r for r in d["table_b4"]["rows"]}
    base = rows["None"]["cf_val"]
    for r in rows.values():
        if r["improvement_pct"] is not None:
            assert 100 * (base - r["cf_val"]) / base == pytest.approx(r["improvement_pct"], abs=0.2), r["label"]
    b5 = d["table_b5"]
    nominal = list(NOMINAL)
    pct = [100 * (c - n) / n for c, n in zip(b5["calibrated"], nominal)]
    assert np.allclose(pct, b5["difference_pct"], atol=0.006)
    eq17 = np.array(d["eq17"]["Minv"])
    assert np.abs(eq17 - np.array(rows["STE-GA5"]["Minv"])).max() < 6e-5
    assert np.abs(eq17 - inverse(b5["calibrated"])).max() > 3e-3  # Table 5 is not Eq. 17
    Mm = np.linalg.inv(eq17)
    r = 1 / np.hypot(Mm[:, 0], Mm[:, 1])
    R = Mm[:, 2] * r
    assert R[1] == pytest.approx(0.223457, abs=1e-6) and R[1] > d["bounds"]["upper"][1]
