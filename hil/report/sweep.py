"""A sweep's merged report: every point's checks and metrics, the pass/fail matrix over the swept
parameters, a chosen metric plotted against each parameter (mean over seeds with a 95 % confidence
interval), and one JUnit file with a test suite per point."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from os import PathLike
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from hil.checks import CheckResult, fmt_value

from .html import write_html
from .junit import JunitSuite, write_junit_suites
from .markdown import _table
from .plots import file_name
from .table import EXIT_STATUS


class SweptRun(Protocol):
    """What the report needs of one point's result."""

    params: dict[str, Any]
    replicate: int
    seed: int
    exit_code: int
    results: list[CheckResult]
    error: str | None
    run_dir: str | None
    wall_s: float


def point_name(params: dict[str, Any], replicate: int | None) -> str:
    """``kp=0.5,ki=10#1``: the point's values by the last part of their path, and its seed's number
    (``replicate`` None: the combination alone, ``kp=0.5,ki=10``)."""
    values = ",".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in params.items())
    if replicate is None:
        return values or "(no parameters)"
    return f"{values}#{replicate}" if values else f"#{replicate}"


def confidence_interval(values: Sequence[float], level: float = 0.95) -> tuple[float, float]:
    """Mean and half-width of the Student-t confidence interval (hil.checks.stats.mean_interval), 0 with one
    value: an error bar on a plot, where one value is drawn without one."""
    from hil.checks.stats import mean_interval

    a = np.asarray(values, dtype=float)
    if len(a) < 2:
        return float(a.mean()), 0.0
    mean, low, _ = mean_interval(a, level)
    return mean, mean - low


def _finite(v: float | None) -> bool:
    return v is not None and math.isfinite(v)


def plot_metric(runs: Sequence[SweptRun], metric: str, param: str, path: Path) -> Path | None:
    """``metric`` against ``param``: a line per combination of the other parameters (one line, over all of
    them, when there are more than six), each point the mean over seeds with its 95 % interval. None if
    the parameter is not numeric or no run measured the metric."""
    groups: dict[tuple, dict[float, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        x = r.params.get(param)
        value = next((c.value for c in r.results if c.name == metric), None)
        if not isinstance(x, (int, float)) or isinstance(x, bool) or not _finite(value):
            continue
        others = tuple((k, v) for k, v in r.params.items() if k != param)
        groups[others][float(x)].append(float(value))
    if not groups:
        return None
    if len(groups) > 6:
        merged: dict[float, list[float]] = defaultdict(list)
        for g in groups.values():
            for x, vs in g.items():
                merged[x] += vs
        groups = {(): merged}
    fig = Figure(figsize=(7, 4), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for others, by_x in groups.items():
        xs = sorted(by_x)
        mean, half = zip(*(confidence_interval(by_x[x]) for x in xs))
        label = ", ".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in others) or metric
        ax.errorbar(xs, mean, yerr=half, marker="o", capsize=3, lw=1.2, label=label)
    unit = next((c.unit for r in runs for c in r.results if c.name == metric), "")
    ax.set_xlabel(param)
    ax.set_ylabel(f"{metric} [{unit}]" if unit else metric)
    ax.set_title(f"{metric} vs {param.rsplit('.', 1)[-1]} (mean, 95 % CI over seeds)")
    from .plots import save_figure

    return save_figure(fig, ax, path)


def pass_fail_matrix(runs: Sequence[SweptRun]) -> list[str]:
    """Markdown: runs passed of runs, by the first swept parameter (rows) and the second (columns), over
    seeds and any further parameters."""
    names = list(dict.fromkeys(k for r in runs for k in r.params))
    if not names:
        return []
    rows_key, cols_key = names[0], (names[1] if len(names) > 1 else None)
    cells: dict[tuple, list[int]] = defaultdict(lambda: [0, 0])
    row_vals, col_vals = {}, {}
    for r in runs:
        rv, cv = r.params.get(rows_key), r.params.get(cols_key) if cols_key else ""
        row_vals[repr(rv)], col_vals[repr(cv)] = rv, cv
        cell = cells[(repr(rv), repr(cv))]
        cell[0] += r.exit_code == 0
        cell[1] += 1
    header = [f"{rows_key} \\ {cols_key}", *map(str, col_vals.values())] if cols_key else [rows_key, "passed"]
    out = []
    for rk, rv in row_vals.items():
        row = [str(rv)]
        for ck in col_vals:
            ok, n = cells.get((rk, ck), (0, 0))
            row.append(("✅ " if ok == n else "❌ ") + f"{ok}/{n}" if n else "")
        out.append(row)
    return _table(header, out)


def _verdicts_section(runs: Sequence[SweptRun], verdicts: dict[str, list], command: Any) -> list[str]:
    """Each combination's statistical verdicts over its seeds, and how to rerun its worst seed alone."""
    from .seeds import verdict_rows

    lines = ["## Verdicts over seeds", "", "Each combination's checks over its seeds, by their acceptance "
             "rules (see `hil run --seeds`).", ""]
    header, rows = verdict_rows([(combo, v) for combo, vs in verdicts.items() for v in vs])
    lines += _table(header, rows) + [""]
    params = {point_name(r.params, None): r.params for r in runs}
    for combo, vs in verdicts.items():
        for v in vs:
            alone = f", alone: `{command(params[combo], v.worst_seed)}`" if command else ""
            lines.append(f"- {combo} `{v.name}` **{v.verdict}** — {v.rule}: {v.statistic}; worst seed "
                         f"{v.worst_seed}{alone}")
    return lines + [""]


def _points_table(runs: Sequence[SweptRun], names: list[str]) -> list[str]:
    """One row a point: its swept values, seed, status, each check's verdict and value, its run folder."""
    checks = list(dict.fromkeys(c.name for r in runs for c in r.results))
    rows = []
    for i, r in enumerate(runs):
        verdicts = {c.name: ("✅ " if c.passed else "❌ ") + fmt_value(c.value, c.unit) for c in r.results}
        rows.append([str(i), *(str(r.params.get(n, "")) for n in names), str(r.seed),
                     EXIT_STATUS.get(r.exit_code, f"exit {r.exit_code}"), *(verdicts.get(c, "") for c in checks),
                     r.run_dir or ""])
    return _table(["#", *names, "seed", "status", *checks, "run folder"], rows)


def write_sweep_report(
    out_dir: str | PathLike[str],
    *,
    name: str,
    title: str,
    summary: dict[str, str],
    runs: Sequence[SweptRun],
    metric: str | None,
    verdicts: dict[str, list] | None = None,
    command: Any = None,
) -> Path:
    """Write ``out_dir/report.md``, ``out_dir/plots/*.png`` and ``out_dir/junit.xml`` (its suites named
    ``name[point]``); ``runs`` in point order."""
    out = Path(out_dir)
    names = list(dict.fromkeys(k for r in runs for k in r.params))
    ok = sum(r.exit_code == 0 for r in runs)
    lines = [f"# {title}", "", f"**{ok} of {len(runs)} runs passed.**", ""]
    lines += _table(["", ""], [[k, v] for k, v in summary.items()]) + [""]
    if names:
        lines += ["## Pass/fail matrix", ""] + pass_fail_matrix(runs) + [""]
    if verdicts:
        lines += _verdicts_section(runs, verdicts, command)
    if metric and names:
        lines += [f"## {metric}", ""]
        for p in names:
            png = plot_metric(runs, metric, p, out / "plots" / file_name(f"{metric}-{p}"))
            if png is not None:
                lines += [f"![{metric} vs {p}](plots/{png.name})", ""]
    lines += ["## Every point", ""] + _points_table(runs, names) + [""]
    faults = [(i, r) for i, r in enumerate(runs) if r.error]
    if faults:
        lines += ["## Faults", ""] + [f"- point {i} ({point_name(r.params, r.replicate)}): {r.error}" for i, r in faults]
        lines += [""]
    write_junit_suites(out / "junit.xml", name, [
        JunitSuite(f"{name}[{point_name(r.params, r.replicate)}]", r.results, r.wall_s,
                   {"seed": str(r.seed), **{k: str(v) for k, v in r.params.items()}},
                   r.error if r.exit_code in (2, 3) else None)
        for r in runs])
    path = out / "report.md"
    path.write_text("\n".join(lines))
    write_html(path)  # report.html beside it, rendered from it
    return path
