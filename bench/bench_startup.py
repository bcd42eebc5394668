"""Start-up plus shut-down of a short run, as a whole command: ``hil run`` of the CAN slice for 50 ms.

    python bench/bench_startup.py [--repeats 7] [--baseline DIR] [--variants inproc,procs,groups,procs-exec] [--markdown]

Each row runs ``python -m hil.cli run scenarios/motor_speed_pid.yaml --set duration=50ms --out TMP -q`` (the
checks fail on 50 ms: exit 1 is expected, anything else is reported) in a fresh process, timed from outside:
wall seconds from start to exit, and the CPU seconds of the command and every process it waited for
(``RUSAGE_CHILDREN``: the runner, its watching parent, the node processes). Python's start-up, imports,
validation, the node processes, the run, the reports and every exit are in it: what CI pays a scenario.

Variants: ``inproc`` (one process), ``procs`` (a process a node: 4 node processes), ``groups`` (procs, the
motor and the bridge in one process, the speed filter and the PID in another), ``procs-exec`` (procs with
``HIL_NODE_START=exec``: fresh interpreters, as before node processes were forked), ``inproc-here`` and
``procs-here`` (``HIL_REPORT_PROCESS=off``: the report drawn in the run's own process, as before the report
process). ``--baseline DIR``: the same
commands run from another checkout (its ``.venv/bin/python``), interleaved A B A B, and the ratio taken run by
run (the machine is shared: pairing keeps the ratio meaningful when its speed drifts).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))

from _common import ROOT, console, load_line, machine, markdown, show, spread, table  # noqa: E402

GROUPS = ["--set", "rig.nodes.motor.process=plant", "--set", "rig.nodes.bridge.process=plant",
          "--set", "rig.nodes.speed.process=control", "--set", "rig.nodes.pid.process=control"]
VARIANTS = {
    "inproc": ([], {}),
    "procs": (["--layout", "procs"], {}),
    "groups": (["--layout", "procs", *GROUPS], {}),
    "procs-exec": (["--layout", "procs"], {"HIL_NODE_START": "exec"}),
    "inproc-here": ([], {"HIL_REPORT_PROCESS": "off"}),
    "procs-here": (["--layout", "procs"], {"HIL_REPORT_PROCESS": "off"}),
}


def once(root: Path, variant: str) -> tuple[float, float, int]:
    """Wall s, CPU s (all processes) and exit code of one whole command from checkout ``root``."""
    args, env = VARIANTS[variant]
    python = root / ".venv" / "bin" / "python"
    with tempfile.TemporaryDirectory(prefix="hil-startup-") as tmp:
        cmd = [str(python), "-m", "hil.cli", "run", str(root / "scenarios" / "motor_speed_pid.yaml"),
               "--set", "duration=50ms", "--out", os.path.join(tmp, "o"), "-q", *args]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=tmp, env=dict(os.environ, **env), capture_output=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 1:
        console.print(f"[red]{variant} in {root}: exit {proc.returncode}[/]\n{proc.stderr.decode()[-800:]}")
    return wall, cpu, proc.returncode


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--baseline", type=Path, help="another checkout (with its .venv) to compare against, paired")
    ap.add_argument("--variants", default="inproc,procs,groups", help=f"comma-separated, of {', '.join(VARIANTS)}")
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args()
    console.print(machine())
    trees = [("this tree", ROOT)] + ([("baseline", a.baseline.resolve())] if a.baseline else [])
    rows = []
    for variant in a.variants.split(","):
        got: dict[str, list[tuple[float, float, int]]] = {name: [] for name, _ in trees}
        for root in (r for _, r in trees):  # one warm-up each, not counted (page cache, first compile)
            once(root, variant)
        load0 = load_line()
        for _ in range(a.repeats):
            for name, root in trees:
                got[name].append(once(root, variant))
        for name, _ in trees:
            walls, cpus = [w for w, _, _ in got[name]], [c for _, c, _ in got[name]]
            ratio = "-"
            if name == "this tree" and a.baseline:
                ratios = [w / b for (w, _, _), (b, _, _) in zip(got["this tree"], got["baseline"])]
                ratio = spread(ratios, "{:.2f}") + "x"
            rows.append([variant, name, spread(walls, "{:.2f}"), spread(cpus, "{:.2f}"), ratio,
                         f"{load0}; {load_line()}"])
    t = table("hil run of the CAN slice for 50 ms, whole command (median [min-max] of repeats)",
              ["variant", "tree", "wall s", "CPU s (all processes)", "wall / baseline, run by run", "load"], rows)
    show(t)
    if a.markdown:
        print(markdown(t))


if __name__ == "__main__":
    main()
