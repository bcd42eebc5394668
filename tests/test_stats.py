"""hil.checks.stats: the intervals a multi-seed verdict rests on, against closed forms."""

import math

import numpy as np
import pytest

from hil.checks.stats import distribution, mean_interval, pass_rate_interval


def test_clopper_pearson_matches_its_closed_forms_at_the_edges():
    # 0 of n: upper = 1 - (alpha/2)^(1/n); n of n: lower = (alpha/2)^(1/n)
    assert pass_rate_interval(0, 10, 0.95) == (0.0, pytest.approx(1 - 0.025 ** (1 / 10)))
    assert pass_rate_interval(50, 50, 0.9) == (pytest.approx(0.05 ** (1 / 50)), 1.0)


def test_clopper_pearson_covers_the_true_rate_at_least_as_often_as_asked():
    rng = np.random.default_rng(7)
    p, n, trials = 0.9, 30, 2000
    hits = sum(lo <= p <= hi for lo, hi in (pass_rate_interval(int(k), n, 0.9) for k in rng.binomial(n, p, trials)))
    assert hits / trials >= 0.9  # exact intervals are conservative


@pytest.mark.parametrize("bad", [(3, 2), (-1, 4), (0, 0)])
def test_clopper_pearson_refuses_impossible_counts(bad):
    with pytest.raises(ValueError, match="passed <= runs"):
        pass_rate_interval(*bad)


def test_mean_interval_is_the_student_t_interval_and_one_draw_says_nothing():
    m, lo, hi = mean_interval([1.0, 2.0, 3.0, 4.0])
    half = 3.182446305284263 * math.sqrt(5 / 3) / 2  # t(0.975, 3) * s / sqrt(n)
    assert (m, lo, hi) == (2.5, pytest.approx(2.5 - half), pytest.approx(2.5 + half))
    assert mean_interval([7.0]) == (7.0, -math.inf, math.inf)


def test_distribution_names_the_worst_run_and_keeps_a_run_that_never_settled():
    d = distribution([0.3, 0.2, 0.5, 0.25])
    assert (d.worst, d.worst_index, d.p50, d.max, d.min) == (0.5, 2, 0.275, 0.5, 0.2)
    assert distribution([0.3, 0.2], higher_is_worse=False).worst_index == 1
    d = distribution([0.3, math.inf, 0.2])
    assert (d.worst_index, d.mean, d.p95, d.std) == (1, math.inf, math.inf, math.inf)


def test_many_runs_end_in_their_most_telling_code_not_the_largest_number():
    from hil.runner.run import FAILED, FAULT, INCONCLUSIVE, INTERRUPTED, INVALID, PASSED, REALTIME_LOST, worst_exit_code

    assert worst_exit_code([PASSED, REALTIME_LOST, FAULT]) == FAULT  # a fault outranks lost pacing (4 > 3)
    assert worst_exit_code([INCONCLUSIVE, FAILED]) == FAILED  # a failed run outranks an undecided verdict
    assert worst_exit_code([REALTIME_LOST, FAILED]) == REALTIME_LOST  # unjudged checks are not a pass
    assert worst_exit_code([INVALID, INTERRUPTED]) == INTERRUPTED
    assert worst_exit_code([]) == PASSED
