"""The orthogonal-wheel odometer paper beside our runs: Lu et al. 2021, Tables 1-4 (the digest's A-1 to A-4)
and the headline numbers of sections 3.3 and 3.4, against the runs of ``scenarios/odometry/`` (``hil report
odometry``; the shared mechanism is :mod:`hil.report.paper`).

The paper's values come from ``data/odometry_lu2021.json`` (verbatim, with the source and the cells the
paper contradicts itself in); ours are computed from each run's recording. A run is recognised by its
scenario's name (``odometry_<experiment>``); the instants compared (the end of each 5 m leg, each 180 deg
stop, each corner of the square) are where its timeline stops the chassis, plus ``SETTLE`` for the last
counts to arrive. Ground truth for the tables is the plant's own pose on the deck (``deck/x_rel``...),
what the paper's theoretical values stand for; the S-curve and the floating deck compare against the
emulated VIVE trackers, as the paper does. Plots: each run's trajectory (VIVE, the four-wheel odometer,
the gyro baseline, the EKF where it runs) and the error curves of the S-curve and the floating deck.

Several runs of one experiment (``hil report odometry --seeds N``: seeds 1..N, and for the floating deck
each of them on the wave seeds of :data:`SEED_PARAMS`) give ours as the mean ± 95 % interval and the range;
the floating deck's max error also as its distribution over wave and run seeds. The rows whose paper value
an input of ours was set from (the error budget, A5) say so: they match by construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hil.record.reader import RecordingSignals
from hil.checks.stats import distribution
from hil.report.paper import Row, comparison_table, merge_rows, paper_data, read_scenario, write_markdown

#: The folder ``hil report odometry`` runs when it is given no run folder.
SCENARIOS = "scenarios/odometry"
EXPERIMENTS = ("straight_x", "straight_y", "rotate", "square", "s_curve", "floating_deck")
#: After the chassis stops: the last counts are in the pose 11 ms later; before the next motion (0.2 s on).
SETTLE_S = 0.15
#: The estimators a run may hold, and how the report names them.
ESTIMATORS = {"odometer": "four-wheel odometer", "gyro_odometer": "gyro + two-wheel baseline", "ekf": "EKF (odometer + gyro)"}
#: The deck's wave (its FMU's own seed) in the floating-deck scenario.
WAVE_SEED = "rig.nodes.deck.params.parameters.wave_seed"
#: Scenario -> the parameter values ``hil report odometry --seeds N`` runs each seed at: the deck's motion is
#: as random as the encoders' noise, so the floating deck runs on five waves.
SEED_PARAMS = {"floating_deck": [{WAVE_SEED: w} for w in range(1, 6)]}
#: Where a paper row is what an input of ours was set from (the digest's error budget, A5).
FROM_INPUT = "input: the error budget (A5) was set from this row, so it matches by construction"


def paper_tables() -> dict:
    """The paper's tables with source and inconsistencies (the shipped JSON)."""
    return paper_data("odometry_lu2021", __package__)


@dataclass
class OdometryRun:
    experiment: str
    path: Path
    store: RecordingSignals = field(repr=False)
    timeline: list[dict] = field(repr=False)
    seed: int | None = None  # the run's seed
    wave: int | None = None  # the deck's wave seed, where the deck waves

    def at(self, ref: str, t_s: float) -> float:
        """The signal's newest sample at or before ``t_s`` (zero-order hold)."""
        t, v = self.store.series(ref if "." in ref.rpartition("/")[2] else ref + ".value")
        i = int(np.searchsorted(t, round(t_s * 1e9), side="right")) - 1
        if i < 0:
            raise ValueError(f"{self.path}: {ref} has no sample before t = {t_s} s")
        return float(v[i])

    def last(self, ref: str) -> float:
        return float(self.store.series(ref + ".value")[1][-1])

    def has(self, ref: str) -> bool:
        try:
            self.store.series(ref + ".value")
            return True
        except KeyError:
            return False

    def stops(self, signal: str) -> list[tuple[float, float]]:
        """(start, stop) of every motion of ``signal``: set or ramped away from 0, then back to 0."""
        out, start = [], None
        for ev in self.timeline:
            for key in ("set", "ramp"):
                if signal in ev.get(key, {}):
                    t = _seconds(ev["at"]) + (_seconds(ev.get("over", 0)) if key == "ramp" else 0.0)
                    if ev[key][signal] != 0 and start is None:
                        start = _seconds(ev["at"])
                    elif ev[key][signal] == 0 and start is not None:
                        out.append((start, t))
                        start = None
        return out


def _seconds(v) -> float:
    from hil.time.duration import to_ns

    return to_ns(v) / 1e9


def read_run(run_dir: str | Path) -> OdometryRun:
    """One run folder of a ``scenarios/odometry`` scenario; ValueError names what is missing."""
    path = Path(run_dir)
    doc, rec = read_scenario(path), path / "recording.mcap"
    name = str(doc.get("name", ""))
    experiment = name.removeprefix("odometry_")
    if experiment not in EXPERIMENTS:
        raise ValueError(f"{path}: scenario {name!r} is none of the odometry experiments "
                         f"({', '.join('odometry_' + e for e in EXPERIMENTS)})")
    deck = next((n for n in doc.get("rig", {}).get("nodes", []) if n.get("name") == "deck"), {})
    wave = deck.get("params", {}).get("parameters", {}).get("wave_seed")
    return OdometryRun(experiment, path, RecordingSignals.from_file(str(rec)), list(doc.get("timeline") or []),
                       seed=doc.get("seed"), wave=wave)


# -- the tables ----------------------------------------------------------------------------------------


def straight_rows(run: OdometryRun, table: dict, axis: str) -> list[Row]:
    """Each 5 m leg: the distance the odometer read and its error against the distance rolled (cm)."""
    rows = []
    legs = run.stops("v_forward" if axis == "x" else "v_left")
    for k, ((a, b), paper) in enumerate(zip(legs, table["rows"]), start=1):
        end = b + SETTLE_S
        odo = abs(run.at(f"odometer/{axis}", end) - run.at(f"odometer/{axis}", a)) * 100
        truth = abs(run.at(f"deck/{axis}_rel", end) - run.at(f"deck/{axis}_rel", a)) * 100
        rows.append(Row(f"leg {k}: distance read", paper["actual"], odo, "cm", f"rolled {truth:.2f} cm", diff="abs",
                        digits=".2f"))
        worst = paper["error"] == max(r["error"] for r in table["rows"])  # A5: eps from the worst leg
        rows.append(Row(f"leg {k}: error", paper["error"], odo - truth, "cm", FROM_INPUT if worst else "",
                        diff="abs", digits=".3f"))
    return rows


def rotate_rows(run: OdometryRun, table: dict) -> list[Row]:
    rows = []
    for (a, b), paper in zip(run.stops("yaw_rate"), table["rows"]):
        end = b + SETTLE_S
        odo = math.degrees(run.at("odometer/psi", end))
        truth = math.degrees(run.at("deck/psi_rel", end))
        th = paper["theoretical"]
        rows.append(Row(f"{th:g} deg: angle read", paper["actual"], odo, "deg", f"turned {truth:.3f} deg",
                        diff="abs", digits=".2f"))
        last = th == table["rows"][-1]["theoretical"]  # A5: L from the 720 deg row's scale
        rows.append(Row(f"{th:g} deg: error", paper["error"], odo - truth, "deg", FROM_INPUT if last else "",
                        diff="abs", digits=".3f"))
    return rows


def square_rows(run: OdometryRun, table: dict) -> list[Row]:
    rows = []
    corners = [b + SETTLE_S for _, b in run.stops("yaw_rate")]
    start = float(run.store.series("odometer/x.value")[0][0]) / 1e9  # P0: the odometer's first pose
    for when, paper in zip([start] + corners, table["rows"]):
        x, y = run.at("odometer/x", when), run.at("odometer/y", when)
        th = math.degrees(run.at("odometer/psi", when))
        tx, ty = run.at("deck/x_rel", when), run.at("deck/y_rel", when)
        tth = math.degrees(run.at("deck/psi_rel", when))
        p = paper["point"]
        rows += [Row((p, "x"), paper["x"], x, "m", diff="abs", digits=".3f"),
                 Row((p, "y"), paper["y"], y, "m", diff="abs", digits=".3f"),
                 Row((p, "θ"), paper["theta"], th, "deg", diff="abs", digits=".2f"),
                 Row((p, "Δd"), paper["dd"], math.hypot(x - tx, y - ty), "m", "against the chassis's true pose",
                     diff="abs", digits=".4f"),
                 Row((p, "Δθ"), paper["dtheta"], th - tth, "deg", diff="abs", digits=".3f")]
    return rows


def headline_rows(run: OdometryRun, table: dict) -> list[Row]:
    """Max error (and RMSE on the deck) of each estimator against VIVE, in cm."""
    rows = [Row("four-wheel odometer: max error", table["max_error_cm"], 100 * run.last("error/max"), "cm",
                f"paper ± {table['uncertainty_cm']} cm", diff="abs", digits=".2f")]
    if "rmse_cm" in table:
        rows.append(Row("four-wheel odometer: RMSE", table["rmse_cm"], 100 * run.last("error/rms"), "cm",
                        digits=".2f"))
    for node, label in (("gyro_error", "gyro + two-wheel baseline"), ("ekf_error", "EKF (odometer + gyro)")):
        if run.has(f"{node}/max"):
            note = f"paper: {table['gyro']}" if node == "gyro_error" else "not in the paper"
            rows.append(Row(f"{label}: max error", None, 100 * run.last(f"{node}/max"), "cm", note, diff="none",
                            digits=".2f"))
            rows.append(Row(f"{label}: RMSE", None, 100 * run.last(f"{node}/rms"), "cm", diff="none", digits=".2f"))
    return rows


# -- plots ---------------------------------------------------------------------------------------------


def _figure(size=(6.4, 5.0)):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=100)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def trajectory_plot(run: OdometryRun, path: Path) -> Path:
    """x-y of the ground truth (VIVE), the odometer, the gyro baseline and the EKF, in the odometer's frame."""
    from hil.report.plots import save_figure

    fig, ax = _figure()
    ax.plot(run.store.series("vive/x.value")[1], run.store.series("vive/y.value")[1], color="k", lw=2.2,
            alpha=0.5, label="ground truth (VIVE)")
    for node, label in ESTIMATORS.items():
        if run.has(f"{node}/x"):
            ax.plot(run.store.series(f"{node}/x.value")[1], run.store.series(f"{node}/y.value")[1], lw=1.0,
                    label=label)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{run.experiment}: trajectories")
    return save_figure(fig, ax, path)


def error_plot(run: OdometryRun, path: Path) -> Path:
    """Distance to VIVE over time per estimator (the paper's Figs. 30b and 34), and the deck's tilt."""
    from hil.report.plots import save_figure

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    deck = run.has("deck/deck_roll")  # the paper's Fig. 34: the deck's "floating degree" under the error
    fig = Figure(figsize=(8, 5.0 if deck else 3.6), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 1, sharex=True, height_ratios=[3, 1]) if deck else [fig.add_subplot()]
    ax = axes[0]
    for node, label in (("error", "four-wheel odometer"), ("gyro_error", "gyro baseline"), ("ekf_error", "EKF")):
        if run.has(f"{node}/distance"):
            t, d = run.store.series(f"{node}/distance.value")
            ax.plot(t / 1e9, 100 * d, lw=1.0, label=label)
    ax.set_yscale("log")
    ax.set_ylabel("distance to VIVE [cm]")
    axes[-1].set_xlabel("time [s]")
    if deck:
        tilt = axes[1]
        for sig, style in (("deck_roll", "-"), ("deck_pitch", "--")):
            t, a = run.store.series(f"deck/{sig}.value")
            tilt.plot(t / 1e9, np.degrees(a), color="0.4", lw=0.7, ls=style, label=sig)
        tilt.set_ylabel("tilt [deg]")
        tilt.grid(True, alpha=0.3)
        tilt.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    ax.set_title(f"{run.experiment}: error against VIVE")
    return save_figure(fig, ax, path)


# -- the report ----------------------------------------------------------------------------------------


def deck_distribution(runs: list[OdometryRun]) -> str:
    """The floating deck's max error over its runs (wave and run seeds) against the paper's 2.43 cm."""
    values = [100 * r.last("error/max") for r in runs]
    d = distribution(values)
    waves = sorted({r.wave for r in runs if r.wave is not None})
    seeds = sorted({r.seed for r in runs if r.seed is not None})
    above = sum(v > 2.43 for v in values)
    worst = runs[d.worst_index]
    return (f"Max error over {d.n} runs ({len(waves)} wave seeds {_span(waves)} × {len(seeds)} run seeds "
            f"{_span(seeds)}): mean {d.mean:.2f} cm, p5 {d.p5:.2f}, median {d.p50:.2f}, p95 {d.p95:.2f}, range "
            f"{d.min:.2f}–{d.max:.2f} cm; {above} of {d.n} above the paper's 2.43 cm; worst: wave seed "
            f"{worst.wave}, run seed {worst.seed} ({d.worst:.2f} cm).")


def _span(v: list[int]) -> str:
    return f"{v[0]}–{v[-1]}" if len(v) > 1 and v == list(range(v[0], v[-1] + 1)) else ", ".join(map(str, v))


def write_report(run_dirs: list[str | Path], out_dir: str | Path) -> Path:
    """``out_dir/paper_report.md`` (+ ``plots/odometry_<experiment>_*.png``): each table of the paper beside
    ours (over every run of the experiment given: seeds), the headline numbers, the paper's
    inconsistencies. Returns its path."""
    paper = paper_tables()
    runs: dict[str, list[OdometryRun]] = {}
    for d in run_dirs:
        r = read_run(d)
        runs.setdefault(r.experiment, []).append(r)
    out = Path(out_dir)
    tables = paper["tables"]
    lines = ["# Orthogonal-wheel odometer: the paper beside our runs", "", f"Paper: {paper['source']}", "",
             "Ours: " + ", ".join(f"{e} = `{rs[0].path}`" if len(rs) == 1 else f"{e} = {len(rs)} runs in "
                                  f"`{rs[0].path.parent}`" for e, rs in runs.items()), "",
             "Paper values are the targets put beside ours, never results. Our errors are those of the error "
             "budget the digest derives from Tables 1-3 (A5: wheel radii 0.20 % / 0.22 % large, L 0.05 % short), "
             "injected into the emulated encoders and the plant, and of the VIVE trackers' view of a tilting deck. "
             "Over several runs (seeds), ours is the mean ± its 95 % Student-t interval and the range; ‘within’ "
             "means the paper's value lies in that interval, ‘above’/‘below’ that the whole interval does.", ""]
    sections = {
        "straight_x": ("5 m along X", lambda r: straight_rows(r, tables["straight_x"], "x")),
        "straight_y": ("5 m along Y", lambda r: straight_rows(r, tables["straight_y"], "y")),
        "rotate": ("Rotation about Z", lambda r: rotate_rows(r, tables["rotate"])),
        "square": ("The 1.8 m square", lambda r: square_rows(r, tables["square"])),
        "s_curve": ("Random S-curve on fixed ground", lambda r: headline_rows(r, tables["s_curve"])),
        "floating_deck": ("Simulated floating deck", lambda r: headline_rows(r, tables["floating_deck"])),
    }
    for exp, (title, rows_of) in sections.items():
        lines += [f"## {title}: {tables[exp]['table']}", ""]
        seeds = runs.get(exp)
        if not seeds:
            lines += ["(not run)", ""]
            continue
        run = seeds[0]
        first = ("Point", "Quantity") if exp == "square" else "Quantity"
        rows = rows_of(run) if len(seeds) == 1 else merge_rows([rows_of(r) for r in seeds])
        lines += comparison_table(rows, first=first) + [""]
        if exp == "floating_deck":
            lines += [deck_distribution(seeds), ""]
        if "text" in tables[exp]:
            lines += [f"The paper: “{tables[exp]['text']}”.", ""]
        plots = [trajectory_plot(run, out / "plots" / f"odometry_{exp}_trajectory.png")]
        if exp in ("s_curve", "floating_deck"):
            plots.append(error_plot(run, out / "plots" / f"odometry_{exp}_error.png"))
        lines += [f"![{p.stem}](plots/{p.name}) (the first run)" if len(seeds) > 1 else f"![{p.stem}](plots/{p.name})"
                  for p in plots] + [""]
    lines += ["## Where the paper contradicts itself", ""]
    lines += [f"- **{f['where']}, {f['cell']}**: {f['reason']}" for f in paper["inconsistent"]]
    return write_markdown(out / "paper_report.md", lines)
