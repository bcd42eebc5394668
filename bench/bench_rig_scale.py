"""Validation, start-up, shut-down and memory of an N-node rig (the ring of ``bench_ring.py``), N = 4 ... 256.

    python bench/bench_rig_scale.py [--nodes 4,64,256] [--layouts inproc,groups] [--markdown]

Every figure is taken in a fresh Python process (``python -c``, so that memory is that run's alone), one per
(N, layout), with the ring of ``bench_ring.scenario`` (10 ms simulated, no recording) written as YAML into a
temporary folder beside a copy of ``ring_nodes.py``:

- **hil validate s**: ``hil validate ring.yaml`` as a whole command (Python start-up and imports included),
  and **validate() s**: ``hil.scenario.loader.load`` of the file in the measuring process (the part that
  grows with N);
- **start-up s**: from ``hil.runner.run.run`` called to the engine's first step (planning, node processes
  spawned and joined, nodes built and started); **shut-down s**: from the last step to ``run`` returned
  (nodes stopped, processes joined); both from ``LoopTimer``'s first entry and last exit;
- **RSS MB**: the measuring process's peak resident set (``ru_maxrss``) and, across processes, the largest
  node process's (``RUSAGE_CHILDREN``'s ``ru_maxrss``: the peak of the largest child); **per node KB**: in one
  process, (peak RSS at N - peak RSS at the smallest N) / (N - smallest N), i.e. what a node adds.

Layouts: ``inproc`` (one process), ``groups`` (``procs`` with the ring's halves in two process groups).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))

from _common import console, load_line, machine, markdown, show, table  # noqa: E402

#: Run in a fresh interpreter: argv = folder, layout. Prints one JSON line.
CHILD = r"""
import json, os, resource, sys, time, uuid, shutil, tempfile
sys.path.insert(0, sys.argv[3])
from _common import LoopTimer
from hil.scenario.loader import load
from hil.runner.run import run
folder, layout = sys.argv[1], sys.argv[2]
t0 = time.perf_counter()
loaded = load(os.path.join(folder, "ring.yaml"))
t1 = time.perf_counter()
run_id = f"scale-{uuid.uuid4().hex[:8]}"
try:
    with LoopTimer() as lt:
        t2 = time.perf_counter()
        r = run(loaded, layout="procs" if layout == "groups" else "inproc", out_dir=None, reports=False, run_id=run_id)
        t3 = time.perf_counter()
finally:
    shutil.rmtree(os.path.join(tempfile.gettempdir(), f"hil-{run_id}"), ignore_errors=True)
if r.error or r.exit_code:
    raise SystemExit(f"run failed ({r.exit_code}): {r.error}")
print(json.dumps({"validate": t1 - t0, "startup": lt.first - t2, "shutdown": t3 - lt.last, "loop": lt.seconds,
                  "whole": t3 - t2, "rss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                  "child_rss_kb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss}))
"""


def write_rig(folder: str, size: int, groups: bool) -> None:
    import yaml

    import bench_ring

    shutil.copy(BENCH / "ring_nodes.py", folder)
    doc = bench_ring.scenario(0.01, os.path.join(folder, "plant.txt"), groups, size)
    with open(os.path.join(folder, "ring.yaml"), "w") as f:
        yaml.safe_dump(doc, f, sort_keys=False)


def measure(size: int, layout: str) -> dict:
    import time

    with tempfile.TemporaryDirectory(prefix="bench_rig_scale_") as folder:
        write_rig(folder, size, layout == "groups")
        hil = str(Path(sys.executable).with_name("hil"))
        t0 = time.perf_counter()
        v = subprocess.run([hil, "validate", os.path.join(folder, "ring.yaml")], capture_output=True, text=True)
        cli = time.perf_counter() - t0
        if v.returncode:
            raise RuntimeError(f"hil validate failed: {v.stdout}{v.stderr}")
        p = subprocess.run([sys.executable, "-c", CHILD, folder, layout, str(BENCH)], capture_output=True, text=True)
        if p.returncode:
            raise RuntimeError(f"N={size} {layout}: {p.stderr[-2000:]}")
        out = json.loads(p.stdout.strip().splitlines()[-1])
    out["cli_validate"] = cli
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--nodes", default="4,64,256", help="ring sizes, multiples of 4 (default 4,64,256)")
    ap.add_argument("--layouts", default="inproc,groups", help="inproc and/or groups (default both)")
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args()
    sizes = [int(x) for x in a.nodes.split(",")]
    console.print(f"[bold]bench_rig_scale[/] {machine()}")
    rows, base = [], {}
    for layout in a.layouts.split(","):
        for size in sizes:
            m = measure(size, layout)
            console.print(f"[dim]N={size} {layout}: {m} ({load_line()})[/]")
            base.setdefault(layout, (size, m["rss_kb"]))
            s0, r0 = base[layout]
            per_node = f"{(m['rss_kb'] - r0) / (size - s0):.0f}" if size > s0 and layout == "inproc" else "-"
            rows.append((layout, str(size), f"{m['cli_validate']:.2f}", f"{m['validate']:.3f}", f"{m['startup']:.2f}",
                         f"{m['shutdown']:.2f}", f"{m['rss_kb'] / 1024:.0f}",
                         f"{m['child_rss_kb'] / 1024:.0f}" if layout == "groups" else "-", per_node))
    t = table("N-node ring (10 ms simulated, no recording): validation, start-up, shut-down, memory; one fresh process "
              "per row", ["layout", "N", "hil validate s", "load() s", "start-up s", "shut-down s",
                          "peak RSS MB (this process)", "largest node process MB", "KB per node (inproc)"], rows,
              caption=f"{load_line()} at the end")
    show(t)
    if a.markdown:
        print(markdown(t))
    return 0


if __name__ == "__main__":
    sys.exit(main())
