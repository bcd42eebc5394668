"""Soak: RSS of the CAN slice recording for an hour of simulated time, sampled as it runs.

    python bench/bench_soak.py [--minutes 60] [--quick]

The slice (``scenarios/motor_speed_pid.yaml``, its timeline repeating after 4 s of held setpoint) runs in
one process with recording, checks and no report. A thread reads this process's resident set size
(``/proc/self/statm``) every 0.25 s wall; the simulated time of each reading comes from the run's own
progress callback; after the last step the checks run on the signals kept while recording
(``hil.checks.ColumnStore``), reported apart. Target (issue 10 item 17, issue 8): RSS grows less than
10 % after the first simulated minute — nothing grows with the run's length but the file.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import ROOT, console, machine, markdown, show, table  # noqa: E402

import importlib  # noqa: E402

run_module = importlib.import_module("hil.runner.run")  # (the package exports a function of that name)
from hil.scenario.loader import load  # noqa: E402

PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 2**20


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--quick", action="store_true", help="2 simulated minutes")
    a = ap.parse_args()
    minutes = 2.0 if a.quick else a.minutes
    console.print(f"bench_soak {machine()}")
    loaded = load(ROOT / "scenarios" / "motor_speed_pid.yaml", overrides=[f"duration={minutes * 60:g}s"])
    readings: list[tuple[float, float]] = []  # (simulated s, RSS MB) while it steps
    after: list[float] = []  # RSS MB once stepping is over (checks)
    sim = [0.0]
    end_s = minutes * 60
    stop = threading.Event()

    def sample():
        while not stop.wait(0.25):
            (after.append(rss_mb()) if sim[0] >= end_s - 0.1 else readings.append((sim[0], rss_mb())))

    orig = run_module._progress_bar

    def progress_bar(console_, plan):  # the run's own progress callback tells the simulated time
        class Bar:
            def start(self): pass
            def stop(self): pass
        return Bar(), lambda t: sim.__setitem__(0, t / 1e9)

    run_module._progress_bar = progress_bar
    thread = threading.Thread(target=sample, daemon=True)
    with tempfile.TemporaryDirectory(prefix="bench_soak_") as d:
        from rich.console import Console

        quiet = Console(file=open(os.devnull, "w"), force_terminal=True)
        before = rss_mb()
        thread.start()
        t0 = time.perf_counter()
        res = run_module.run(loaded, out_dir=d, reports=False, progress=True, console=quiet)
        wall = time.perf_counter() - t0
        stop.set()
        thread.join()
        size = os.path.getsize(os.path.join(d, "recording.mcap")) / 2**20
    run_module._progress_bar = orig
    assert res.exit_code in (0, 1), res.error
    after_first = [(s, mb) for s, mb in readings if s >= 60.0] or [readings[-1]]
    (s1, first), (s_last, last) = after_first[0], readings[-1]
    peak = max(mb for _, mb in readings)
    slope = (last - first) / (s_last - s1) if s_last > s1 else 0.0
    marks = [m for m in (5, 15, 30, 45) if m < minutes]
    at = [[f"RSS at {m} min simulated", f"{next((mb for s, mb in readings if s >= m * 60), last):.0f} MB"] for m in marks]
    rows = [["RSS before the run", f"{before:.0f} MB"],
            ["RSS at 1 min simulated", f"{first:.0f} MB"], *at,
            ["RSS at the last step", f"{last:.0f} MB"],
            ["peak RSS while stepping", f"{peak:.0f} MB"],
            ["growth after the first minute", f"{(last - first) / first * 100:+.1f} %  (target < 10 %)"],
            ["growth per simulated second after the first minute", f"{slope * 1000:+.1f} kB/s"],
            ["peak RSS after the steps (checks)", f"{max(after, default=last):.0f} MB"],
            ["checks", f"{sum(r.passed for r in res.results)} of {len(res.results)} passed"],
            ["recording", f"{size:.0f} MB, {res.samples:,} samples"],
            ["run", f"{minutes * 60:g} s simulated in {wall:.0f} s ({minutes * 60 / wall:.1f}x real time)"],
            ["RSS readings", f"{len(readings)} while stepping, {len(after)} after"]]
    t = table(f"Soak: a {minutes:g}-minute slice run with recording (RSS, one process)", ["", "figure"], rows)
    show(t)
    print(markdown(t))
    return 0


if __name__ == "__main__":
    sys.exit(main())
