"""``hil run SCENARIO --seeds N``: the scenario once a seed (seed K exactly as ``hil run --seed K``), on the
sweep's executors (this process, a local Dask cluster, an existing one), each seed's run folder under the
output folder, and one merged report with each check's statistical verdict; ``run_seed_grid``: the same
runs (and a parameter grid) without a report, for the paper reports and the seed table."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any
from dataclasses import dataclass, field

from rich.console import Console

from hil.checks.montecarlo import SeedsVerdict
from hil.runner.run import FAULT
from hil.scenario.loader import Loaded, load
from hil.sweep.cluster import Lost, open_executor
from hil.sweep.grid import seed_points
from hil.sweep.point import PointResult, PointTask
from hil.sweep.sweep import SweepResult, run_sweep
from hil.sweep.verdicts import exit_code, judge_runs


@dataclass
class SeedsResult:
    seeds: list[int]
    sweep: SweepResult
    verdicts: list[SeedsVerdict] = field(default_factory=list)

    @property
    def runs(self) -> list[PointResult]:
        """Every finished seed's result, in seed order."""
        return self.sweep.ordered

    @property
    def exit_code(self) -> int:
        """2 or 3 if a seed was invalid or faulted (or was lost); else 1 if a check FAILs, 5 if one is
        INCONCLUSIVE, 0 if every check PASSes."""
        return exit_code(self.verdicts, self.runs, len(self.sweep.lost))


def run_seeds(loaded: Loaded, seeds: list[int], out_dir: str, *, command: Callable[[int], str],
              workers: int | None = None, scheduler: str | None = None, console: Console | None = None,
              progress: bool = True) -> SeedsResult:
    """Run ``loaded`` once a seed of ``seeds`` into ``out_dir/seeds/seed-K`` and write ``out_dir/report.md``
    and ``junit.xml``. ``command(K)``: the command line that reproduces seed K alone (for the report)."""
    from hil.report.seeds import write_seeds_report

    sweep = run_sweep(loaded, out_dir, workers=workers, scheduler=scheduler, runs=os.path.join(out_dir, "seeds"),
                      console=console, progress=progress, points=seed_points(seeds), label="seeds")
    result = SeedsResult(seeds, sweep)
    result.verdicts = judge_runs(loaded, result.runs)
    summary = {
        "scenario": f"{loaded.scenario.name} ({loaded.file})",
        "seeds": _seed_text(seeds),
        "default acceptance": ("every seed passes (no rule)" if loaded.scenario.acceptance is None else
                               f"pass rate >= {loaded.scenario.acceptance.rate * 100:g} % at "
                               f"{loaded.scenario.acceptance.level * 100:g} % confidence"),
        "ran": f"{sweep.where}, {sweep.wall_s:.1f} s",
        "run folders": os.path.join(out_dir, "seeds"),
        **({"lost": ", ".join(str(x.task.point.seed) for x in sweep.lost)} if sweep.lost else {}),
    }
    write_seeds_report(out_dir, name=loaded.scenario.name, summary=summary, verdicts=result.verdicts,
                       runs=result.runs, command=command, exit_code=result.exit_code)
    return result


def _seed_text(seeds: list[int]) -> str:
    """``1-50`` or ``3, 7, 9`` (runs of consecutive seeds as ranges), and how many."""
    parts, start = [], seeds[0]
    for a, b in zip(seeds, seeds[1:] + [None]):
        if b != a + 1:
            parts.append(str(start) if start == a else f"{start}-{a}")
            start = b
    return f"{', '.join(parts)} ({len(seeds)} seeds)"


def run_seed_grid(scenario: str | Path, seeds: Sequence[int], out_dir: str | Path, *,
                  params: Sequence[Mapping[str, Any]] = ({},), workers: int | None = None,
                  scheduler: str | None = None) -> list[PointResult]:
    """Run ``scenario`` at each seed, for each ``params`` combination (scenario path -> value, as ``--set``),
    into ``out_dir/<point>``, and return the results in that order, writing no report: the runs a paper
    report or the seed table (``bench/seed_table.py``) judge a scenario on. A run no worker could finish
    comes back as a fault naming why."""
    loaded = load(str(scenario))
    runs = os.path.abspath(out_dir)
    tasks = [PointTask(document=loaded.document, file=os.path.abspath(loaded.file), point=p, runs=runs)
             for p in seed_points(list(seeds), params)]
    out: dict[int, PointResult] = {}
    with open_executor(workers, scheduler) as executor:
        for r in executor.run(tasks, f"{loaded.scenario.name}-seeds"):
            if isinstance(r, Lost):
                r = PointResult(point=r.task.point, exit_code=FAULT, error=f"lost: {r.error}")
            out[r.point.index] = r
    return [out[i] for i in sorted(out)]
