"""Shipped verdicts do not depend on the seed (issue 20): the scenarios whose checks were marginal pass on
seeds a user is likely to try, each seed exactly as ``hil run SCENARIO --seed s`` (hil.sweep.seeds.run_seed_grid). The
full 50-seed table of every shipped scenario is docs/seeds.md (bench/seed_table.py); this is its cheap part."""

from __future__ import annotations

import numpy as np
import pytest

from hil.runner import PASSED
from hil.sweep.grid import seed_points
from hil.sweep.seeds import run_seed_grid as run_seeds
from tests.conftest import ROOT


def _failures(results):
    return [(r.point.seed, r.error or [(c.name, c.value, c.limit) for c in r.results if not c.passed])
            for r in results if r.exit_code != PASSED]


@pytest.mark.parametrize("scenario, seeds", [
    ("plants/omni_base_open_loop.yaml", range(1, 11)),  # failed on every seed: its target was 1 ms early
    ("x3d_hover.yaml", range(1, 11)),
    ("odometry/floating_deck.yaml", (2, 5, 6)),  # the seeds whose max error exceeded the paper's 2.505 cm
])
def test_scenario_passes_on_every_seed(tmp_path, scenario, seeds):
    results = run_seeds(ROOT / "scenarios" / scenario, list(seeds), tmp_path, workers=1)
    assert [r.point.seed for r in results] == list(seeds)
    assert not _failures(results)


def test_the_kf_passes_on_every_seed_and_is_consistent_over_them(tmp_path):
    """The retuned filter (its NIS failed at seeds 2, 3, 4, 5, 8 with q 50 and R without the floor's 1/12):
    every check passes on seeds 1-10, and its NIS over them is near 1 (it was 0.935), none at an edge."""
    results = run_seeds(ROOT / "scenarios" / "motor_speed_kf.yaml", list(range(1, 11)), tmp_path, workers=1)
    assert not _failures(results)
    nis = np.array([next(c.value for c in r.results if c.name == "kf innovations (NIS)") for r in results])
    assert abs(nis.mean() - 1.0) < 0.02 and 0.93 < nis.min() and nis.max() < 1.07


def test_seed_points_are_the_seeds_asked_for_at_each_parameter_value():
    points = seed_points([3, 1], [{"a": 1}, {"a": 2}])
    assert [(p.params, p.seed, p.replicate, p.key) for p in points] == [
        ({"a": 1}, 3, 0, "0000"), ({"a": 1}, 1, 1, "0001"), ({"a": 2}, 3, 0, "0002"), ({"a": 2}, 1, 1, "0003")]
    assert [p.key for p in seed_points([3, 1])] == ["seed-3", "seed-1"]  # hil run --seeds' folders
