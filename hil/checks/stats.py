"""How sure a figure is: intervals over many runs (seeds) of one scenario.

Plain functions on counts and arrays, shared by multi-seed verdicts, sweeps and the paper reports:
``pass_rate_interval`` (Clopper-Pearson, exact), ``mean_interval`` (Student t), ``distribution`` (mean,
percentiles, worst). scipy does the distributions; nothing here knows about checks or runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import msgspec
import numpy as np


def _st():
    """scipy.stats, imported on first use: ~1 s of start-up for every ``hil`` command otherwise (the paper
    registry that each command's parser reads imports this module)."""
    from scipy import stats

    return stats


def pass_rate_interval(passed: int, runs: int, confidence: float = 0.95) -> tuple[float, float]:
    """The two-sided Clopper-Pearson interval of a pass rate: ``passed`` of ``runs`` at ``confidence``.

    Exact (never narrower than the truth), which suits a verdict: it errs towards INCONCLUSIVE, not PASS.
    """
    if runs <= 0 or not 0 <= passed <= runs:
        raise ValueError(f"pass_rate_interval: need 0 <= passed <= runs and runs > 0, got {passed} of {runs}")
    if not 0 < confidence < 1:
        raise ValueError(f"pass_rate_interval: confidence must be in (0, 1), got {confidence}")
    alpha = 1 - confidence
    lo = 0.0 if passed == 0 else float(_st().beta.ppf(alpha / 2, passed, runs - passed + 1))
    hi = 1.0 if passed == runs else float(_st().beta.ppf(1 - alpha / 2, passed + 1, runs - passed))
    return lo, hi


def mean_interval(values: Sequence[float] | np.ndarray, confidence: float = 0.95) -> tuple[float, float, float]:
    """``(mean, low, high)``: the mean and its two-sided Student-t interval at ``confidence``.

    One value gives an interval of ``(-inf, inf)``: one draw says nothing about the spread.
    """
    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or x.size == 0 or not np.all(np.isfinite(x)):
        raise ValueError("mean_interval: need a non-empty 1-D array of finite values")
    m = float(x.mean())
    if x.size == 1:
        return m, -math.inf, math.inf
    half = float(_st().t.ppf(0.5 + confidence / 2, x.size - 1)) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return m, m - half, m + half


class Distribution(msgspec.Struct, frozen=True, kw_only=True):
    """A metric over runs: ``worst`` is the largest value (or the smallest, for ``higher_is_worse=False``)
    and ``worst_index`` its position in the input."""

    n: int
    mean: float
    std: float
    p5: float
    p50: float
    p95: float
    min: float
    max: float
    worst: float
    worst_index: int


def distribution(values: Sequence[float] | np.ndarray, *, higher_is_worse: bool = True) -> Distribution:
    """Mean, standard deviation (ddof 1; 0 for one value), p5/p50/p95 (linear interpolation), range, worst.

    ``inf`` values (a step that never settled) are kept: they sort last and make the mean ``inf``.
    """
    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or x.size == 0 or np.any(np.isnan(x)):
        raise ValueError("distribution: need a non-empty 1-D array without NaN")
    worst_index = int(np.argmax(x) if higher_is_worse else np.argmin(x))
    with np.errstate(invalid="ignore"):  # inf - inf in std/percentiles of a run that never settled
        std = float(x.std(ddof=1)) if x.size > 1 else 0.0
        pct = np.percentile(x, [5, 50, 95])
    if np.any(np.isinf(x)):  # interpolating towards inf gives NaN: the spread and the tail are inf
        std = math.inf
        pct = np.where(np.isnan(pct), math.inf, pct)
    p5, p50, p95 = (float(v) for v in pct)
    return Distribution(n=int(x.size), mean=float(x.mean()), std=std, p5=p5, p50=p50, p95=p95,
                        min=float(x.min()), max=float(x.max()), worst=float(x[worst_index]),
                        worst_index=worst_index)
