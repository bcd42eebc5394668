"""Real-time jitter of a 1 kHz loop: a bare Pacer loop against hil's real-time inproc runner, in one run.

    python bench/bench_realtime.py [--seconds 60] [--quick] [--pin]

(a) **bare loop**: ``hil.time.realtime.Pacer.wait_until`` (sleep until 0.3 ms before the deadline, then spin
    on ``time.monotonic_ns``) at 1 kHz with an empty body and the runner's ``skip`` policy (a step woken more
    than its 1 ms deadline late is skipped, not counted); lateness = wake-up time - deadline.
(b) **hil, small scenario**: the real-time inproc runner (``clock: realtime``, overrun policy ``skip``) on
    a ``pid`` node at 1 kHz fed by two timeline signals; ``RunResult.stats`` per node.
(c) **hil, the CAN slice**: ``scenarios/motor_speed_pid.yaml`` with ``--clock realtime`` (4 nodes +
    timeline, emulated CAN on python-can's virtual bus).

Lateness is the start of a node's step against its deadline on the monotonic clock: for the ``timeline``
(first in every tick) it is the pacer's own wake-up; later nodes of the same tick add the steps before
them. No recording (``out_dir=None``). Overruns: steps that ended after their 1 ms deadline; skipped:
steps dropped because their slot had passed (policy ``skip``). The three run one after the other, each
for ``--seconds``; this VM is shared and gets descheduled (``shared/notes/dependencies.md`` §0), so the
tails say more about the machine than about the loop; the load average is printed with every row.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import ROOT, console, load_line, machine, markdown, show, table  # noqa: E402

import numpy as np  # noqa: E402

from hil.runner.run import run  # noqa: E402
from hil.scenario.loader import load, validate  # noqa: E402
from hil.time.realtime import Pacer  # noqa: E402

PERIOD_NS = 1_000_000


def bare(seconds: float) -> dict[str, float]:
    """The runner's pacing and skip policy with an empty step: a step whose slot has passed is skipped."""
    n = int(seconds * 1e9 // PERIOD_NS)
    late = []
    add = late.append
    skipped = 0
    pacer = Pacer(1.0)
    wait = pacer.wait_until
    for k in range(n):
        lt = wait(k * PERIOD_NS)
        if lt > PERIOD_NS:
            skipped += 1
            continue
        add(lt)
    a = np.asarray(late or [0], dtype=np.float64) / 1e3
    return {"steps": len(late), "jitter_p50_us": float(np.percentile(a, 50)), "jitter_p99_us": float(np.percentile(a, 99)),
            "jitter_p999_us": float(np.percentile(a, 99.9)), "jitter_max_us": float(a.max()),
            "overruns": 0, "skipped": skipped, "step_mean_us": 0.0}


def small_scenario(seconds: float):
    doc = {
        "name": "rt_small",
        "duration": f"{seconds:g}s",
        "clock": "realtime",
        "rig": {"nodes": [{"name": "pid", "type": "pid", "period": "1ms", "params": {"kp": 1.0, "ki": 0.5, "u_min": -1, "u_max": 1}}]},
        "wiring": ["timeline/r -> pid/setpoint", "timeline/y -> pid/measurement"],
        "signals": {"r": {"initial": 1.0}, "y": {"initial": 0.0}},
        "timeline": [{"at": "1s", "set": {"r": 2.0}}],
    }
    return validate(doc, file=str(ROOT / "bench" / "rt_small.yaml"))


def hil(loaded) -> tuple[dict[str, dict[str, float]], float]:
    r = run(loaded, clock="realtime", layout="inproc", out_dir=None, reports=False)
    if r.error:
        raise RuntimeError(r.error)
    return r.stats, r.wall_s


def row(name: str, st: dict[str, float], la: str) -> tuple:
    return (name, f"{int(st['steps'])}", f"{st['jitter_p50_us']:.1f}", f"{st['jitter_p99_us']:.0f}",
            f"{st['jitter_p999_us']:.0f}", f"{st['jitter_max_us']:,.0f}", f"{st.get('step_mean_us', 0):.1f}",
            f"{int(st['overruns'])}", f"{int(st['skipped'])}", la)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="length of each of the three runs (default 60)")
    ap.add_argument("--quick", action="store_true", help="3 s each")
    ap.add_argument("--pin", action="store_true", help="pin this process to CPU 0")
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args()
    seconds = 3.0 if a.quick else a.seconds
    if a.pin:
        os.sched_setaffinity(0, {0})
    console.print(f"[bold]bench_realtime[/] {machine()}{', pinned to CPU 0' if a.pin else ''}")
    rows = []
    st = bare(seconds)
    rows.append(row("(a) bare Pacer loop", st, load_line()))
    stats, _ = hil(small_scenario(seconds))
    la = load_line()
    rows.append(row("(b) hil small: timeline", stats["timeline"], la))
    rows.append(row("(b) hil small: pid", stats["pid"], la))
    # The motor imports scipy for its transition matrix at its first step; import it here so that a one-off
    # 0.3-0.8 s stall (and the ~800 steps it skips) does not stand in for the steady-state jitter.
    import scipy.linalg  # noqa: F401

    slice_ = load(ROOT / "scenarios" / "motor_speed_pid.yaml", overrides=[f"duration={seconds:g}s"])
    stats, _ = hil(slice_)
    la = load_line()
    for node in ("timeline", "motor", "bridge", "speed", "pid"):
        rows.append(row(f"(c) hil CAN slice: {node}", stats[node], la))
    t = table(f"Real-time lateness of a 1 kHz loop, {seconds:g} s each, µs (targets: p99 ≤ 100, p99.9 ≤ 500 on an idle machine)",
              ["loop", "steps", "p50", "p99", "p99.9", "max", "step mean", "overruns", "skipped", "after the run"], rows,
              caption="Lateness of each step's start against its deadline; later nodes of a tick include the steps before them.")
    show(t)
    if a.markdown:
        print(markdown(t))
    return 0


if __name__ == "__main__":
    sys.exit(main())
