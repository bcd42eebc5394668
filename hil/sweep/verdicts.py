"""Statistical verdicts of a multi-seed run or sweep: the runs of one parameter combination judged together,
check by check (hil.checks.montecarlo), and the exit code they make.

A run that faulted still counts: its checks are not evaluable, so they did not pass; a run with no results
at all (invalid, lost) counts as failing every check.
"""

from __future__ import annotations

from collections.abc import Sequence

from hil.checks import CheckResult
from hil.checks.montecarlo import FAIL, INCONCLUSIVE, PASS, SeedsVerdict, judge, overall
from hil.runner.run import FAILED, FAULT, INCONCLUSIVE as INCONCLUSIVE_EXIT, INVALID, PASSED, REALTIME_LOST, worst_exit_code
from hil.scenario.loader import Loaded
from hil.sweep.point import PointResult

#: A verdict's exit code (a fault or invalid input outranks them: see exit_code).
VERDICT_EXIT = {PASS: PASSED, FAIL: FAILED, INCONCLUSIVE: INCONCLUSIVE_EXIT}


def judge_runs(loaded: Loaded, runs: Sequence[PointResult]) -> list[SeedsVerdict]:
    """One verdict a check of the scenario over ``runs`` (one parameter combination, in seed order)."""
    checks = list(loaded.scenario.checks)
    default = loaded.scenario.acceptance
    seeds = [r.seed for r in runs]
    out = []
    for i, check in enumerate(checks):
        results = [r.results[i] if i < len(r.results) else _missing(check, r) for r in runs]
        out.append(judge(check, seeds, results, default))
    return out


def _missing(check, run: PointResult) -> CheckResult:
    return CheckResult(name=check.label(), kind=check.kind, signal=check.signal, passed=False, value=None, limit="—",
                       unit="", message=f"not evaluated: {run.error or 'the run did not finish'}", evaluable=False)


def exit_code(verdicts: Sequence[SeedsVerdict], runs: Sequence[PointResult], lost: int = 0) -> int:
    """Invalid input (2), a fault (3, a lost run too) or real time lost (4) first (in that order); then
    FAIL 1, INCONCLUSIVE 5, PASS 0."""
    broken = [r.exit_code for r in runs if r.exit_code in (INVALID, FAULT, REALTIME_LOST)] + [FAULT] * bool(lost)
    if broken:
        return worst_exit_code(broken)
    return VERDICT_EXIT[overall(verdicts)] if verdicts else worst_exit_code(r.exit_code for r in runs)
