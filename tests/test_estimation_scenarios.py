"""The Kalman filter scenarios: they pass their checks (NEES/NIS among them) in virtual time, bit-identical
across process layouts, and the same filter with its measurement noise mistuned (R x 100) fails them."""

from __future__ import annotations

from hil.runner import FAILED, PASSED, run
from hil.scenario import load
from tests.conftest import ROOT

LQG = ROOT / "scenarios" / "x3d_lqg.yaml"
MOTOR_KF = ROOT / "scenarios" / "motor_speed_kf.yaml"


def _failed(res):
    return res.error or [(r.name, r.message) for r in res.results if not r.passed]


def test_lqg_passes_and_is_identical_across_layouts(tmp_path):
    a = run(load(str(LQG)), out_dir=str(tmp_path / "a"))
    assert a.exit_code == PASSED, _failed(a)
    kinds = {r.kind: r for r in a.results}
    assert {"nees", "nis"} <= set(kinds)
    b = run(load(str(LQG)), layout="procs", out_dir=str(tmp_path / "b"))
    assert b.exit_code == PASSED, _failed(b)
    assert (tmp_path / "a" / "recording.mcap").read_bytes() == (tmp_path / "b" / "recording.mcap").read_bytes()


def test_lqg_with_r_times_100_fails_nees_and_nis(tmp_path):
    res = run(load(str(LQG), overrides=["rig.nodes.kf.params.R.position=0.25"]), out_dir=str(tmp_path))
    assert res.exit_code == FAILED
    failed = {r.kind: r for r in res.results if not r.passed}
    assert {"nees", "nis"} <= set(failed), _failed(res)  # (the noisier estimate also costs the LQR its z step)
    assert "below" in failed["nis"].message and "below" in failed["nees"].message


def test_motor_speed_from_a_kalman_filter_beats_differencing_a_noisy_encoder(tmp_path):
    res = run(load(str(MOTOR_KF)), out_dir=str(tmp_path))
    assert res.exit_code == PASSED, _failed(res)
    rmse = {r.name: r.value for r in res.results if r.kind == "rmse"}
    assert rmse["kf speed error"] < 0.7 * rmse["encoder.speed error"]
