"""A sweep end to end: expand the grid, skip what a resumed folder already holds, run the rest where the
executor says, record each result in the manifest as it arrives, and write the merged report."""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from rich.console import Console

from hil.checks.montecarlo import SeedsVerdict
from hil.runner.run import FAULT, INVALID, PASSED, worst_exit_code
from hil.scenario.loader import Loaded
from hil.sweep.cluster import Lost, open_executor
from hil.sweep.grid import Point, expand
from hil.sweep.manifest import Manifest, fingerprint
from hil.sweep.point import PointResult, PointTask
from hil.sweep.verdicts import exit_code, judge_runs


@dataclass
class SweepResult:
    out_dir: str
    points: list[Point]
    #: Point index -> result, for every finished point (resumed ones included).
    results: dict[int, PointResult] = field(default_factory=dict)
    #: Points no worker could finish; a resume runs them again.
    lost: list[Lost] = field(default_factory=list)
    resumed: int = 0
    wall_s: float = 0.0
    where: str = ""
    #: Parameter combination -> its checks' verdicts over its seeds (a sweep with ``seeds`` > 1).
    verdicts: dict[str, list[SeedsVerdict]] = field(default_factory=dict)

    @property
    def ordered(self) -> list[PointResult]:
        return [self.results[p.index] for p in self.points if p.index in self.results]

    @property
    def exit_code(self) -> int:
        """The worst of the points' exit codes (a lost point counts as a fault); with seeds per combination,
        a fault first, then the statistical verdicts (FAIL 1, INCONCLUSIVE 5)."""
        if self.verdicts:
            return exit_code([v for vs in self.verdicts.values() for v in vs], self.ordered, len(self.lost))
        return worst_exit_code([r.exit_code for r in self.results.values()] + [FAULT] * len(self.lost))


def group_by_params(runs: Sequence[PointResult]) -> dict[str, list[PointResult]]:
    """The runs of each parameter combination (its name as the report shows it), in order."""
    from hil.report.sweep import point_name

    groups: dict[str, list[PointResult]] = {}
    for r in runs:
        groups.setdefault(point_name(r.params, None), []).append(r)
    return groups


def _progress(console: Console, total: int, done: int, label: str = "sweep"):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    bar = Progress(TextColumn(f"[bold]{label}"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[failed]}"),
                   TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), console=console, transient=True)
    task = bar.add_task("sweep", total=total, completed=done, failed="")
    return bar, task


def run_sweep(loaded: Loaded, out_dir: str, *, workers: int | None = None, scheduler: str | None = None,
              runs: str | None = None, resume: bool = False, metric: str | None = None,
              console: Console | None = None, progress: bool = True, points: list[Point] | None = None,
              label: str = "sweep") -> SweepResult:
    """Run every point of ``loaded``'s sweep and write ``out_dir/report.md``, ``junit.xml`` and the manifest.

    ``runs``: where each point's run folder goes — a folder every worker can write (default
    ``out_dir/points``: this machine, or a shared file system) or an fsspec URL the folders are uploaded to.
    ``resume``: ``out_dir`` holds this sweep interrupted; its finished points are not run again.
    ``points``: these points instead of the sweep's (``hil run --seeds``: one a seed, their report the
    caller's); ``label`` names them in the progress line.
    """
    console = console or Console(stderr=True)
    own = points is None
    points = expand(loaded) if own else points
    fp = fingerprint(loaded.document, points)
    manifest = Manifest(out_dir)
    runs = runs or (manifest.runs() if resume else None) or os.path.join(out_dir, "points")
    if "://" not in runs:
        runs = os.path.abspath(runs)  # workers may run in another directory
    result = SweepResult(out_dir, points)
    if resume:
        result.results = manifest.resume(fp)
        result.resumed = len(result.results)
    else:
        manifest.create(loaded.file, fp, points, runs)
    todo = [PointTask(document=loaded.document, file=os.path.abspath(loaded.file), point=p, runs=runs)
            for p in points if p.index not in result.results]
    wall0 = time.perf_counter()
    with open_executor(workers, scheduler) as executor:
        result.where = executor.description
        if progress:
            console.print(f"{label} {loaded.scenario.name}: {len(points)} points ({len(todo)} to run) "
                          f"{executor.description}; outputs in {out_dir}", style="dim", markup=False, soft_wrap=True)
        _collect(executor.run(todo, fp), result, manifest, console, progress, label)
    result.wall_s = time.perf_counter() - wall0
    if not own:
        return result
    if loaded.sweep.seeds > 1:  # several seeds a combination: each combination's statistical verdicts
        result.verdicts = {name: judge_runs(loaded, group) for name, group in group_by_params(result.ordered).items()}
    _write_report(loaded, result, metric or loaded.sweep.metric or next(
        (c.label() for c in loaded.scenario.checks), None), runs)
    return result


def _collect(items, result: SweepResult, manifest: Manifest, console: Console, progress: bool, label: str) -> None:
    """Each point's outcome as it comes (a result, or a point lost with its worker) into ``result`` and the
    manifest, with a progress bar on a terminal."""
    bar = task = None
    failed = sum(r.exit_code != PASSED for r in result.results.values())
    if progress and console.is_terminal:
        bar, task = _progress(console, len(result.points), result.resumed, label)
        bar.start()
    try:
        for item in items:
            if isinstance(item, Lost):
                result.lost.append(item)
                failed += 1
                console.print(f"point {item.task.point.index} lost: {item.error}", style="red", markup=False,
                              soft_wrap=True)
            else:
                manifest.append(item)
                result.results[item.point.index] = item
                failed += item.exit_code != PASSED
                if item.exit_code in (INVALID, FAULT) and progress:
                    console.print(f"point {item.point.index}: {item.error}", style="red", markup=False,
                                  soft_wrap=True)
            if bar is not None:
                bar.update(task, advance=1, failed=f"[red]{failed} failed[/]" if failed else "")
    finally:
        if bar is not None:
            bar.stop()


def _write_report(loaded: Loaded, result: SweepResult, metric: str | None, runs: str) -> None:
    from hil.report.sweep import write_sweep_report

    spec = loaded.sweep
    summary = {
        "scenario": f"{loaded.scenario.name} ({loaded.file})",
        "points": f"{len(result.points)} ({spec.mode} of {len(spec.params)} parameters × {spec.seeds} seeds)",
        "sweep seed": str(loaded.scenario.seed),
        "ran": f"{result.where}, {result.wall_s:.1f} s" + (f"; {result.resumed} points resumed" if result.resumed else ""),
        "run folders": runs,
        **({"lost (resume to re-run)": ", ".join(str(x.task.point.index) for x in result.lost)} if result.lost else {}),
    }
    write_sweep_report(result.out_dir, name=loaded.scenario.name, title=f"hil sweep: {loaded.scenario.name}",
                       summary=summary, runs=result.ordered, metric=metric, verdicts=result.verdicts,
                       command=lambda params, seed: alone_command(loaded.file, params, seed))


def alone_command(file: str, params: dict, seed: int) -> str:
    """The command that runs one point of a sweep alone (the sweep switched off, its values set): the same
    recording as the point's. Overrides given to the sweep itself are not known here: add them."""
    import shlex

    args = ["hil", "run", file, "--set", "sweep={}"]
    for path, value in params.items():
        args += ["--set", f"{path}={value}"]
    return shlex.join([*args, "--seed", str(seed)])
