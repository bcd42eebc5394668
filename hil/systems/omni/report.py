"""The omni calibration paper beside our runs: Palacín, Rubies, Clotet 2022, Tables 4–6 (B-4, B-5, B-6)
and Eq. 17, against ``hil calibrate``'s table of a flower sweep (``hil report omni [SWEEP]``; the shared
mechanism is :mod:`hil.report.paper`).

The paper's values come from ``data/omni_palacin2022.json`` (with their source and the paper's
inconsistencies); ours from the sweep's recordings: its ``calibration.json`` when ``hil calibrate`` wrote
one there, otherwise the calibration is run here (and written there). Our DE stands beside the paper's GA,
our bounded least squares beside its Fmin. The emulated base's planted parameters are the paper's Table
B-5 values, so the recovered parameters are compared with them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hil.systems.omni import calibration as cal
from hil.systems.omni.kinematics import FLOWER, PARAM_NAMES, integrate, inverse
from hil.systems.omni import runs as calrep
from hil.report.paper import Row, comparison_table, merge_rows, paper_data, write_markdown

#: The folder ``hil report omni`` runs (its sweep) when it is given no run folder.
SCENARIOS = "scenarios/omni_calibration"

METHOD = {"de": "GA", "ls": "Fmin"}
#: The calibrated row of Table 6 is where the reference's noise (σ 9.2 mm, 0.86°) was read from.
FROM_INPUT = "input: the reference's noise was read from this row, so it matches by construction"
METRIC_NAMES = {"rms_dist": ("RMS distance", "m"), "rms_angle_deg": ("RMS angle", "°"),
                "max_dist": ("max distance", "m"), "max_angle_deg": ("max angle", "°"),
                "final_dist": ("final distance", "m"), "final_angle_deg": ("final angle", "°"),
                "cf": ("CF_VALIDATION", "")}


def paper_tables() -> dict:
    return paper_data("omni_palacin2022", __package__)


def ours(folder: Path) -> tuple[dict, list[cal.Run] | None]:
    """Our calibration table (``Table.to_json`` form) of a sweep folder, and its runs when they were read."""
    done = folder / "calibration.json"
    if done.exists():
        return json.loads(done.read_text(encoding="utf-8")), None
    runs, minv, planted = calrep.read_runs(sweep_folder(folder))
    table = cal.calibrate(runs, minv, planted=planted)
    calrep.write(table, runs, folder)
    return table.to_json(), runs


def sweep_folder(folder: Path) -> Path:
    """The sweep of a folder ``hil calibrate SCENARIO --out`` wrote (its ``runs/``), or the folder itself."""
    return folder / "runs" if (folder / "runs" / "points.jsonl").exists() else folder


def _paper_label(label: str) -> str:
    """STE-DE5 -> STE-GA5, STB-LS1 -> STB-Fmin1 (ours' counterpart in the paper)."""
    if label == "None":
        return label
    st, _, rest = label.partition("-")
    return f"{st}-{METHOD[rest[:2].lower()]}{rest[2:]}"


def _explained(unc: float, cal_: float, b6: dict, key: str) -> float:
    i = b6["metrics"].index(key)
    p_unc, p_cal = b6["uncalibrated"][i], b6["calibrated"][i]
    return float(np.sqrt(max(unc ** 2 - cal_ ** 2, 0.0)) / np.sqrt(p_unc ** 2 - p_cal ** 2))


def _best(rows: list[dict], key: str, value) -> dict[str, float]:
    best: dict[str, float] = {}
    for r in rows:
        if r["strategy"] != "None":
            best[r["strategy"]] = min(best.get(r["strategy"], float("inf")), value(r))
    return best


def _flower_plot(runs: list[cal.Run], table: dict, path: Path) -> Path:
    """One repetition of every trajectory: the reference, the uncalibrated odometry and the best fit's."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from hil.report.plots import save_figure

    rows = [r for r in table["rows"] if r["fit"] is not None]
    best = min(rows, key=lambda r: r["validation"]["cf"])
    fig = Figure(figsize=(9.5, 7.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    rep = max(r.replicate for r in runs)
    shown = sorted((r for r in runs if r.replicate == rep), key=lambda r: list(FLOWER).index(r.trajectory))
    for i, r in enumerate(shown):
        first = i == 0
        ax.plot(r.gt[:, 0], r.gt[:, 1], "o", ms=2.5, color="black", label="reference" if first else None)
        odo = integrate(r.increments, np.asarray(table["nominal_Minv"]), r.start)
        ax.plot(odo[:, 0], odo[:, 1], color="tab:red", lw=0.8, label="odometry, nominal" if first else None)
        odo = integrate(r.increments, np.asarray(best["fit"]["Minv"]), r.start)
        ax.plot(odo[:, 0], odo[:, 1], color="tab:blue", lw=0.8, label=f"odometry, {best['label']}" if first else None)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"The 36 flower trajectories (repetition {rep}, a validation run)")
    return save_figure(fig, ax, path)


#: ``hil report omni --seeds N`` runs the flower sweep (one replicate of the paper's experiment: 36
#: trajectories x 10 repetitions) once a seed, its scenario seed K, into ``seed-K``: ours is then each
#: quantity over N independent experiments (the reference's noise differs), as the other papers' rows are.
SWEEP_OVER_SEEDS = True


def _after(table: dict) -> dict | None:
    """The row put beside the paper's calibrated one: our STE-DE with the most repetitions (its STE-GA5)."""
    rows = {r["label"]: r for r in table["rows"]}
    fitted = [r for r in table["rows"] if r["fit"] is not None]
    return rows.get(f"STE-DE{max((r['reps'] for r in fitted if r['strategy'] == 'STE'), default=1)}") or (
        min(fitted, key=lambda r: r["validation"]["cf"]) if fitted else None)


def _table6_rows(table: dict, b6: dict) -> list[Row]:
    """Table B-6 before and after calibration, with the best curved calibration, for one experiment."""
    before, after = next(r for r in table["rows"] if r["label"] == "None"), _after(table)
    t6 = []
    for i, key in enumerate(b6["metrics"]):
        name, unit = METRIC_NAMES[key]
        t6.append(Row((name, "uncalibrated"), b6["uncalibrated"][i], before["validation"][key], unit, digits=".4g"))
        if after is not None:
            ours_after = after["validation"][key]
            t6.append(Row((name, f"calibrated (paper STE-GA5, ours {after['label']})"), b6["calibrated"][i],
                          ours_after, unit, FROM_INPUT, digits=".4g"))
            t6.append(Row((name, "improvement"), b6["improvement_pct"][i],
                          100 * (before["validation"][key] - ours_after) / before["validation"][key],
                          "%", diff="points", digits=".1f"))
    return t6


def _table4_rows(table: dict, b4: dict) -> list[Row]:
    """Table B-4: every fitted strategy and method beside the paper's counterpart, for one experiment."""
    pb4 = {r["label"]: r for r in b4["rows"]}
    t4 = []
    for r in table["rows"]:
        if r["fit"] is None:
            continue
        p = pb4.get(_paper_label(r["label"]), {})
        lab = (r["label"], _paper_label(r["label"]))
        t4.append(Row(lab + ("CF_CAL",), p.get("cf_cal"), r["fit"]["cf_cal"], digits=".4f"))
        t4.append(Row(lab + ("CF_VAL",), p.get("cf_val"), r["validation"]["cf"], digits=".4f"))
        t4.append(Row(lab + ("improvement",), p.get("improvement_pct"), 100 * r["improvement_cf"], "%",
                      diff="points", digits=".1f"))
    return t4


def _over_seeds(per_seed: list[list[Row]]) -> list[Row]:
    return per_seed[0] if len(per_seed) == 1 else merge_rows(per_seed)


def _ranking(paper: dict, tables: list[dict]) -> list[str]:
    """The training subsets by each one's best validation CF (ours: the mean over the experiments)."""
    pbest = _best(paper["table_b4"]["rows"], "cf_val", lambda r: r["cf_val"])
    each = [_best(t["rows"], "cf", lambda r: r["validation"]["cf"]) for t in tables]
    obest = {k: float(np.mean([b[k] for b in each])) for k in each[0]}
    order = lambda d: " < ".join(sorted(d, key=d.get))  # noqa: E731
    curved, straight = ("STB", "STD", "STE"), ("STA", "STC")
    holds = lambda d: all(d[c] < d[s] for c in curved for s in straight if c in d and s in d)  # noqa: E731
    ours = f"ours{f' (means over {len(tables)} experiments; in {sum(map(holds, each))} of them)' if len(tables) > 1 else ''}"
    return ["## The training subsets' ranking (best validation CF of each)", "",
            f"- paper: {order(pbest)}", f"- ours: {order(obest)}",
            f"- curved subsets (STB, STD, STE) better than every straight one (STA, STC): paper "
            f"{'yes' if holds(pbest) else 'no'}, {ours} {'yes' if holds(obest) else 'no'}. Within the curved group "
            "and within the straight one the paper's order is not self-consistent (GA and Fmin swap, Z = 1 "
            "beats Z = 5), so only the two groups are compared.", ""]


def _parameters(paper: dict, table: dict, after: dict, first: str) -> list[str]:
    """The paper's calibration (Table 5, Eq. 17) beside the planted and the recovered parameters."""
    b5 = paper["table_b5"]
    lines = [f"## Parameters: the paper's calibrated robot (Table 5) is our planted one{first}", "",
             "| | " + " | ".join(PARAM_NAMES) + " |", "|---" * 10 + "|",
             "| paper, Table 5 (= planted) | " + " | ".join(f"{v:g}" for v in b5["calibrated"]) + " |",
             f"| ours, {after['label']} | " + " | ".join(f"{after['fit']['params'][k]:.6g}" for k in PARAM_NAMES) + " |",
             "| ours − planted | " + " | ".join(
                 f"{after['fit']['params'][k] - table['planted'][k]:+.2g}" for k in PARAM_NAMES) + " |", ""]
    eq17 = np.asarray(paper["eq17"]["Minv"])
    return lines + [f"Eq. 17 (the paper's M⁻¹ of STE-GA5) differs from the M⁻¹ of its own Table 5 by up to "
                    f"{np.abs(eq17 - inverse([*b5['calibrated']])).max():.4f}; ours differs from the planted M⁻¹ by "
                    f"{np.abs(np.asarray(after['fit']['Minv']) - inverse(list(table['planted'].values()))).max():.1e}.", ""]


def write_report(run_dirs: list[str | Path], out_dir: str | Path) -> Path:
    """``out_dir/paper_report.md``: Table B-6 (before and after), Table B-4 (each strategy and method),
    the subsets' ranking, the recovered parameters against the planted ones, the paper's inconsistencies,
    and the flower plot. ``run_dirs``: flower sweep folders, one an experiment (``hil report omni --seeds
    N``: one a seed); over several, each row is ours' mean ± 95 % over them, the parameters and the plot
    the first one's."""
    if not run_dirs:
        raise ValueError("hil report omni takes flower sweep folders (one an experiment), got none")
    folders = [Path(d) for d in run_dirs]
    paper = paper_tables()
    done = [ours(f) for f in folders]
    tables = [t for t, _ in done]
    table, runs = done[0]
    out = Path(out_dir)
    many = len(folders) > 1
    where = (f"{len(folders)} flower sweeps (one an experiment, seeds differ: {folders[0].parent})" if many
             else str(folders[0]))
    lines = ["# Omni base calibration: the paper beside our runs", "", f"Paper: {paper['source']}", "",
             f"Ours: {where} — {table['n_validation']} validation runs each, training on the first "
             f"{table['train_reps']} repetitions; DE (differential evolution) for the paper's GA, LS (bounded "
             "least squares) for its Fmin. The emulated base's true kinematics are planted (the paper's Table 5 "
             "values); the reference's noise is read from the calibrated row of Table 6. The paper's numbers are "
             "targets, not results." + (" Over several experiments ours is the mean ± its 95 % interval (and "
                                        "the range), and the verdict comes from the interval." if many else ""), ""]
    b6 = paper["table_b6"]
    lines += ["## Table 6: validation metrics before and after calibration", ""]
    lines += comparison_table(_over_seeds([_table6_rows(t, b6) for t in tables]), ("Metric", "")) + [""]
    after = _after(table)
    if after is not None:
        lines += ["How much of the paper's own systematic error its calibrated parameters explain (our uncalibrated "
                  "error is that of the planted robot, its Table 5): with the reference's noise floor (the "
                  "calibrated row) removed from both, √(uncal² − cal²) ours / paper's = " + ", ".join(
                      f"{METRIC_NAMES[k][0]} {np.mean([_explained(_row(t, 'None')['validation'][k], _after(t)['validation'][k], b6, k) for t in tables]):.0%}"
                      for k in ("rms_dist", "rms_angle_deg")) + ". The paper's reductions need errors its own "
                  "calibration does not account for; we plant none to meet them.", ""]
    lines += ["## Table 4: strategies and methods", ""]
    lines += comparison_table(_over_seeds([_table4_rows(t, paper["table_b4"]) for t in tables]),
                              ("Ours", "Paper's", "Quantity")) + [""]
    lines += _ranking(paper, tables)
    if after is not None and table.get("planted"):
        lines += _parameters(paper, table, after, f" (the first experiment, {folders[0].name})" if many else "")
    lines += ["## Where the paper contradicts itself", ""] + [f"- {s}" for s in paper["inconsistencies"]] + [""]
    if runs is None:
        runs = calrep.read_runs(sweep_folder(folders[0]))[0]
    plot = _flower_plot(runs, table, out / "plots" / "omni_flower.png")
    lines += [f"![flower trajectories]({plot.relative_to(out).as_posix()})", ""]
    return write_markdown(out / "paper_report.md", lines)


def _row(table: dict, label: str) -> dict:
    return next(r for r in table["rows"] if r["label"] == label)
