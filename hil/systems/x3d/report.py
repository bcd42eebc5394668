"""The X3D paper beside our runs: Shakeel et al. 2022, Tables 6–8, against the step metrics of the runs of
``scenarios/x3d_paper/`` (``hil report x3d``; the shared mechanism is :mod:`hil.report.paper`).

The paper's values are read from ``data/x3d_shakeel2022.json`` (verbatim, with their source and the cells
the paper contradicts itself in); ours are computed from each run's recording. A run is recognised by
its resolved ``scenario.yaml``: the node whose type is one of the four controllers, the driver signals
wired into its ``x``/``y``/``z`` inputs and the timeline references wired into ``x_ref``... Each axis's
window runs from its reference's step to the next reference change (or the run's end).

Metrics follow MATLAB ``stepinfo``: 10–90 % rise time, 2 % settling band, overshoot and peak time relative
to the step (:func:`hil.checks.metrics.step_metrics`, on python-control's ``step_info``); RMS of
reference − response over the window; NRMS = RMS / (max − min) of the response (the definition that fits
the paper's rows; it never gives one). Several runs of one controller (``hil report x3d --seeds N``: seeds
1..N of its scenario) give ours as the mean ± 95 % interval and the range over them; the rankings rank
the means.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hil.checks.metrics import step_metrics
from hil.record.reader import RecordingSignals
from hil.report.paper import Row, comparison_table, merge_rows, paper_data, read_scenario, write_markdown

#: The folder ``hil report x3d`` runs when it is given no run folder.
SCENARIOS = "scenarios/x3d_paper"

#: Node type -> the paper's controller key.
CONTROLLER_TYPES = {"x3d.pid": "pid", "lqr": "lqr", "x3d.fuzzy": "fuzzy", "x3d.mrac": "mrac"}
AXES = ("x", "y", "z")
METRICS = ("settling_time", "rise_time", "overshoot", "peak_time", "rms", "nrms")


def paper_tables() -> dict:
    """The paper's Tables 6–8 with source, inconsistencies and caveats (the shipped JSON)."""
    return paper_data("x3d_shakeel2022", __package__)


@dataclass
class AxisRun:
    """One axis of one run: its metrics, and the response normalised to the step (for the overlay)."""

    window_s: float
    metrics: dict[str, float]
    t: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)


@dataclass
class PaperRun:
    controller: str  # pid, lqr, fuzzy, mrac
    path: Path
    scenario: str
    axes: dict[str, AxisRun]


def _wired(doc: dict, node: str) -> dict[str, str]:
    """Input port of ``node`` -> the signal wired into it."""
    out = {}
    for w in doc.get("wiring", []):
        src, _, dst = (part.strip() for part in str(w).partition("->"))
        n, _, port = dst.partition("/")
        if n == node:
            out[port] = src
    return out


def axis_metrics(t_ns: np.ndarray, y: np.ndarray, t0_ns: int, t1_ns: int, initial: float, target: float) -> AxisRun:
    """The paper's metrics of a step from ``initial`` to ``target`` at ``t0_ns``, over [t0, t1]."""
    keep = (t_ns >= t0_ns) & (t_ns <= t1_ns)
    t = (t_ns[keep] - t0_ns) / 1e9
    yy = y[keep]
    m = step_metrics(t, yy, target=target, initial=initial, t0=0.0)
    err = target - yy
    rms = float(np.sqrt(np.mean(err * err)))
    span = float(yy.max() - yy.min())
    metrics = {"settling_time": m.settling_time, "rise_time": m.rise_time, "overshoot": m.overshoot,
               "peak_time": m.peak_time, "rms": rms, "nrms": rms / span if span > 0 else math.inf}
    return AxisRun((t1_ns - t0_ns) / 1e9, metrics, t, (yy - initial) / (target - initial))


def read_run(run_dir: str | Path) -> PaperRun:
    """The metrics of one run folder of an ``x3d_paper`` scenario; ValueError names what is missing."""
    path = Path(run_dir)
    doc, rec = read_scenario(path), path / "recording.mcap"
    nodes = [n for n in doc["rig"]["nodes"] if n.get("type") in CONTROLLER_TYPES]
    if len(nodes) != 1:
        raise ValueError(f"{path}: expected one of the controllers {', '.join(CONTROLLER_TYPES)}, "
                         f"found {len(nodes)}")
    node = nodes[0]
    wired = _wired(doc, node["name"])
    store = RecordingSignals.from_file(str(rec))
    refs = {}
    for a in AXES:
        if a not in wired or f"{a}_ref" not in wired:
            raise ValueError(f"{path}: {node['name']}/{a} and {node['name']}/{a}_ref must be wired")
        refs[a] = store.series(wired[f"{a}_ref"] + ".value")
    # every reference change: the steps, and the ends of the windows
    changes = sorted(int(tr[i]) for tr, vr in refs.values() for i in np.nonzero(np.diff(vr))[0] + 1)
    axes = {}
    for a in AXES:
        tr, vr = refs[a]
        moved = np.nonzero(np.diff(vr))[0] + 1
        if moved.size == 0:
            raise ValueError(f"{path}: the reference {wired[f'{a}_ref']} never steps")
        t0 = int(tr[moved[0]])
        t1 = next((c for c in changes if c > t0), store.end_ns)
        ty, vy = store.series(wired[a] + ".value")
        axes[a] = axis_metrics(ty, vy, t0, t1, initial=float(vr[moved[0] - 1]), target=float(vr[moved[0]]))
    return PaperRun(CONTROLLER_TYPES[node["type"]], path, str(doc.get("name", path.name)), axes)


def _flags(paper: dict, axis: str, controller: str, metric: str) -> list[str]:
    return [f["reason"] for f in paper["inconsistent"]
            if f["axis"] in (axis, "*") and f["controller"] == controller and metric in f["metrics"]]


def ranking(values: dict[str, float]) -> list[str]:
    """Controllers from best (smallest) to worst; ties keep the paper's order."""
    order = list(CONTROLLER_TYPES.values())
    return sorted(values, key=lambda c: (values[c], order.index(c)))


def _mean_metric(runs: PaperRun | list[PaperRun], axis: str, metric: str) -> float:
    """A controller's metric: its run's, or the mean over its runs (seeds)."""
    runs = runs if isinstance(runs, list) else [runs]
    return float(np.mean([r.axes[axis].metrics[metric] for r in runs]))


def rankings(paper: dict, runs: dict[str, PaperRun | list[PaperRun]]) -> list[dict]:
    """Per axis and metric: the paper's ranking, ours (of the means over seeds), and whether the paper's
    column can be ranked (none of its cells is one the paper contradicts, and the metric is comparable
    across windows)."""
    out = []
    for a in AXES:
        for m in METRICS:
            ctrls = [c for c in runs if c in paper["tables"][a]]
            theirs = ranking({c: paper["tables"][a][c][m] for c in ctrls})
            ours = ranking({c: _mean_metric(runs[c], a, m) for c in ctrls})
            why = [f"{paper['controllers'][c]}: {r}" for c in ctrls for r in _flags(paper, a, c, m)]
            if m in paper["not_comparable"]:
                why.append(paper["not_comparable"][m])
            out.append({"axis": a, "metric": m, "paper": theirs, "ours": ours, "consistent": not why,
                        "reproduced": theirs == ours, "why": why})
    return out


def _overlay(runs: dict[str, PaperRun], paper: dict, axis: str, path: Path) -> Path:
    """Each controller's first run (seed), normalised to the step."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 3.6), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for c, run in runs.items():
        r = run.axes[axis]
        ax.plot(r.t, r.y, lw=1.2, label=paper["controllers"][c])
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    ax.axhspan(0.98, 1.02, color="tab:gray", alpha=0.15, lw=0)
    ax.set_title(f"1 m step on {axis} (normalised), ours — {paper['tables'][axis]['table']} of the paper")
    ax.set_xlabel("time since the step [s]")
    from hil.report.plots import save_figure

    return save_figure(fig, ax, path)


def write_report(run_dirs: list[str | Path], out_dir: str | Path) -> Path:
    """``out_dir/paper_report.md`` (+ ``plots/x3d_step_<axis>.png``): every metric and controller, the paper's
    value, ours (over every run of the controller given: seeds) and the difference; the rankings; the
    paper's inconsistencies. Returns its path."""
    paper = paper_tables()
    seeds: dict[str, list[PaperRun]] = {}
    for d in run_dirs:
        r = read_run(d)
        seeds.setdefault(r.controller, []).append(r)
    seeds = {c: seeds[c] for c in CONTROLLER_TYPES.values() if c in seeds}
    runs = {c: rs[0] for c, rs in seeds.items()}  # the first run of each: its window, the overlay
    out = Path(out_dir)
    lines = ["# X3D: the paper beside our runs", "", f"Paper: {paper['source']}", "",
             "Ours: " + ", ".join(f"{paper['controllers'][c]} = {_runs_named(rs)} ({rs[0].scenario})"
                                  for c, rs in seeds.items()),
             "", "Paper values are the targets put beside ours, never results. Ours over several runs (seeds) is "
             "the mean ± its 95 % Student-t interval and the range; ‘within’ means the paper's value lies in that "
             "interval, ‘above’/‘below’ that the whole interval does. A cell marked ⚠ is one the paper "
             "contradicts itself in (reasons below the table); ‘never’ means not settled within our window.", ""]
    for a in AXES:
        lines += [f"## {a}: {paper['tables'][a]['table']}", ""]
        rows: list[Row] = []
        notes: list[str] = []
        for c, rs in seeds.items():
            per_seed = []
            for r in rs:
                ax = r.axes[a]
                seed_rows = []
                for m in METRICS:
                    ours = ax.metrics[m]
                    flags = _flags(paper, a, c, m)
                    mark = ""
                    if flags:
                        for f in flags:
                            if f not in notes:
                                notes.append(f)
                        mark = "⚠ " + ", ".join(str(notes.index(f) + 1) for f in flags)
                    if m == "settling_time" and math.isinf(ours):
                        mark = (mark + "; " if mark else "") + f"not within 2 % by {ax.window_s:g} s"
                    pct = m == "overshoot"
                    seed_rows.append(Row((paper["controllers"][c], paper["metrics"][m]), paper["tables"][a][c][m],
                                         ours, unit="%" if pct else "", note=mark, diff="points" if pct else "percent"))
                per_seed.append(seed_rows)
            rows += per_seed[0] if len(per_seed) == 1 else merge_rows(per_seed)
        lines += comparison_table(rows, first=("Controller", "Metric"))
        lines.append("")
        lines += [f"{i + 1}. {n}" for i, n in enumerate(notes)]
        lines += ["", f"Our window on {a}: " + ", ".join(f"{paper['controllers'][c]} {r.axes[a].window_s:g} s"
                                                          for c, r in runs.items()) + ".", ""]
        name = f"x3d_step_{a}.png"
        _overlay(runs, paper, a, out / "plots" / name)
        lines += [f"![step on {a}](plots/{name})", ""]
    if len(runs) > 1:
        lines += ["## Rankings (best first" + (", of our means over seeds" if any(len(rs) > 1 for rs in seeds.values())
                                                else "") + ")", "",
                  "| Axis | Metric | Paper | Ours | Reproduced | Paper column rankable |", "|---|---|---|---|---|---|"]
        rk = rankings(paper, seeds)
        for row in rk:
            name = paper["metrics"][row["metric"]]
            label = paper["controllers"]
            lines.append(f"| {row['axis']} | {name} | {' < '.join(label[c] for c in row['paper'])} | "
                         f"{' < '.join(label[c] for c in row['ours'])} | "
                         f"{'yes' if row['reproduced'] else 'no'} | {'yes' if row['consistent'] else 'no'} |")
        good = [r for r in rk if r["consistent"]]
        lines += ["", f"Where the paper's column is self-consistent: {sum(r['reproduced'] for r in good)} of "
                  f"{len(good)} rankings reproduced.", ""]
    lines += ["## Why ours differ", ""]
    lines += [f"- {paper['controllers'][c]}: {paper['why_ours_differ'][c]}" for c in runs]
    lines += ["", "## Where the paper cannot be compared as printed", ""]
    lines += [f"- {m}: {why}" for m, why in paper["not_comparable"].items()]
    lines += [f"- {c}" for c in paper["claims"]]
    lines += [f"- {paper['controllers'][f['controller']]} on {f['axis'] if f['axis'] != '*' else 'every axis'}: "
              f"{f['reason']}" for f in paper["inconsistent"]]
    return write_markdown(out / "paper_report.md", lines)


def _runs_named(runs: list[PaperRun]) -> str:
    """`path` for one run; the count and the common folder for several (seeds)."""
    if len(runs) == 1:
        return f"`{runs[0].path}`"
    return f"{len(runs)} runs in `{runs[0].path.parent}`"
