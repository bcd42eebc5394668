"""Real-time lateness of 1 kHz loops, idle and under ``stress-ng --cpu 2``, with and without hil's real-time
settings, each load beside ``cyclictest`` run the same way in the same sitting.

    python bench/bench_realtime.py [--duration 10] [--loads idle,stress] [--settings off,rt] [--rows ...]
                                   [--markdown]

Rows, each for ``--duration`` seconds at 1 kHz:

(c) **cyclictest** ``-m -p 80 -i 1000 -l N -q -h 5000`` (SCHED_FIFO 80, memory locked, clock_nanosleep): the
    machine's own wake-up latency, the reference (its histogram gives p50/p99/p99.9).
(a) **bare pacer**: ``hil.time.realtime.Pacer`` with an empty body and the runner's ``skip`` policy.
(b) **one-node rig**: the real-time inproc runner on a ``pid`` node fed by two timeline signals.
(s) **CAN slice inproc**: ``scenarios/motor_speed_pid.yaml`` (4 nodes + timeline, emulated CAN).
(p) **CAN slice procs**: the same, one process per node.

Settings ``off``: none (the pacer spins the last 0.3 ms, as before). ``rt``: SCHED_FIFO 80, memory locked,
the garbage collector frozen after setup and collected in the slack (``realtime: {priority: 80, mlock:
true, gc: slack}``; procs without mlock: each process would lock ~1 GiB), which pins each loop to all
CPUs but the first (the default under a real-time policy).

Lateness: a step's start against its release (the tick's time plus the steps its thread ran before it in
the tick: docs/engine.md, "Lateness"); response: its end against the tick's time. ``late``: steps skipped,
started past their deadline or ended after it (the budget's count; the default budget allows 1 %). The
load average is printed with every row: this VM is shared by other engineers' runs.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import ROOT, console, load_line, machine, markdown, show, table  # noqa: E402

import numpy as np  # noqa: E402

from hil.engine.rtos import RT_SPIN_NS  # noqa: E402
from hil.runner.run import run  # noqa: E402
from hil.scenario.loader import load, validate  # noqa: E402
from hil.time.realtime import Pacer  # noqa: E402
from hil.time.rtsettings import RtSettings, apply  # noqa: E402

PERIOD_NS = 1_000_000
RT_OVERRIDES = ["realtime.priority=80", "realtime.mlock=true", "realtime.gc=slack"]


def _figures(late_us: np.ndarray, skipped: int) -> dict[str, float]:
    a = late_us if late_us.size else np.zeros(1)
    p50, p99, p999 = np.percentile(a, [50, 99, 99.9])
    return {"steps": int(late_us.size), "jitter_p50_us": float(p50), "jitter_p99_us": float(p99),
            "jitter_p999_us": float(p999), "jitter_max_us": float(a.max()), "late": skipped, "skipped": skipped,
            "response_p99_us": float(p99)}


def cyclictest(seconds: float) -> dict[str, float] | None:
    """cyclictest -m -p 80 -i 1000 for ``seconds``; percentiles from its histogram (µs buckets)."""
    if shutil.which("cyclictest") is None:
        return None
    loops = int(seconds * 1000)
    out = subprocess.run(["cyclictest", "-m", "-p", "80", "-i", "1000", "-l", str(loops), "-q", "-h", "5000"],
                         capture_output=True, text=True, timeout=seconds * 3 + 30).stdout
    hist = [(int(a), int(b)) for a, b in re.findall(r"^(\d{6}) (\d+)\s*$", out, re.M)]
    over = int((re.search(r"# Histogram Overflows: (\d+)", out) or [0, 0])[1])
    mx = int((re.search(r"# Max Latencies: (\d+)", out) or [0, 0])[1])
    us = np.repeat([b for b, _ in hist], [c for _, c in hist]).astype(np.float64)
    st = _figures(np.concatenate([us, np.full(over, 5000.0)]), 0)
    st["jitter_max_us"] = float(mx)
    st["late"] = int(np.sum(us > 1000)) + over  # wake-ups past the 1 ms period
    return st


def bare(seconds: float, rt: bool) -> dict[str, float]:
    """The runner's pacing and skip policy with an empty step; under ``rt`` as the engine sets it up."""
    applied = apply(RtSettings("fifo", 80, None, True, "slack")) if rt else None
    try:
        n = int(seconds * 1e9 // PERIOD_NS)
        late = np.zeros(n, dtype=np.int64)
        kept = skipped = 0
        pacer = Pacer(1.0, spin_ns=RT_SPIN_NS, always_yield=True,
                      slack=applied.collector.in_slack) if rt else Pacer(1.0)
        wait = pacer.wait_until
        for k in range(n):
            lt = wait(k * PERIOD_NS)
            if lt > PERIOD_NS:
                skipped += 1
                continue
            late[kept] = lt
            kept += 1
    finally:
        if applied is not None:
            applied.restore()
    return _figures(late[:kept] / 1e3, skipped)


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


def hil(loaded, layout: str) -> dict[str, dict[str, float]]:
    r = run(loaded, clock="realtime", layout=layout, out_dir=None, reports=False)
    if r.exit_code not in (0, 4):
        raise RuntimeError(r.error)
    for proc, rt in r.realtime.items():
        for w in rt.get("warnings", []):
            console.print(f"[yellow]warning[/] {proc}: {w}")
    return r.stats


def row(name: str, st: dict[str, float], la: str, ref: dict[str, float] | None) -> tuple:
    ratio = f"{st['jitter_p99_us'] / ref['jitter_p99_us']:.1f}x" if ref and ref["jitter_p99_us"] > 0 else "-"
    return (name, f"{int(st['steps'])}", f"{st['jitter_p50_us']:.1f}", f"{st['jitter_p99_us']:.0f}",
            f"{st['jitter_p999_us']:.0f}", f"{st['jitter_max_us']:,.0f}", f"{st.get('response_p99_us', 0):.0f}",
            f"{int(st.get('late', st['skipped']))}", ratio, la)


def stress_ng(seconds: float) -> subprocess.Popen | None:
    if shutil.which("stress-ng") is None:
        console.print("[red]stress-ng is not installed (apt-get install stress-ng): no 'stress' load[/]")
        return None
    proc = subprocess.Popen(["stress-ng", "--cpu", "2", "--timeout", f"{int(seconds) + 5}s", "--quiet"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(2.0)  # both workers busy before anything is measured
    return proc


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="seconds of each row (default 10)")
    ap.add_argument("--loads", default="idle,stress", help="idle and/or stress (stress-ng --cpu 2 beside)")
    ap.add_argument("--settings", default="off,rt", help="off and/or rt (hil's real-time settings)")
    ap.add_argument("--rows", default="cyclictest,bare,one,slice,procs", help="which rows")
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args()
    seconds, rows_wanted = a.duration, a.rows.split(",")
    console.print(f"[bold]bench_realtime[/] {machine()}; {seconds:g} s a row")
    import scipy.linalg  # noqa: F401  (the motor's, imported once before any timing)

    slice_ = load(ROOT / "scenarios" / "motor_speed_pid.yaml", overrides=[f"duration={seconds:g}s", "checks=[]"])
    slice_rt = load(ROOT / "scenarios" / "motor_speed_pid.yaml", overrides=[f"duration={seconds:g}s", "checks=[]",
                                                                              *RT_OVERRIDES])
    # (procs without mlock: each of five processes would lock ~1 GiB, most of it Zenoh's reservations)
    procs_rt = load(ROOT / "scenarios" / "motor_speed_pid.yaml", overrides=[f"duration={seconds:g}s", "checks=[]",
                                                                              *RT_OVERRIDES[:1], RT_OVERRIDES[2]])
    small, small_rt = small_scenario(seconds), None
    small_rt = validate({**small.document, "realtime": {"priority": 80, "mlock": True, "gc": "slack"}},
                        file=small.file)
    for load_name in a.loads.split(","):
        stress = stress_ng(len(rows_wanted) * 2.2 * seconds + 60) if load_name == "stress" else None
        if load_name == "stress" and stress is None:
            continue
        try:
            rows = []
            ref = cyclictest(seconds) if "cyclictest" in rows_wanted else None
            if ref is not None:
                rows.append(row("(c) cyclictest -m -p 80 -i 1000", ref, load_line(), ref))
            for setting in a.settings.split(","):
                rt = setting == "rt"
                tag = "rt" if rt else "off"
                if "bare" in rows_wanted:
                    rows.append(row(f"(a) bare pacer [{tag}]", bare(seconds, rt), load_line(), ref))
                if "one" in rows_wanted:
                    st = hil(small_rt if rt else small, "inproc")
                    la = load_line()
                    rows += [row(f"(b) one-node rig [{tag}]: {n}", st[n], la, ref) for n in ("timeline", "pid")]
                for layout, key in (("inproc", "slice"), ("procs", "procs")):
                    if key not in rows_wanted:
                        continue
                    st = hil((slice_rt if layout == "inproc" else procs_rt) if rt else slice_, layout)
                    la = load_line()
                    rows += [row(f"({key[0]}) CAN slice {layout} [{tag}]: {n}", st[n], la, ref) for n in st]
            t = table(f"Lateness at 1 kHz, {load_name}, {seconds:g} s a row, µs",
                      ["loop", "steps", "p50", "p99", "p99.9", "max", "response p99", "late", "p99 / cyclictest",
                       "after the row"], rows,
                      caption="Lateness of each step's start against its release; late = skipped, started or "
                              "ended past the deadline.")
            show(t)
            if a.markdown:
                print(markdown(t))
        finally:
            if stress is not None:
                stress.terminate()
                stress.wait(10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
