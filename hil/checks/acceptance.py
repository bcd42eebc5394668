"""Acceptance rules: what a check (or a whole scenario) must show over many seeds (``hil run --seeds N``).

Two kinds of rule, one key each:

* on the pass rate, ``{pass_rate: 0.95, confidence: 0.9}``: the Clopper-Pearson interval of the runs
  that passed, at ``confidence``, decides: PASS if its lower bound is at least ``pass_rate``, FAIL if its
  upper bound is below it, INCONCLUSIVE (too few seeds to tell) otherwise;
* on the metric itself, ``{metric: p95, max: 0.4s}`` (``max`` in the check's own syntax: a duration for
  times, ``"15%"`` for overshoot ...): ``p50``/``p90``/``p95``/``p99`` are tested distribution-free, as
  the pass rate of "value <= max" against the quantile (the same interval, so p95 <= max needs enough
  seeds to show it); ``mean`` by its Student-t interval (PASS if the interval lies below ``max``, FAIL if
  above, INCONCLUSIVE if it straddles it); ``max`` (the worst seed) by every seed's value.

Without a rule a check passes only if it passed on every seed; ``nees`` and ``nis`` checks are judged by
the pooled Monte Carlo test instead (hil.checks.consistency), unless their own ``acceptance:`` says otherwise.
"""

from __future__ import annotations

import msgspec

from .values import Fraction, to_fraction

#: The metric statistics a rule may bound, and the quantile each tests (None: not a quantile).
STATISTICS: dict[str, float | None] = {"mean": None, "max": None, "p50": 0.5, "p90": 0.9, "p95": 0.95, "p99": 0.99}


class Acceptance(msgspec.Struct, forbid_unknown_fields=True, kw_only=True):
    """One rule: ``pass_rate``, or ``metric`` with ``max``; ``confidence`` of the interval (default 95 %)."""

    pass_rate: Fraction | None = None
    metric: str | None = None
    #: The bound on ``metric``, in the check's own syntax (its ``max``); read by the check (spec.py).
    max: float | str | None = None
    confidence: Fraction = 0.95

    def __post_init__(self) -> None:
        if self.metric is not None and self.metric not in STATISTICS:
            raise ValueError(f"metric: expected one of {', '.join(STATISTICS)}, got {self.metric!r}")
        if (self.pass_rate is None) == (self.metric is None):
            raise ValueError("give exactly one of 'pass_rate' (e.g. 0.95) or 'metric' (one of "
                             f"{', '.join(STATISTICS)}) with 'max'")
        if self.pass_rate is not None:
            rate = to_fraction(self.pass_rate, "pass_rate")
            if not 0.0 < rate <= 1.0:
                raise ValueError(f"pass_rate: expected a fraction in (0, 1] such as 0.95 or '95%', got {self.pass_rate!r}")
            if self.max is not None:
                raise ValueError("max: bounds a 'metric'; a pass-rate rule has none")
        elif self.max is None:
            raise ValueError(f"max: the bound on {self.metric} is missing (e.g. {{metric: {self.metric}, max: 0.4s}})")
        c = to_fraction(self.confidence, "confidence")
        if not 0.0 < c < 1.0:
            raise ValueError(f"confidence: expected a fraction between 0 and 1 such as 0.9 or '90%', got {self.confidence!r}")

    @property
    def rate(self) -> float | None:
        return None if self.pass_rate is None else to_fraction(self.pass_rate, "pass_rate")

    @property
    def level(self) -> float:
        return to_fraction(self.confidence, "confidence")


def describe(rule: Acceptance | None, limit_text: str = "") -> str:
    """The rule in words, as the report shows it."""
    if rule is None:
        return "every seed passes (no acceptance rule)"
    conf = f"{rule.level * 100:g} % confidence"
    if rule.rate is not None:
        return f"pass rate >= {rule.rate * 100:g} % at {conf}"
    if rule.metric == "max":
        return f"worst seed <= {limit_text}"
    return f"{rule.metric} <= {limit_text} at {conf}"
