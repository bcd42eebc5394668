"""Checks: metrics and assertions that decide whether a run passed.

``Check`` is the tagged union a scenario's ``checks:`` list is validated against; ``evaluate`` turns
checks and a run's signals into ``CheckResult``s; the metric functions work on plain arrays.
"""

from .evaluate import CheckResult, evaluate
from .metrics import LatencyResult, StepMetrics, entry_index, first_change, latency, rmse, step_metrics, zoh
from .spec import (
    KINDS,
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
    canonical_ref,
)
from .store import ArrayStore, ColumnStore, SignalStore, missing_signal
from .values import fmt_value

__all__ = [
    "KINDS", "ArrayStore", "Bounds", "ColumnStore", "Check", "CheckResult", "Latency", "LatencyResult", "Nees", "Nis",
    "Overshoot", "RiseTime", "Rmse", "SettlingTime", "SignalStore", "SteadyStateError", "StepMetrics", "Within",
    "canonical_ref", "entry_index", "evaluate", "first_change", "fmt_value", "latency", "missing_signal",
    "rmse", "step_metrics", "zoh",
]
