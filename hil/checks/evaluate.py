"""Evaluate checks against a finished run's signals. A check that cannot be evaluated (missing signal,
empty window, no step) fails with a message; it never raises, so one typo doesn't hide the other results.
After a run-time fault or an interrupt every check is "not evaluable": its data stop where the run broke, so a PASS would
be a claim about a run that did not happen."""

from __future__ import annotations

import math
from collections.abc import Callable

import msgspec
import numpy as np

from hil.time.duration import format_ns, to_ns

from . import metrics
from .consistency import Pooled, Unevaluable, evaluate_nees, evaluate_nis
from .spec import (
    Bounds,
    Check,
    Latency,
    Nees,
    Nis,
    Overshoot,
    RiseTime,
    Rmse,
    SettlingTime,
    SteadyStateError,
    Within,
    _Filtered,
    _Referenced,
    canonical_ref,
)
from .store import SignalStore
from .values import fmt_num, fmt_s, fmt_value, split_abs_rel, to_fraction


class CheckResult(msgspec.Struct, kw_only=True):
    """One check's verdict. ``value`` is in ``unit`` ("s", "%", or "" for the signal's own unit);
    ``inf`` means 'never' (never settled, never responded); None means no value could be computed."""

    name: str
    kind: str
    signal: str
    passed: bool
    value: float | None
    limit: str
    unit: str
    message: str
    at_s: float | None = None  # run time of the deciding sample, when there is one (for plots)
    #: False when the run broke before its end: the check is neither passed nor failed on its merits.
    evaluable: bool = True
    #: How the value was measured, when a check has a choice ("20ms centred median", "raw samples").
    definition: str = ""
    #: A consistency check's sums, which a multi-seed verdict pools over runs (hil.checks.consistency).
    pooled: Pooled | None = None
    #: Why the check was not judged although the data are there (``"real time lost"``): not evaluable.
    unjudged: str = ""

    @property
    def verdict(self) -> str:
        if self.unjudged:
            return "NOT JUDGED"
        return "PASS" if self.passed else ("FAIL" if self.evaluable else "NOT EVALUABLE")


class _Unevaluable(Exception):
    """The data can't answer the check; becomes a failed result with this message."""


def evaluate(checks: list[Check], store: SignalStore, *, fault: str | None = None,
             unjudged: str | None = None) -> list[CheckResult]:
    """One result per check, in order. ``fault``: why the run stopped early (a node crashed or stalled,
    Ctrl-C); each result is then not evaluable, with what its data so far would say. ``unjudged``: why no
    check is judged although the run ended (``"real time lost"``: the data are not the controller's)."""
    out = []
    for check in checks:
        try:
            result = _EVALUATORS[type(check)](check, store)
        except KeyError as exc:  # the store's message names the signal and near matches
            msg = exc.args[0] if exc.args else str(exc)
            result = _fail(check, f"cannot evaluate: {msg}")
        except _Unevaluable as exc:
            result = _fail(check, f"cannot evaluate: {exc}")
        if fault is not None:
            result = msgspec.structs.replace(result, passed=False, evaluable=False, limit=result.limit,
                                             message=f"not evaluable: the run stopped early; the data so far "
                                                     f"say: {result.message}")
        if unjudged is not None:
            result = msgspec.structs.replace(result, passed=False, evaluable=False, unjudged=unjudged,
                                             message=f"not judged ({unjudged}); the data say: {result.message}")
        out.append(result)
    return out


# --- helpers -----------------------------------------------------------------------------------------


def _fail(check: Check, message: str, value: float | None = None, unit: str = "") -> CheckResult:
    return _result(check, False, value, "—", unit, message)


def _result(check: Check, passed: bool, value: float | None, limit: str, unit: str, message: str,
            at_s: float | None = None) -> CheckResult:
    # plain floats: a value computed with numpy is its float64, which JSON encoders (a sweep's manifest) refuse
    return CheckResult(name=check.label(), kind=check.kind, signal=check.signal, passed=bool(passed),
                       value=None if value is None else float(value), limit=limit, unit=unit, message=message,
                       at_s=None if at_s is None else float(at_s), definition=definition(check))


def _span(check: Check, store: SignalStore) -> tuple[int, int]:
    start, end = check.window_ns()
    return start, store.end_ns if end is None else end


def _span_text(start: int, end: int) -> str:
    return f"{fmt_s(start / 1e9)} .. {fmt_s(end / 1e9)}"


def _windowed(store: SignalStore, ref: str, start: int, end: int) -> tuple[np.ndarray, np.ndarray]:
    t, v = store.series(canonical_ref(ref))
    m = (t >= start) & (t <= end)
    if not m.any():
        raise _Unevaluable(f"no samples of {ref} in the window {_span_text(start, end)}")
    return t[m], v[m]


def _at(store: SignalStore, ref: str, when: int) -> float:
    """The value of ``ref`` at ``when`` (zero-order hold)."""
    t, v = store.series(canonical_ref(ref))
    val, ok = metrics.zoh(t, v, np.array([when]))
    if not ok[0]:
        raise _Unevaluable(f"{ref} has no sample at or before t={fmt_s(when / 1e9)}")
    return float(val[0])


def _compare(value: float, limit: float | None, unit: str) -> tuple[bool, str, str]:
    """(passed, limit text, 'v <= max l' phrase)."""
    shown = fmt_value(value, unit)
    if limit is None:
        return True, "—", f"{shown} (no limit)"
    ok = value <= limit
    return ok, f"<= {fmt_value(limit, unit)}", f"{shown} {'<=' if ok else '>'} max {fmt_value(limit, unit)}"


# --- step responses ----------------------------------------------------------------------------------


def _series(store: SignalStore, check: _Referenced) -> tuple[np.ndarray, np.ndarray]:
    """The check's signal as it measures it: its ``filter`` median (step-response checks), or raw."""
    t, v = store.series(canonical_ref(check.signal))
    window = check.filter_ns() if isinstance(check, _Filtered) else 0
    return (t, metrics.moving_median(t, v, window)) if window else (t, v)


def definition(check: Check) -> str:
    """How a step-response check reads its signal (``20ms centred median``: the centred moving median over
    20 ms; ``raw samples``), as the report shows it beside the value."""
    if not isinstance(check, _Filtered):
        return ""
    window = check.filter_ns()
    return f"{format_ns(window)} centred median" if window else "raw samples"


def _step(check: _Referenced, store: SignalStore, **kw) -> tuple[metrics.StepMetrics, int, int]:
    start, end = _span(check, store)
    ts, vs = _series(store, check)
    inside = (ts >= start) & (ts <= end)
    if not inside.any():
        raise _Unevaluable(f"no samples of {check.signal} in the window {_span_text(start, end)}")
    t, y = ts[inside], vs[inside]
    # The target is the reference's value at the window end: the setpoint the response should reach.
    target = check.target if check.target is not None else _at(store, check.ref, end)
    before = np.searchsorted(ts, start, side="right") - 1
    # The initial value: the (filtered) signal at the window start, or its first sample inside the window.
    y0 = float(vs[before]) if before >= 0 else float(y[0])
    try:
        m = metrics.step_metrics(t / 1e9, y, target=target, initial=y0, t0=start / 1e9, **kw)
    except ValueError as exc:
        raise _Unevaluable(str(exc)) from None
    return m, start, end


def _rise_time(c: RiseTime, store: SignalStore) -> CheckResult:
    lo, hi = c.limits()
    m, start, end = _step(c, store, rise_limits=(lo, hi))
    band = f"{lo * 100:g}-{hi * 100:g} %"
    limit = None if c.max is None else to_ns(c.max) / 1e9
    if math.isinf(m.rise_time):
        reached = 100 * (m.peak - m.initial) / m.step
        return _result(c, False, math.inf, _compare(0, limit, "s")[1], "s",
                       f"never reached {hi * 100:g} % of the step {fmt_num(m.initial)} -> {fmt_num(m.target)} "
                       f"(got to {reached:.1f} %) by {fmt_s(end / 1e9)}")
    ok, lim, phrase = _compare(m.rise_time, limit, "s")
    return _result(c, ok, m.rise_time, lim, "s", f"rise time ({band}) {phrase}")


def _settling_time(c: SettlingTime, store: SignalStore) -> CheckResult:
    tol = to_fraction(c.tolerance, "tolerance")
    m, start, end = _step(c, store, tolerance=tol)
    limit = None if c.max is None else to_ns(c.max) / 1e9
    if math.isinf(m.settling_time):
        return _result(c, False, math.inf, _compare(0, limit, "s")[1], "s",
                       f"never settled within {tol * 100:g} % of {fmt_num(m.target)} ({definition(c)}) by the window end "
                       f"{fmt_s(end / 1e9)} (last value {fmt_num(m.final)})")
    ok, lim, phrase = _compare(m.settling_time, limit, "s")
    return _result(c, ok, m.settling_time, lim, "s", f"settling time ({tol * 100:g} % band, {definition(c)}) {phrase}",
                   at_s=start / 1e9 + m.settling_time)


def _overshoot(c: Overshoot, store: SignalStore) -> CheckResult:
    m, start, _ = _step(c, store)
    limit = None if c.max is None else 100 * to_fraction(c.max, "max")
    ok, lim, phrase = _compare(m.overshoot, limit, "%")
    return _result(c, ok, m.overshoot, lim, "%",
                   f"overshoot ({definition(c)}) {phrase} (peak {fmt_num(m.peak)} at {fmt_s(start / 1e9 + m.peak_time)}, "
                   f"target {fmt_num(m.target)})", at_s=start / 1e9 + m.peak_time)


def _steady_state_error(c: SteadyStateError, store: SignalStore) -> CheckResult:
    m, start, end = _step(c, store)
    ts, vs = _series(store, c)
    keep = (ts >= start) & (ts <= end)
    t, y = ts[keep], vs[keep]
    avg = to_ns(c.average)
    final = float(np.mean(y[t >= t[-1] - avg])) if avg else float(y[-1])
    err = abs(final - m.target)
    amount, relative = (None, False) if c.max is None else split_abs_rel(c.max, "max")
    if relative:
        value, unit, limit = 100 * err / abs(m.step), "%", 100 * amount
    else:
        value, unit, limit = err, "", amount
    ok, lim, phrase = _compare(value, limit, unit)
    of_step = " of the step" if relative else ""
    return _result(c, ok, value, lim, unit,
                   f"steady-state error ({definition(c)}) {phrase}{of_step} (final {fmt_num(final)}, target {fmt_num(m.target)})",
                   at_s=end / 1e9)


# --- the others --------------------------------------------------------------------------------------


def _reference_on(c: _Referenced, store: SignalStore, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The reference on the signal's time stamps (zero-order hold), and where it is defined."""
    if c.target is not None:
        return np.full(t.shape, float(c.target)), np.ones(t.shape, dtype=bool)
    tr, vr = store.series(canonical_ref(c.ref))
    return metrics.zoh(tr, vr, t)


def _ref_text(c: _Referenced) -> str:
    return fmt_num(c.target) if c.target is not None else c.ref


def _rmse(c: Rmse, store: SignalStore) -> CheckResult:
    start, end = _span(c, store)
    t, y = _windowed(store, c.signal, start, end)
    r, ok = _reference_on(c, store, t - to_ns(c.delay))
    if not ok.any():
        raise _Unevaluable(f"{c.ref} has no sample before the end of the window {_span_text(start, end)}")
    value = metrics.rmse(y[ok], c.ref_scale * r[ok])
    passed, lim, phrase = _compare(value, c.max, "")
    return _result(c, passed, value, lim, "", f"rmse vs {_ref_text(c)} {phrase} over {int(ok.sum())} samples")


def _bounds(c: Bounds, store: SignalStore) -> CheckResult:
    start, end = _span(c, store)
    t, y = _windowed(store, c.signal, start, end)
    lo = -math.inf if c.min is None else c.min
    hi = math.inf if c.max is None else c.max
    lim = f"[{fmt_num(lo)}, {fmt_num(hi)}]" if c.min is not None and c.max is not None else (
        f">= {fmt_num(lo)}" if c.max is None else f"<= {fmt_num(hi)}")
    bad = np.nonzero((y < lo) | (y > hi))[0]
    if bad.size:
        k = int(bad[0])
        above = y[k] > hi
        worst = float(y.max() if above else y.min())
        side = f"max {fmt_num(hi)}" if above else f"min {fmt_num(lo)}"
        return _result(c, False, worst, lim, "",
                       f"{c.signal} = {fmt_num(float(y[k]))} at t={fmt_s(t[k] / 1e9)} is beyond {side} "
                       f"({bad.size} samples out, extreme {fmt_num(worst)})", at_s=t[k] / 1e9)
    # Report the extreme nearest to a bound, so the table shows the margin.
    value = float(y.max()) if c.max is not None else float(y.min())
    return _result(c, True, value, lim, "",
                   f"{c.signal} stayed within {lim} (range {fmt_num(float(y.min()))} .. {fmt_num(float(y.max()))})")


def _within(c: Within, store: SignalStore) -> CheckResult:
    start, end = _span(c, store)
    by = to_ns(c.by)
    t, y = _windowed(store, c.signal, start, end)
    r, ok = _reference_on(c, store, t)
    t, y, r = t[ok], y[ok], r[ok]
    if t.size == 0:
        raise _Unevaluable(f"{c.ref} has no sample in the window {_span_text(start, end)}")
    amount, relative = split_abs_rel(c.tolerance, "tolerance")
    band = amount * np.abs(r) if relative else np.full(r.shape, amount)
    inside = np.abs(y - r) <= band
    k = metrics.entry_index(inside, c.hold)
    what = f"within {c.tolerance if relative else fmt_num(amount)} of {_ref_text(c)}"
    until = f" and stayed until {fmt_s(t[-1] / 1e9)}" if c.hold else ""
    lim = f"by {fmt_s(by / 1e9)}"
    if k is None:
        last = f"; last value {fmt_num(float(y[-1]))}" if c.hold else ""
        return _result(c, False, math.inf, lim, "s", f"never {what}{until}{last}")
    entry = t[k] / 1e9
    passed = t[k] <= by
    verb = "entered" if passed else "only entered"
    msg = f"{verb} {what} at t={fmt_s(entry)}{until if passed else ''} ({'<=' if passed else '>'} by {fmt_s(by / 1e9)})"
    if not passed and c.hold and k > 0:
        msg += f"; last outside at t={fmt_s(t[k - 1] / 1e9)}"
    return _result(c, passed, entry, lim, "s", msg, at_s=entry)


def _latency(c: Latency, store: SignalStore) -> CheckResult:
    start, end = _span(c, store)
    tc, vc = store.series(canonical_ref(c.source))
    ty, vy = store.series(canonical_ref(c.signal))
    amount, relative = split_abs_rel(c.threshold, "threshold")
    try:
        res = metrics.latency(tc, vc, ty, vy, threshold=amount, relative=relative, start=start, end=end)
    except ValueError as exc:
        raise _Unevaluable(f"{c.signal}: {exc}") from None
    if res is None:
        raise _Unevaluable(f"{c.source} does not change in the window {_span_text(start, end)}")
    limit = None if c.max is None else to_ns(c.max) / 1e9
    thr = amount * abs(res.change) if relative else amount
    cause = f"{c.source} changed by {fmt_num(res.change)} at t={fmt_s(res.change_t / 1e9)}"
    if res.response_t is None:
        return _result(c, False, math.inf, _compare(0, limit, "s")[1], "s",
                       f"{c.signal} never moved by more than {fmt_num(thr)} after {cause}")
    value = res.latency / 1e9
    ok, lim, phrase = _compare(value, limit, "s")
    return _result(c, ok, value, lim, "s",
                   f"latency {phrase}: {cause}; {c.signal} moved by > {fmt_num(thr)} at t={fmt_s(res.response_t / 1e9)}",
                   at_s=res.response_t / 1e9)


def _consistency(c: Nees | Nis, store: SignalStore) -> CheckResult:
    start, end = _span(c, store)
    try:
        ok, value, limit, message, pooled = (evaluate_nees if isinstance(c, Nees) else evaluate_nis)(c, store, start, end)
    except Unevaluable as exc:
        raise _Unevaluable(str(exc)) from None
    return msgspec.structs.replace(_result(c, ok, value, limit, "", message), pooled=pooled)


_EVALUATORS: dict[type, Callable[..., CheckResult]] = {
    RiseTime: _rise_time,
    SettlingTime: _settling_time,
    Overshoot: _overshoot,
    SteadyStateError: _steady_state_error,
    Rmse: _rmse,
    Bounds: _bounds,
    Within: _within,
    Latency: _latency,
    Nees: _consistency,
    Nis: _consistency,
}
