"""The paper's findings as checks: each holds on data shaped as the paper describes and fails when its
cause is taken away; on real trials (a reduced subset of the experiment) force grows with delay, and no
longer does with the delays removed from the links; the paper report renders beside the paper's data."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.systems.force_feedback.slave import weights
from hil.report.paper import paper_data, papers, write_paper_report
from hil.systems.force_feedback.report import (
    DATA, Trial, conditions, findings, read_trial, yellow_share,
)
from hil.runner import PASSED, run
from hil.scenario import load
from tests.conftest import ROOT

EXPERIMENT = ROOT / "scenarios" / "force_feedback" / "experiment.yaml"
PAIRS = [tuple(p) for p in paper_data(DATA, "hil.systems.force_feedback")["delay_pairs"]["ms"]]


def synthetic(lag=0.004, averaging=True, split=False, n=20, seed=0):
    """Per-trial forces of a linear model of the task: a lag term in the weighted delay and a noise term
    that two users average (the mechanisms the paper names); ``split`` makes force depend on d2 alone."""
    rng = np.random.default_rng(seed)
    trials = []
    for method in ("conventional", "method1", "method2"):
        for d1, d2 in PAIRS:
            w1, w2 = weights(method, d1, d2)
            delay = 2 * d2 if split else w1 * d1 + w2 * d2
            noise = math.hypot(w1, w2) if averaging else 1.0
            for _ in range(n):
                avg = 0.4 + lag * delay + noise + rng.normal(0.0, 0.05)
                trials.append(Trial(method, d1, d2, avg, 3.0 * avg + rng.normal(0.0, 0.1)))
    return {f.id: f for f in findings(conditions(trials))}


def test_every_finding_holds_on_paper_shaped_data():
    found = synthetic()
    for f in found.values():
        if f.id != "method2_below_method1":
            assert f.passed, (f.id, f.detail)
    # A model linear in the weights cannot also put method 2 below method 1 (digest 5.8): advisory.
    assert found["method2_below_method1"].advisory and not found["method2_below_method1"].passed


@pytest.mark.parametrize(("cause_removed", "fails"), [
    ({"lag": 0.0}, {"grows_with_delay", "weighting_reduces_force", "method1_large_delay"}),  # the delays removed
    ({"split": True}, {"equal_total_equal_force"}),       # force follows one user's delay, not the total
    ({"averaging": False}, {"method1_small_delay_weakness"}),  # two users' errors no longer average out
])
def test_each_finding_fails_when_its_cause_is_removed(cause_removed, fails):
    found = synthetic(**cause_removed)
    assert {f.id for f in found.values() if not f.passed} >= fails, {f.id: f.detail for f in found.values()}


def test_a_finding_without_its_conditions_is_not_evaluable():
    only = conditions([Trial("conventional", 0, 0, 1.0, 3.0), Trial("conventional", 0, 0, 1.1, 3.1)])
    found = {f.id: f for f in findings(only)}
    assert not found["weighting_reduces_force"].passed
    assert "not evaluable" in found["weighting_reduces_force"].detail


def test_yellow_share_counts_pairs_by_difference_of_total():
    c = conditions([Trial("conventional", d1, d2, 1.0 + 0.001 * (d1 + d2) + 0.01 * k, 3.0 + 0.01 * k)
                    for d1, d2 in [(0, 0), (0, 100), (50, 50)] for k in range(5)])
    share = yellow_share(list(c.values()))
    assert share[0] == (1, 1)  # (0, 100) vs (50, 50): identical forces
    assert share[100][1] == 2


def _trials(tmp_path, name, d2, seeds, latency=None):
    out = []
    latency = f"{d2}ms" if latency is None else latency
    for seed in seeds:
        folder = tmp_path / f"{name}-{seed}"
        res = run(load(str(EXPERIMENT), overrides=[f"wiring.2.latency={latency}", f"wiring.3.latency={latency}",
                                                   f"rig.nodes.slave.params.delays=[0ms, {d2}ms]",
                                                   "rig.nodes.slave.params.method=conventional"]),
                  seed=seed, out_dir=str(folder))
        assert res.exit_code == PASSED, res.error
        out.append(folder)
    return out


def test_on_real_trials_force_grows_with_delay_and_not_with_the_delays_removed(tmp_path):
    base = _trials(tmp_path, "d0", 0, (1, 2, 3))
    delayed = _trials(tmp_path, "d600", 600, (4, 5, 6))
    removed = _trials(tmp_path, "removed", 600, (4, 5, 6), latency="0ms")  # the slave still believes 600 ms
    grows = {f.id: f for f in findings(conditions(read_trial(d) for d in base + delayed))}["grows_with_delay"]
    assert grows.passed, grows.detail
    flat = {f.id: f for f in findings(conditions(read_trial(d) for d in base + removed))}["grows_with_delay"]
    assert not flat.passed, flat.detail

    assert "force_feedback" in papers()
    report = write_paper_report("force_feedback", [str(tmp_path)], tmp_path / "report")
    text = report.read_text()
    assert "doi:10.3390/app14209376" in text and "| force grows with delay (conventional) |" in text
    assert "| conventional | 0 | 600 | 6 |" in text  # delayed and removed runs both claim (0, 600): 6 trials
    assert "\\|Δ total\\| = 600 ms | 0 % |" in text  # Fig. 7: never 'not different' 600 ms apart (paper)
    assert (tmp_path / "report" / "plots" / "force_avg_vs_total_delay.png").stat().st_size > 10_000
