"""A check's verdict over many seeds: its pass count, pass rate with a Clopper-Pearson interval, the
distribution of its value with the worst seed, and PASS / FAIL / INCONCLUSIVE by its acceptance rule
(hil.checks.acceptance), or for ``nees``/``nis`` by the pooled Monte Carlo consistency test.

Pure functions of the check specs and the runs' results: the same results give the same verdicts,
whatever order or worker the runs came from (results are taken in seed order).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import msgspec

from .acceptance import STATISTICS, Acceptance, describe
from .consistency import pooled_test
from .evaluate import CheckResult
from .spec import Bounds, Check, Nees, Nis
from .stats import Distribution, distribution, mean_interval, pass_rate_interval
from .values import fmt_num, fmt_value, to_fraction

PASS, FAIL, INCONCLUSIVE = "PASS", "FAIL", "INCONCLUSIVE"

#: The confidence of the pass-rate interval shown beside a verdict whose rule states none.
DEFAULT_CONFIDENCE = 0.95


class SeedsVerdict(msgspec.Struct, kw_only=True):
    """One check over N seeds."""

    name: str
    kind: str
    signal: str
    unit: str
    verdict: str
    #: The rule that decided, in words ("pass rate >= 95 % at 90 % confidence").
    rule: str
    #: What the rule measured, in words ("p95 = 0.31 s; 50 of 50 seeds <= 0.4 s ...").
    statistic: str
    passed: int
    runs: int
    confidence: float
    rate_low: float
    rate_high: float
    #: The value over the seeds that measured one (None: no seed did).
    values: Distribution | None
    worst_seed: int
    worst_value: float | None
    #: How the value was measured (a step-response check's filter), as in each run.
    definition: str = ""

    @property
    def message(self) -> str:
        return f"{self.verdict}: {self.rule}; {self.statistic}"


def _worst(check: Check, seeds: Sequence[int], results: Sequence[CheckResult]) -> int:
    """Index of the worst run: a failing one if any, by its value in the check's bad direction."""
    def badness(r: CheckResult) -> float:
        if r.value is None:
            return math.inf
        if isinstance(check, (Nees, Nis)):  # away from the expected mean, either side
            expected = r.pooled.dof / r.pooled.independent if r.pooled else 1.0
            return abs(math.log(max(r.value, 1e-300) / expected))
        if isinstance(check, Bounds) and check.max is None:
            return -r.value  # the value is the minimum: lower is worse
        return r.value
    return max(range(len(results)), key=lambda i: (not results[i].passed, badness(results[i]), -seeds[i]))


def judge(check: Check, seeds: Sequence[int], results: Sequence[CheckResult],
          default: Acceptance | None = None) -> SeedsVerdict:
    """The verdict of ``check`` over ``results`` (one a seed, ``seeds[i]`` for ``results[i]``): by the check's
    own ``acceptance``, else the scenario's ``default`` (not for nees/nis: they pool), else every seed."""
    if not results or len(seeds) != len(results):
        raise ValueError("judge: one result per seed, at least one")
    rule = check.acceptance or (None if isinstance(check, (Nees, Nis)) else default)
    n = len(results)
    passed = sum(r.passed for r in results)
    conf = rule.level if rule is not None else DEFAULT_CONFIDENCE
    lo, hi = pass_rate_interval(passed, n, conf)
    values = [r.value for r in results if r.value is not None]
    dist = distribution(values) if values else None
    worst = _worst(check, seeds, results)
    first = results[0]
    base = dict(name=first.name, kind=first.kind, signal=first.signal, unit=first.unit, passed=passed, runs=n,
                confidence=conf, rate_low=lo, rate_high=hi, values=dist, worst_seed=int(seeds[worst]),
                worst_value=results[worst].value, definition=first.definition)
    rate = f"{passed} of {n} seeds passed (pass rate in [{lo * 100:.1f}, {hi * 100:.1f}] % at {conf * 100:g} %)"
    if rule is None and isinstance(check, (Nees, Nis)):
        verdict, text, statistic = _pooled(check, results)
        return SeedsVerdict(verdict=verdict, rule=text, statistic=f"{statistic}; {rate}", **base)
    if rule is None:
        return SeedsVerdict(verdict=PASS if passed == n else FAIL, rule=describe(None), statistic=rate, **base)
    if rule.rate is not None:
        verdict = PASS if lo >= rule.rate else (FAIL if hi < rule.rate else INCONCLUSIVE)
        return SeedsVerdict(verdict=verdict, rule=describe(rule), statistic=rate, **base)
    bound = check.bound(rule.max)
    shown = fmt_value(bound, first.unit)
    verdict, statistic = _metric(rule, bound, shown, [r.value for r in results], dist, first.unit)
    return SeedsVerdict(verdict=verdict, rule=describe(rule, shown), statistic=statistic, **base)


def _metric(rule: Acceptance, bound: float, shown: str, values: list[float | None], dist: Distribution | None,
            unit: str) -> tuple[str, str]:
    n = len(values)
    measured = [v for v in values if v is not None]
    if rule.metric == "max":
        worst = max((math.inf if v is None else v) for v in values)
        return (PASS if worst <= bound else FAIL), f"worst seed {fmt_value(worst, unit)}"
    if rule.metric == "mean":
        if len(measured) < n or not all(math.isfinite(v) for v in measured):
            return FAIL, "a seed has no finite value: the mean is unbounded"
        mean, lo, hi = mean_interval(measured, rule.level)
        verdict = PASS if hi <= bound else (FAIL if lo > bound else INCONCLUSIVE)
        return verdict, (f"mean {fmt_value(mean, unit)}, its {rule.level * 100:g} % interval "
                         f"[{fmt_value(lo, unit)}, {fmt_value(hi, unit)}]")
    q = STATISTICS[rule.metric]
    below = sum(v is not None and v <= bound for v in values)
    lo, hi = pass_rate_interval(below, n, rule.level)
    # "p95 <= max" is "at least 95 % of runs <= max": the binomial test of that fraction, distribution-free.
    verdict = PASS if lo >= q else (FAIL if hi < q else INCONCLUSIVE)
    observed = getattr(dist, rule.metric) if dist is not None and len(measured) == n else math.inf
    return verdict, (f"{rule.metric} {fmt_value(observed, unit)}; {below} of {n} seeds <= {shown} "
                     f"(fraction in [{lo * 100:.1f}, {hi * 100:.1f}] %, needs >= {q * 100:g} %)")


def _pooled(check: Nees | Nis, results: Sequence[CheckResult]) -> tuple[str, str, str]:
    what = "NEES" if isinstance(check, Nees) else "NIS"
    conf = to_fraction(check.confidence, "confidence")
    text = (f"pooled {what}: averaged over the {len(results)} runs, against the chi-square interval of the "
            f"runs' summed degrees of freedom (Bar-Shalom's Monte Carlo test) at {conf * 100:g} %")
    if any(r.pooled is None for r in results):
        return FAIL, text, "a run has no " + what + " to pool (its check could not be evaluated)"
    pooled = [r.pooled for r in results]
    inside, mean, lo, hi = pooled_test(pooled, conf)
    dof = sum(p.dof for p in pooled)
    where = "inside" if inside else ("below" if mean < lo else "above")
    return (PASS if inside else FAIL), text, (f"mean {what} {fmt_num(mean)} over {sum(p.count for p in pooled)} terms "
                                              f"({dof:.0f} degrees of freedom), {where} [{fmt_num(lo)}, {fmt_num(hi)}]")


def overall(verdicts: Sequence[SeedsVerdict]) -> str:
    """FAIL if any check failed, else INCONCLUSIVE if any is, else PASS."""
    kinds = {v.verdict for v in verdicts}
    return FAIL if FAIL in kinds else (INCONCLUSIVE if INCONCLUSIVE in kinds else PASS)
