"""``hil run --seeds N`` against N separate ``hil run --seed K`` commands, and 2 workers against 1.

    python bench/bench_seeds.py [--seeds 50] [--scenario scenarios/motor_speed_pid.yaml]

Every row is the real command line (``python -m hil.cli run ...`` in a subprocess, wall time from start to
exit, output folders in a temporary directory), in one sitting so that the ratios compare:

- N separate runs: ``hil run SCENARIO --seed K -q`` for K = 1..N, one after another (what a user without
  ``--seeds`` does: each pays the interpreter, the imports and the watching fork);
- ``hil run SCENARIO --seeds N --workers 1``: the same runs in one process (the overhead target: <= 10 %
  over the separate runs' time);
- ``hil run SCENARIO --seeds N --workers 2``: on a local Dask cluster of two worker processes (target:
  >= 1.7x faster than one worker; it includes the cluster's start-up).

The machine is shared: the load average is printed beside each row, and a control row runs the same
CPU-bound loop in one process and in two at once: the speed-up two workers can have at that moment.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path
from tempfile import TemporaryDirectory

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import ROOT, console, load_line, machine, markdown, show, table  # noqa: E402


def hil(*args: str) -> float:
    """Wall seconds of one ``hil`` command (it must end with 0: every seed passing)."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "hil.cli", *args], cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"hil {' '.join(args)} exited {proc.returncode}:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return wall


_SPIN = "import time\nt = time.perf_counter()\nx = 0\nfor i in range(20_000_000): x += i\nprint(time.perf_counter() - t)"


def cores_now() -> float:
    """How much faster two CPU-bound processes finish than one after the other (2.0 on two free cores)."""
    one = float(subprocess.run([sys.executable, "-c", _SPIN], capture_output=True, text=True).stdout)
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-c", _SPIN], stdout=subprocess.DEVNULL) for _ in range(2)]
    for p in procs:
        p.wait()
    return 2 * one / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--scenario", default="scenarios/motor_speed_pid.yaml")
    args = ap.parse_args()
    n, scn = args.seeds, args.scenario
    console.print(machine())
    rows = []
    with TemporaryDirectory() as tmp:
        separate_load = load_line()
        separate = sum(hil("run", scn, "--seed", str(k), "--out", f"{tmp}/one-{k}", "-q") for k in range(1, n + 1))
        rows.append([f"{n} x hil run --seed K", f"{separate:.1f}", "1.00x", "-", separate_load])
        results = {}
        for workers in (1, 2):
            before = load_line()
            wall = hil("run", scn, "--seeds", str(n), "--workers", str(workers), "--out", f"{tmp}/w{workers}", "-q")
            results[workers] = wall
            rows.append([f"hil run --seeds {n} --workers {workers}", f"{wall:.1f}", f"{wall / separate:.2f}x",
                         f"{results[1] / wall:.2f}x", before])
        rows.append(["control: a CPU-bound loop, 2 processes vs 1", "-", "-", f"{cores_now():.2f}x", load_line()])
    t = table(f"{n} seeds of {Path(scn).name}",
              ["how", "wall s", "vs separate runs", "speed-up vs 1 worker", "load before"], rows)
    show(t)
    overhead = results[1] / separate - 1
    console.print(f"--seeds on 1 worker: {overhead:+.1%} over {n} separate runs (target <= +10 %); "
                  f"2 workers {results[1] / results[2]:.2f}x faster than 1 (target >= 1.7x)")
    console.print(markdown(t))


if __name__ == "__main__":
    main()
