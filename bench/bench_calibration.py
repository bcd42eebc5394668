"""The omni calibration end to end: the 36 flower trajectories x N repetitions as a sweep (target: 5
repetitions in under 10 minutes here), then ``hil calibrate``'s table from the recordings.

    python bench/bench_calibration.py [--seeds 5] [--workers 2] [--strategies STA,STB,STC,STD,STE]

Prints the sweep's wall time, runs per minute and mean time of one run, the time to read the recordings
and to fit each strategy, and the calibration's headline figures (validation RMS distance and angle
before and after STE with differential evolution, and their reductions) beside the paper's Table B-6.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from tempfile import TemporaryDirectory

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import ROOT, console, machine, markdown, show, table  # noqa: E402

from hil.systems.omni import calibration as cal  # noqa: E402
from hil.systems.omni import runs as report  # noqa: E402
from hil.scenario import load  # noqa: E402
from hil.sweep import run_sweep  # noqa: E402

SCENARIO = ROOT / "scenarios" / "omni_calibration" / "flower.yaml"
PAPER = {"rms_dist": (0.040, 0.013), "rms_angle_deg": (3.00, 0.86)}  # Table B-6, uncalibrated / STE-GA5


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5, help="repetitions per trajectory")
    ap.add_argument("--workers", type=int, default=2, help="sweep worker processes (1: in this process)")
    ap.add_argument("--strategies", default="STA,STB,STC,STD,STE")
    args = ap.parse_args()
    console.print(machine())
    console.print(f"command: python bench/bench_calibration.py --seeds {args.seeds} --workers {args.workers}")
    loaded = load(str(SCENARIO), overrides=[f"sweep.seeds={args.seeds}"])
    with TemporaryDirectory(prefix="bench-calibration-") as tmp:
        res = run_sweep(loaded, tmp, workers=args.workers, progress=False)
        points = res.ordered
        failed = sum(r.exit_code != 0 for r in points)
        run_s = [r.wall_s for r in points]
        show(t1 := table("flower sweep", ["runs", "failed", "wall (s)", "runs/min", "one run: mean (s)",
                                          "one point on its worker: mean (s)", "target"],
                         [[len(points), failed, f"{res.wall_s:.1f}", f"{60 * len(points) / res.wall_s:.0f}",
                           f"{statistics.mean(run_s):.3f}", f"{statistics.mean(r.task_s for r in points):.3f}",
                           f"< 600 s: {'met' if res.wall_s < 600 and not failed else 'NOT met'}"]]))
        t0 = time.perf_counter()
        runs, minv, planted = report.read_runs(tmp)
        read_s = time.perf_counter() - t0
        rows, tables = [], {}
        for st in args.strategies.split(","):
            t0 = time.perf_counter()
            tables[st] = cal.calibrate(runs, minv, strategies=[st], planted=planted)
            fits = [r for r in tables[st].rows if r.fit is not None]
            rows.append([st, len(fits), f"{time.perf_counter() - t0:.1f}",
                         " ".join(f"{r.label}:{r.fit.nit}" for r in fits)])
        show(t2 := table("calibration", ["strategy", "fits", "wall (s)", "DE generations / LS evaluations"],
                         [["read recordings", len(runs), f"{read_s:.1f}", ""]] + rows))
    base = tables[next(iter(tables))].rows[0].validation
    ste = next((r for r in tables.get("STE", cal.Table(minv, [], 0, 0)).rows if r.label.startswith("STE-DE")
                and r.reps > 1), None)
    lines = []
    for key, unit in (("rms_dist", "m"), ("rms_angle_deg", "°")):
        ours = ste.validation[key] if ste else float("nan")
        red = (base[key] - ours) / base[key]
        p0, p1 = PAPER[key]
        lines.append([key, f"{base[key]:.4f} {unit}", f"{ours:.4f} {unit}", f"{100 * red:.1f}%",
                      f"{p0} -> {p1} ({100 * (p0 - p1) / p0:.1f}%)"])
    show(t3 := table(f"validation ({tables[next(iter(tables))].n_validation} held-out runs), STE-DE vs uncalibrated",
                     ["metric", "uncalibrated", "calibrated", "reduction", "paper (Table B-6)"], lines))
    for t in (t1, t2, t3):
        console.print(markdown(t))


if __name__ == "__main__":
    main()
