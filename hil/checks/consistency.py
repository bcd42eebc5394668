"""Filter consistency: the ``nees`` and ``nis`` checks, chi-square acceptance intervals (scipy.stats.chi2).

A consistent filter's errors match its own covariance: the normalised estimation error squared
``eᵀ P⁻¹ e`` of an n-state estimate is chi-square with n degrees of freedom, the normalised innovation
squared ``yᵀ S⁻¹ y`` of a d-dimensional update chi-square with d. Over a run the sums are chi-square with
the summed degrees of freedom, which gives a two-sided interval for the mean at a stated confidence
(Bar-Shalom, Li, Kirubarajan, *Estimation with Applications to Tracking and Navigation*, §5.4).

Innovations of a consistent filter are white, so the NIS terms are independent. Estimation errors are not:
one run's NEES sequence is correlated over the filter's time constant, so its interval is that of the
effective number of independent terms (N over the integrated autocorrelation time of the sequence) —
the test Bar-Shalom states for N independent Monte Carlo runs, applied to one run.
"""

from __future__ import annotations

import msgspec
import numpy as np

from hil.time.duration import to_ns

from . import metrics
from .spec import Nees, Nis, canonical_ref
from .values import fmt_num, fmt_s, to_fraction


class Pooled(msgspec.Struct, frozen=True, kw_only=True):
    """What a consistency check summed over one run, so that N runs pool into one test (Bar-Shalom's Monte
    Carlo test: the NEES or NIS averaged over N runs against the chi-square interval of the runs' summed
    degrees of freedom). ``total`` is the sum of the terms, ``count`` how many, ``independent`` how many
    independent ones they are worth, ``dof`` the chi-square degrees of freedom of ``independent`` terms."""

    total: float
    count: int
    independent: float
    dof: float


def pooled_test(runs: list[Pooled], confidence: float) -> tuple[bool, float, float, float]:
    """``(inside, mean, low, high)``: the mean term over every run against the two-sided chi-square interval
    of the summed degrees of freedom (N runs of k terms of n dimensions: N·k·n), at ``confidence``."""
    count = sum(r.count for r in runs)
    mean = sum(r.total for r in runs) / count
    lo, hi = chi2_interval(sum(r.dof for r in runs), sum(r.independent for r in runs), confidence)
    return lo <= mean <= hi, mean, lo, hi


class Unevaluable(Exception):
    """The data cannot answer the check (becomes a failed result with this message)."""


def chi2_interval(total_dof: float, count: int, confidence: float) -> tuple[float, float]:
    """The two-sided interval of the mean of ``count`` terms whose sum is chi-square with ``total_dof``."""
    from scipy.stats import chi2

    lo, hi = chi2.ppf([(1.0 - confidence) / 2.0, (1.0 + confidence) / 2.0], total_dof)
    return float(lo) / count, float(hi) / count


def nees_series(est: np.ndarray, cov: np.ndarray, truth: np.ndarray,
                wrap: list[float | None] | None = None) -> np.ndarray:
    """NEES of each estimate: ``est`` (N, n), ``cov`` (N, n, n), ``truth`` (N, n)."""
    e = est - truth
    for i, w in enumerate(wrap or []):
        if w is not None:
            e[:, i] -= w * np.floor(e[:, i] / w + 0.5)
    return np.einsum("ki,ki->k", e, np.linalg.solve(cov, e[..., None])[..., 0])


def effective_count(series: np.ndarray) -> float:
    """How many independent samples a correlated series is worth: N / τ, with τ = 1 + 2 Σ ρ_k the integrated
    autocorrelation time, summed until the autocorrelation ρ_k first drops to zero or below (1 <= result <= N)."""
    n = series.size
    x = series - series.mean()
    var = float(x @ x)
    if n < 3 or var == 0.0:
        return float(n)
    f = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n] / var
    stop = np.nonzero(acf[1:] <= 0.0)[0]
    tau = 1.0 + 2.0 * float(acf[1:1 + (stop[0] if stop.size else n - 1)].sum())
    return float(min(n, max(1.0, n / tau)))


def _spaced(t: np.ndarray, spacing_ns: int) -> np.ndarray:
    """Indices of samples at least ``spacing_ns`` apart, from the first."""
    if spacing_ns <= 0:
        return np.arange(t.size)
    keep, nxt = [], None
    for k, tk in enumerate(t.tolist()):
        if nxt is None or tk >= nxt:
            keep.append(k)
            nxt = tk + spacing_ns
    return np.asarray(keep, dtype=int)


def _verdict(mean: float, lo: float, hi: float, confidence: float) -> tuple[bool, str, str]:
    ok = lo <= mean <= hi
    where = "inside" if ok else ("below" if mean < lo else "above")
    return ok, f"[{fmt_num(lo)}, {fmt_num(hi)}]", f"{where} the {confidence * 100:g} % interval [{fmt_num(lo)}, {fmt_num(hi)}]"


def evaluate_nees(c: Nees, store, start: int, end: int) -> tuple[bool, float, str, str, Pooled]:
    """(passed, mean NEES, limit text, message, the sums to pool over runs)."""
    names = list(c.truth)
    truths = c.truths()
    t, _ = store.series(f"{c.signal}.x.{names[0]}")
    m = (t >= start) & (t <= end)
    if not m.any():
        raise Unevaluable(f"no estimates of {c.signal} in the window {fmt_s(start / 1e9)} .. {fmt_s(end / 1e9)}")
    t = t[m]
    n = len(names)
    est = np.column_stack([store.series(f"{c.signal}.x.{a}")[1][m] for a in names])
    cov = np.empty((t.size, n, n))
    for i, a in enumerate(names):
        for j, b in enumerate(names[i:], i):
            cov[:, i, j] = cov[:, j, i] = store.series(f"{c.signal}.P.{a}.{b}")[1][m]
    delay = to_ns(c.delay)
    ref = np.empty((t.size, n))
    valid = np.ones(t.size, dtype=bool)
    for i, a in enumerate(names):
        tr, vr = store.series(canonical_ref(truths[a].signal))
        v, ok = metrics.zoh(tr, vr, t - delay)
        ref[:, i] = truths[a].scale * v + truths[a].offset
        valid &= ok
    if not valid.any():
        raise Unevaluable(f"the truth has no sample before the estimates of {c.signal}")
    t, est, cov, ref = t[valid], est[valid], cov[valid], ref[valid]
    keep = _spaced(t, to_ns(c.spacing))
    nees = nees_series(est[keep], cov[keep], ref[keep], [truths[a].wrap for a in names])
    count = int(keep.size)
    independent = effective_count(nees)
    conf = to_fraction(c.confidence, "confidence")
    lo, hi = chi2_interval(independent * n, independent, conf)
    mean = float(np.mean(nees))
    ok, limit, phrase = _verdict(mean, lo, hi, conf)
    message = (f"mean NEES {fmt_num(mean)} of {n} states ({', '.join(names)}) over {count} estimates "
               f"(worth {independent:.0f} independent ones), {phrase} (expected {n})")
    return ok, mean, limit, message, Pooled(total=float(np.sum(nees)), count=count, independent=independent,
                                            dof=independent * n)


def evaluate_nis(c: Nis, store, start: int, end: int) -> tuple[bool, float, str, str, Pooled]:
    t, nis = store.series(f"{c.signal}.nis")
    _, dim = store.series(f"{c.signal}.dim")
    m = (t >= start) & (t <= end)
    if not m.any():
        raise Unevaluable(f"no updates on {c.signal} in the window {fmt_s(start / 1e9)} .. {fmt_s(end / 1e9)}")
    nis, dim = nis[m], dim[m]
    count, dof = int(nis.size), float(dim.sum())
    conf = to_fraction(c.confidence, "confidence")
    lo, hi = chi2_interval(dof, count, conf)
    mean = float(np.mean(nis))
    ok, limit, phrase = _verdict(mean, lo, hi, conf)
    message = (f"mean NIS {fmt_num(mean)} over {count} updates ({dof:g} degrees of freedom), "
               f"{phrase} (expected {fmt_num(dof / count)})")
    return ok, mean, limit, message, Pooled(total=float(np.sum(nis)), count=count, independent=float(count), dof=dof)
