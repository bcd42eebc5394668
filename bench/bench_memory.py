"""Memory of a long run: RSS of the CAN slice recording for 10 minutes simulated, sampled as it runs.

    python bench/bench_memory.py [--minutes 10] [--quick]

The slice (``scenarios/motor_speed_pid.yaml``, its timeline repeating after 4 s of held setpoint) runs in
one process with recording, checks and no report. A thread reads this process's resident set size
(``/proc/self/statm``) every 0.25 s wall; the simulated time of each reading comes from the run's own
progress callback; after the last step the checks run (beyond a bound, on the signals they read back from
the file), reported apart. Target (issue 8): RSS grows less than 10 % after the first simulated minute —
nothing grows with the run's length but the file.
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
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--quick", action="store_true", help="1 simulated minute")
    a = ap.parse_args()
    minutes = 1.0 if a.quick else a.minutes
    console.print(f"bench_memory {machine()}")
    loaded = load(ROOT / "scenarios" / "motor_speed_pid.yaml", overrides=[f"duration={minutes * 60:g}s"])
    readings: list[tuple[float, float]] = []  # (simulated s, RSS MB) while it steps
    after: list[float] = []  # RSS MB once stepping is over (the checks read the recording back)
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
    with tempfile.TemporaryDirectory(prefix="bench_memory_") as d:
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
    after_first = [mb for s, mb in readings if s >= 60.0] or [readings[-1][1]]
    first, last, peak = after_first[0], readings[-1][1], max(mb for _, mb in readings)
    rows = [["RSS before the run", f"{before:.0f} MB"],
            ["RSS at 1 min simulated", f"{first:.0f} MB"],
            ["RSS at the last step", f"{last:.0f} MB"],
            ["peak RSS while stepping", f"{peak:.0f} MB"],
            ["growth after the first minute", f"{(last - first) / first * 100:+.1f} %  (target < 10 %)"],
            ["peak RSS after the steps (checks read the recording back)", f"{max(after, default=last):.0f} MB"],
            ["recording", f"{size:.0f} MB, {res.samples:,} samples"],
            ["run", f"{minutes * 60:g} s simulated in {wall:.0f} s ({minutes * 60 / wall:.1f}x real time)"]]
    t = table(f"Memory of a {minutes:g}-minute slice run with recording (RSS, one process)", ["", "figure"], rows)
    show(t)
    print(markdown(t))
    return 0


if __name__ == "__main__":
    sys.exit(main())
