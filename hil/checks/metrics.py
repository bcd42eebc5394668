"""Metric functions on plain arrays, reusable outside checks (benchmarks, notebooks, tests).

Times passed to these functions are seconds (float) unless a name says ``_ns``.
"""

from __future__ import annotations

import math

import msgspec
import numpy as np


class StepMetrics(msgspec.Struct, frozen=True, kw_only=True):
    """Step-response figures. Times are seconds from ``t0``; ``inf`` means 'never'."""

    initial: float
    target: float
    rise_time: float
    settling_time: float
    overshoot: float  # percent of the step size, beyond the target
    undershoot: float  # percent of the step size, against the step direction
    peak: float  # the extreme value in the step direction, in signal units
    peak_time: float
    final: float  # last sample

    @property
    def step(self) -> float:
        return self.target - self.initial


def step_metrics(
    t: np.ndarray,
    y: np.ndarray,
    *,
    target: float,
    initial: float | None = None,
    t0: float | None = None,
    tolerance: float = 0.02,
    rise_limits: tuple[float, float] = (0.1, 0.9),
) -> StepMetrics:
    """Rise time, settling time and overshoot of a step from ``initial`` (default ``y[0]``) to ``target``.

    control.step_info assumes a response that starts at 0 and takes a positive ``final_output`` as the
    target, so the response is normalised to ``(y - initial) / (target - initial)`` first: a step from a
    non-zero baseline, or a negative step, then gives the same figures as the 0 -> 1 step. The settling
    band is ``tolerance`` of the step size around the target.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1 or t.size == 0:
        raise ValueError("step_metrics: t and y must be 1-D arrays of the same, non-zero length")
    y0 = float(y[0]) if initial is None else float(initial)
    step = target - y0
    if step == 0 or not math.isfinite(step):
        raise ValueError(f"no step: the initial value {y0:g} equals the target {target:g}")
    tt = t - (t[0] if t0 is None else t0)
    yn = (y - y0) / step
    lo, hi = rise_limits
    if yn.max() >= hi:
        import control  # imported here: python-control (scipy.signal) costs ~2 s to import

        info = control.step_info(yn, tt, final_output=1.0, SettlingTimeThreshold=tolerance, RiseTimeLimits=(lo, hi))
        rise, settle = info["RiseTime"], info["SettlingTime"]
        overshoot, undershoot = info["Overshoot"], info["Undershoot"]
    else:
        # step_info indexes the first sample above the upper rise limit and fails when there is none.
        rise, settle = math.inf, _settling(tt, yn, tolerance)
        overshoot, undershoot = 0.0, max(0.0, -100.0 * float(yn.min()))
    k = int(np.argmax(yn))
    return StepMetrics(
        initial=y0,
        target=float(target),
        rise_time=float(rise),
        settling_time=math.inf if math.isnan(settle) else float(settle),
        overshoot=float(overshoot),
        undershoot=float(undershoot),
        peak=float(y[k]),
        peak_time=float(tt[k]),
        final=float(y[-1]),
    )


def _settling(tt: np.ndarray, yn: np.ndarray, tolerance: float) -> float:
    """The same rule as step_info: the sample after the last one outside the band."""
    outside = np.nonzero(np.abs(yn - 1.0) >= tolerance)[0]
    k = 0 if outside.size == 0 else int(outside[-1]) + 1
    return float(tt[k]) if k < tt.size else math.inf


def moving_median(t: np.ndarray, y: np.ndarray, window: float) -> np.ndarray:
    """The centred moving median of ``y`` over ``window`` (in ``t``'s unit): each sample replaced by the
    median of the samples within ``window / 2`` of it, by the signal's median sample period (near the ends,
    of those there are). Any run of fewer than half a window's samples (one noise sample, a burst) cannot
    move it, and on a monotone stretch it is the signal itself, so a clean step's figures do not change.
    A window shorter than three samples returns ``y`` unchanged."""
    y = np.asarray(y, dtype=float)
    t = np.asarray(t)
    if y.size < 3 or window <= 0:
        return y.copy()
    dt = float(np.median(np.diff(t)))
    half = int(window / 2 // dt) if dt > 0 else 0
    if half < 1:
        return y.copy()
    width = 2 * half + 1
    out = y.copy()
    if y.size >= width:  # the interior: whole windows
        out[half:y.size - half] = np.median(np.lib.stride_tricks.sliding_window_view(y, width), axis=1)
    for k in (*range(min(half, y.size)), *range(max(half, y.size - half), y.size)):  # the ends: what there is
        out[k] = np.median(y[max(0, k - half):k + half + 1])
    return out


def zoh(t_src: np.ndarray, v_src: np.ndarray, t_query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order hold: the last source value at or before each query time.

    Returns ``(values, valid)``; ``valid`` is False where no source sample precedes the query (the
    value there is NaN). Samples are events, so holding the previous value is what the system saw;
    interpolation would invent values between them.
    """
    idx = np.searchsorted(np.asarray(t_src), np.asarray(t_query), side="right") - 1
    valid = idx >= 0
    out = np.full(np.shape(t_query), np.nan)
    out[valid] = np.asarray(v_src, dtype=float)[idx[valid]]
    return out, valid


def rmse(y: np.ndarray, ref: np.ndarray) -> float:
    """Root-mean-square of ``y - ref`` (same length, already aligned)."""
    e = np.asarray(y, dtype=float) - np.asarray(ref, dtype=float)
    return float(np.sqrt(np.mean(e * e)))


def entry_index(inside: np.ndarray, hold: bool) -> int | None:
    """Index of the sample from which ``inside`` holds: with ``hold``, from then to the end; without,
    the first inside sample. None if there is none."""
    inside = np.asarray(inside, dtype=bool)
    if not hold:
        hits = np.nonzero(inside)[0]
        return int(hits[0]) if hits.size else None
    outside = np.nonzero(~inside)[0]
    k = 0 if outside.size == 0 else int(outside[-1]) + 1
    return k if k < inside.size else None


class LatencyResult(msgspec.Struct, frozen=True, kw_only=True):
    """Times in the caller's unit (ns when fed ns). ``response_t`` None: the signal never responded."""

    change_t: int | float
    change: float  # size of the cause's change (new - old)
    baseline: float  # the response signal's value just before the change
    response_t: int | float | None

    @property
    def latency(self) -> int | float | None:
        return None if self.response_t is None else self.response_t - self.change_t


def first_change(t: np.ndarray, v: np.ndarray, start: int | float) -> int | None:
    """Index of the first sample at or after ``start`` whose value differs from the previous sample."""
    v = np.asarray(v, dtype=float)
    changed = np.nonzero(v[1:] != v[:-1])[0] + 1
    changed = changed[np.asarray(t)[changed] >= start]
    return int(changed[0]) if changed.size else None


def latency(
    t_cause: np.ndarray,
    cause: np.ndarray,
    t_resp: np.ndarray,
    resp: np.ndarray,
    *,
    threshold: float,
    relative: bool = False,
    start: int | float = 0,
    end: int | float | None = None,
) -> LatencyResult | None:
    """From the first change of ``cause`` at or after ``start`` to the first ``resp`` sample that moved
    more than ``threshold`` (absolute, or a fraction of the change if ``relative``) from its value
    strictly before the change. None if the cause never changes.

    The baseline is taken strictly before the change because a sample at the same instant cannot
    have seen it; the response search starts at the change so a zero-delay copy gives 0.
    """
    i = first_change(t_cause, cause, start)
    if i is None or (end is not None and t_cause[i] > end):
        return None
    tc = t_cause[i]
    size = float(cause[i] - cause[i - 1])
    before = np.searchsorted(t_resp, tc, side="left") - 1
    if before < 0:
        raise ValueError("the response signal has no sample before the change")
    base = float(resp[before])
    thr = threshold * abs(size) if relative else threshold
    after = slice(before + 1, None)
    moved = np.abs(np.asarray(resp[after], dtype=float) - base) > thr
    t_after = np.asarray(t_resp[after])
    if end is not None:
        moved &= t_after <= end
    hits = np.nonzero(moved)[0]
    rt = t_after[hits[0]].item() if hits.size else None
    return LatencyResult(change_t=tc.item() if hasattr(tc, "item") else tc, change=size, baseline=base, response_t=rt)
