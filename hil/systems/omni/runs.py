"""The omni base's calibration from recorded runs (``hil calibrate``): run folders -> the calibration's
:class:`hil.systems.omni.calibration.Run` series, and its table as Markdown and JSON.

A run is recognised by its resolved ``scenario.yaml``: the ``omni.odometry`` node (its E(k) ``wheels``
and O(k) ``pose``, and the kinematics it ran with, the uncalibrated ones), the ``omni.flower`` planner
(the trajectory's name), the ``ground_truth.pose`` node (GT(p)) and, when there is one, the ``omni_base``
plant's planted parameters (:func:`planted`). A sweep's folder gives each point's repetition (``points.jsonl``).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import msgspec
import numpy as np
import yaml

from hil.systems.omni import calibration as cal
from hil.systems.omni.kinematics import FLOWER, PARAM_NAMES, OmniOdometry, STRATEGIES
from hil.record.reader import read_samples
from hil.scenario.loader import parse_wire


class RunFormatError(ValueError):
    """A folder that is not a recorded omni calibration run (says which and why)."""


def _node(doc: dict, kind: str, where: Path) -> dict:
    nodes = [n for n in doc.get("rig", {}).get("nodes", []) if n.get("type") == kind]
    if len(nodes) != 1:
        raise RunFormatError(f"{where}: expected one {kind!r} node in scenario.yaml, found {len(nodes)}")
    return nodes[0]


def planted(doc: dict) -> np.ndarray | None:
    """The planted ("true") kinematics of a resolved scenario as (R, r, δ°), defaults where not set: the
    ``parameters`` of the plant the ``omni.flower`` planner drives (whatever its node type: the omni_base
    FMU, a model of the user's, real hardware, which has none). None without a planner."""
    planner = {n["name"] for n in doc.get("rig", {}).get("nodes", []) if n.get("type") == "omni.flower"}
    driven = set()
    for wire in doc.get("wiring", []):
        link = parse_wire(wire) if isinstance(wire, str) else parse_wire(f"{wire.get('from')} -> {wire.get('to')}")
        if link.source.partition("/")[0] in planner:
            driven.add(link.to.partition("/")[0])
    base = [n for n in doc.get("rig", {}).get("nodes", []) if n.get("name") in driven]
    if not base:
        return None
    given = base[0].get("params", {}).get("parameters", {}) or {}
    from hil.systems.omni.kinematics import NOMINAL

    p = list(NOMINAL)
    for i, w in enumerate("abc"):
        p[i] = float(given.get(f"L_{w}", p[i]))
        p[3 + i] = float(given.get(f"r_{w}", p[3 + i]))
        if f"delta_{w}" in given:
            p[6 + i] = math.degrees(float(given[f"delta_{w}"]))
    return np.array(p)


def read_run(run_dir: str | Path, replicate: int = 0, seed: int = 0) -> tuple[cal.Run, dict]:
    """One run folder -> (its Run, its resolved scenario)."""
    run_dir = Path(run_dir)
    try:
        text = (run_dir / "scenario.yaml").read_text(encoding="utf-8")
    except OSError as exc:
        raise RunFormatError(f"{run_dir}: no scenario.yaml ({exc.strerror})") from None
    # libyaml's loader: a calibration reads hundreds of these (ruamel's pure-Python one is 10x slower)
    doc = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    odom, planner, truth = (_node(doc, k, run_dir) for k in ("omni.odometry", "omni.flower", "ground_truth.pose"))
    trajectory = planner.get("params", {}).get("trajectory")
    if trajectory not in FLOWER:
        raise RunFormatError(f"{run_dir}: the planner's trajectory {trajectory!r} is not a Table A1 name")
    want = {f"{odom['name']}/pose", f"{odom['name']}/wheels", f"{truth['name']}/pose"}
    rec = run_dir / "recording.mcap"
    if not rec.exists():
        raise RunFormatError(f"{run_dir}: no recording.mcap")
    samples = read_samples(str(rec), keep=want.__contains__)
    missing = sorted(want - set(samples))
    if missing:
        raise RunFormatError(f"{run_dir}: the recording has no {', '.join(missing)} (outputs.record must keep them)")
    dec = msgspec.json.decode
    poses = samples[f"{odom['name']}/pose"]
    wheels = samples[f"{odom['name']}/wheels"]
    gts = samples[f"{truth['name']}/pose"]
    t_first = poses[0][0]
    t_w = np.array([t for t, _, _ in wheels], dtype=np.int64)
    t_odo = np.concatenate([[t_first], t_w])
    w = np.array([dec(d)["values"] for _, _, d in wheels], dtype=float).reshape(-1, 3)
    increments = w * (np.diff(t_odo) / 1e9)[:, None]
    pose_by_t = {t: dec(d) for t, _, d in poses}
    odometry = np.array([[pose_by_t[t]["x"], pose_by_t[t]["y"], pose_by_t[t]["psi"]] for t in t_odo])
    g = [dec(d) for _, _, d in gts]
    run = cal.Run(trajectory=trajectory, replicate=replicate, seed=seed, t_odo=t_odo, increments=increments,
                  t_gt=np.array([t for t, _, _ in gts], dtype=np.int64),
                  gt=np.array([[s["x"], s["y"], s["psi"]] for s in g]), start=odometry[0].copy(),
                  odometry=odometry, source=str(run_dir))
    return run, doc


def read_runs(folder: str | Path) -> tuple[list[cal.Run], np.ndarray, np.ndarray | None]:
    """Every run of a sweep folder (or one run folder, or a folder of run folders) -> (runs, the M⁻¹ the
    odometry ran with, the planted parameters). Every run must share both."""
    folder = Path(folder)
    entries: list[tuple[Path, int, int]] = []
    if (folder / "points.jsonl").exists():
        for line in (folder / "points.jsonl").read_text(encoding="utf-8").splitlines():
            try:
                item = json.loads(line)
            except ValueError:
                continue  # a torn last line of an interrupted sweep
            if item.get("exit_code") in (0, 1) and item.get("run_dir"):
                d = Path(item["run_dir"])
                if not d.is_absolute() or not d.exists():
                    d = folder / "points" / Path(item["run_dir"]).name
                entries.append((d, item["point"]["replicate"], item["point"]["seed"]))
    elif (folder / "recording.mcap").exists():
        entries.append((folder, 0, 0))
    else:
        entries += [(d, i, 0) for i, d in enumerate(sorted(p for p in folder.iterdir() if (p / "recording.mcap").exists()))]
    if not entries:
        raise RunFormatError(f"{folder}: no recorded runs (a sweep folder, a run folder or a folder of run folders)")
    runs, minv, plant = [], None, None
    for d, rep, seed in sorted(entries, key=lambda e: str(e[0])):
        run, doc = read_run(d, rep, seed)
        odom = _node(doc, "omni.odometry", d)
        m = msgspec.convert(odom.get("params", {}), OmniOdometry.Params).inverse_matrix()
        p = planted(doc)
        if minv is None:
            minv, plant = m, p
        elif not np.allclose(m, minv, rtol=0, atol=1e-15):
            raise RunFormatError(f"{d}: its odometry ran with other kinematics than the first run's")
        runs.append(run)
    return runs, minv, plant


# --- the table ------------------------------------------------------------------------------------------

PAPER_METHOD = {"de": "GA", "ls": "Fmin"}


def _matrix(m: np.ndarray) -> str:
    return "[" + "; ".join(" ".join(f"{v:.4f}" for v in row) for row in m) + "]"


def table_markdown(table: cal.Table) -> list[str]:
    """Table B-4 (training CF, validation CF, improvement) and B-6 (validation metrics) for our runs."""
    lines = [f"Validation: {table.n_validation} held-out runs; training: the first {table.train_reps} "
             "repetitions of each trajectory of the strategy. DE stands in for the paper's GA, LS "
             "(bounded least squares) for its Fmin.", "",
             "| Trajectories | Strategy-Method | M⁻¹ (row-wise) | CF_CAL | CF_VAL | Improvement |",
             "|---|---|---|---|---|---|"]
    for r in table.rows:
        trajs = "all" if r.fit is None else ("all 36" if r.strategy == "STE" else ",".join(r.trajectories)
                                             if len(r.trajectories) <= 6 else r.strategy)
        m = table.nominal_Minv if r.fit is None else r.fit.Minv
        cal_cf = "–" if r.fit is None else f"{r.fit.cf_cal:.4f}"
        imp = "–" if r.fit is None else f"{100 * table.improvement(r):.2f}%"
        lines.append(f"| {trajs} | {r.label} | {_matrix(m)} | {cal_cf} | {r.validation['cf']:.4f} | {imp} |")
    lines += ["", "| Strategy-Method | RMS dist (m) | RMS angle (°) | Max dist (m) | Max angle (°) | Final dist (m) | "
              "Final angle (°) | CF_VAL |", "|---|---|---|---|---|---|---|---|"]
    for r in table.rows:
        v = r.validation
        lines.append(f"| {r.label} | {v['rms_dist']:.4f} | {v['rms_angle_deg']:.2f} | {v['max_dist']:.4f} | "
                     f"{v['max_angle_deg']:.2f} | {v['final_dist']:.4f} | {v['final_angle_deg']:.2f} | {v['cf']:.4f} |")
    fitted = [r for r in table.rows if r.fit is not None]
    if fitted:
        best = min(fitted, key=lambda r: r.validation["cf"])
        p = best.fit.params
        lines += ["", f"Best validation: {best.label}. To run the odometry with it: `--set "
                  f"'rig.nodes.odom.params.R=[{p[0]:.6f}, {p[1]:.6f}, {p[2]:.6f}]' --set "
                  f"'rig.nodes.odom.params.r=[{p[3]:.6f}, {p[4]:.6f}, {p[5]:.6f}]' --set "
                  f"'rig.nodes.odom.params.delta_deg=[{p[6]:.4f}, {p[7]:.4f}, {p[8]:.4f}]'`"]
    if table.planted is not None:
        lines += ["", "Recovered parameters against the planted ones (R, r in mm, δ in degrees; error = fit − planted):",
                  "", "| | " + " | ".join(PARAM_NAMES) + " |", "|---" * 10 + "|",
                  "| planted | " + " | ".join(_param(i, v) for i, v in enumerate(table.planted)) + " |"]
        for r in table.rows:
            if r.fit is not None:
                lines.append(f"| {r.label} error | " + " | ".join(
                    _param(i, v - table.planted[i], signed=True) for i, v in enumerate(r.fit.params)) + " |")
    return lines


def _param(i: int, v: float, signed: bool = False) -> str:
    s = f"{v * 1000:+.2f}" if i < 6 and signed else f"{v * 1000:.2f}" if i < 6 else f"{v:+.3f}" if signed else f"{v:.3f}"
    return s


def observability_markdown(runs: list[cal.Run], at: np.ndarray) -> list[str]:
    """Which parameters each strategy's data can observe, at ``at`` (the planted parameters)."""
    lines = ["| Strategy | rank of ∂(final poses)/∂p | smallest / largest singular value | "
             "share of R_a, R_b, R_c in the weak directions |", "|---|---|---|---|"]
    for st, trajs in STRATEGIES.items():
        chosen = [r for r in runs if r.trajectory in trajs]
        if not chosen:
            continue
        o = cal.observability(chosen, at)
        sv = o["singular_values"]
        weak = sum(o["unobservable_share"][k] for k in ("R_a", "R_b", "R_c"))
        total = sum(o["unobservable_share"].values()) or 1.0
        lines.append(f"| {st} | {o['rank']} of 9 | {sv[-1] / sv[0]:.1e} | "
                     + (f"{100 * weak / total:.1f}%" if o["rank"] < 9 else "– (none weak)") + " |")
    return lines


def write(table: cal.Table, runs: list[cal.Run], out_dir: str | Path) -> tuple[Path, Path]:
    """``calibration.md`` and ``calibration.json`` in ``out_dir``."""
    out = Path(out_dir)
    os.makedirs(out, exist_ok=True)
    lines = ["# Omni base calibration (Palacín et al. 2022, flower-shaped trajectories)", ""]
    lines += table_markdown(table)
    at = table.planted if table.planted is not None else None
    if at is not None:
        lines += ["", "## What each training set observes", "",
                  "Straight moves (STA, STC) leave R_a, R_b, R_c unobservable: their wheel speeds are orthogonal "
                  "to (1, 1, 1), and the distances only enter through the response to equal wheel speeds.", ""]
        lines += observability_markdown(runs, at)
    md = out / "calibration.md"
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    js = out / "calibration.json"
    js.write_text(json.dumps(table.to_json(), indent=1) + "\n", encoding="utf-8")
    return md, js
