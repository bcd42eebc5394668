"""Helpers shared by the benchmarks: the machine line, robust statistics over repeats, rich tables.

Benchmarks import it as ``from _common import ...`` (each script puts ``bench/`` and the repo root on
``sys.path``), so they run as ``python bench/bench_x.py`` from anywhere.
"""

from __future__ import annotations

import datetime
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Iterable, Sequence

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from rich.console import Console  # noqa: E402
from rich.markup import escape  # noqa: E402
from rich.table import Table  # noqa: E402

console = Console(width=None if sys.stdout.isatty() else 200)


def timed(acc: dict[str, list[int]], key: str, f):
    """``f`` wrapped to add its wall ns to ``acc[key][0]`` at every call (where a step goes); it returns what
    ``f`` returns."""
    a = acc.setdefault(key, [0])
    pc = time.perf_counter_ns

    def call(*args, **kwargs):
        t0 = pc()
        try:
            return f(*args, **kwargs)
        finally:
            a[0] += pc() - t0

    return call


def machine() -> str:
    """One line naming the machine, the interpreter, hil's path (compiled or pure Python), the date and the load
    (this VM is shared and noisy)."""
    from hil import compiled

    la = os.getloadavg()
    return (f"{platform.machine()}, {os.cpu_count()} CPUs, Linux {platform.release()}, Python {platform.python_version()}, "
            f"hil {compiled.active()}, {datetime.date.today().isoformat()}, load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}")


def load_line() -> str:
    la = os.getloadavg()
    return f"load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}"


def median(xs: Iterable[float]) -> float:
    return statistics.median(list(xs))


def spread(xs: Sequence[float], fmt: str = "{:.1f}") -> str:
    """``median [min-max]`` of repeated measurements."""
    xs = list(xs)
    if not xs:
        return "-"
    if len(xs) == 1:
        return fmt.format(xs[0])
    return f"{fmt.format(statistics.median(xs))} [{fmt.format(min(xs))}-{fmt.format(max(xs))}]"


def percentile(sorted_xs: Sequence[float], q: float) -> float:
    """Nearest-rank-interpolated percentile of an already sorted sequence (q in 0..100)."""
    if not sorted_xs:
        return float("nan")
    k = (len(sorted_xs) - 1) * q / 100.0
    lo = int(k)
    hi = min(lo + 1, len(sorted_xs) - 1)
    return sorted_xs[lo] + (sorted_xs[hi] - sorted_xs[lo]) * (k - lo)


def table(title: str, columns: Sequence[str], rows: Iterable[Sequence[object]], caption: str | None = None) -> Table:
    t = Table(title=escape(title), caption=escape(caption) if caption else None, title_justify="left", caption_justify="left")
    for i, c in enumerate(columns):
        t.add_column(escape(c), justify="left" if i == 0 else "right")
    for r in rows:
        t.add_row(*[escape(str(x)) for x in r])
    return t


def show(t: Table) -> None:
    console.print(t)


def markdown(t: Table) -> str:
    """The table as GitHub Markdown (for pasting into docs/PERFORMANCE.md)."""
    cols = [str(c.header).replace("\\[", "[") for c in t.columns]
    cells = [list(c._cells) for c in t.columns]
    lines = ["| " + " | ".join(str(c) for c in cols) + " |", "|" + "---|" * len(cols)]
    for i in range(len(cells[0]) if cells else 0):
        lines.append("| " + " | ".join(str(col[i]).replace("\\[", "[") for col in cells) + " |")
    return "\n".join(lines)


class LoopTimer:
    """Times the engine's stepping loop (``Engine.run_until``: the steps only, after build, open and start,
    before stop; in the procs layout also the runner's wait for the last steps and samples,
    ``ZenohLeader.finish``) by wrapping it in this process; the framework is not changed. ``seconds`` is
    the loop's wall seconds; ``first`` and ``last`` its first entry and last exit (``time.perf_counter``), so
    that start-up (before ``first``) and shut-down (after ``last``) can be told apart."""

    def __enter__(self):
        from hil.engine.loop import Engine
        from hil.engine.leader import ZenohLeader

        self.saved = [(Engine, "run_until", Engine.run_until), (ZenohLeader, "finish", ZenohLeader.finish)]
        timer = self
        self.seconds = 0.0
        self.first = self.last = None

        for cls, name, orig in self.saved:
            def timed(obj, *args, _orig=orig):
                t0 = time.perf_counter()
                if timer.first is None:
                    timer.first = t0
                try:
                    return _orig(obj, *args)
                finally:
                    timer.last = time.perf_counter()
                    timer.seconds += timer.last - t0

            setattr(cls, name, timed)
        return self

    def __exit__(self, *exc):
        for cls, name, orig in self.saved:
            setattr(cls, name, orig)


class LoopCpu:
    """CPU seconds spent in ``Engine.run_until`` (the steps' work, less sensitive than wall time to other
    processes on a shared machine): ``clock`` is ``time.thread_time`` (the stepping thread) or
    ``time.process_time`` (every thread of this process). In one process only: procs nodes run elsewhere."""

    def __init__(self, clock=time.thread_time):
        self.clock = clock

    def __enter__(self):
        from hil.engine.loop import Engine

        self.orig, self.seconds, timer, clock = Engine.run_until, 0.0, self, self.clock

        def timed(engine, *args):
            c0 = clock()
            try:
                return timer.orig(engine, *args)
            finally:
                timer.seconds += clock() - c0

        Engine.run_until = timed
        return self

    def __exit__(self, *exc):
        from hil.engine.loop import Engine

        Engine.run_until = self.orig


#: Two process groups for the procs layout: the motor ECU with its bridge, the estimator with the PID.
GROUPS = ["rig.nodes.motor.process=ecu", "rig.nodes.bridge.process=ecu", "rig.nodes.speed.process=ctl",
          "rig.nodes.pid.process=ctl"]
