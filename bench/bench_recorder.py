"""The recording's cost a sample: ``hil.record.writer.Recorder`` fed the CAN slice's traffic, nothing else.

    python bench/bench_recorder.py [--steps 20000] [--repeats 5] [--instructions]

13 topics at 1 kHz of simulated time, JSON payloads like the slice's (``{"value": <float>}``), flushed at
every step as the engine does in virtual time (a chunk written every 100 steps), the checks' column store as
the tap for the 3 topics the slice's checks read. Rows: ``keep`` alone (the tuples the node's sink appends,
the floor under any recorder), the recorder without a tap, and with it; µs a sample, all in (keep, sort,
the file's records, LZ4, the tap's decode). Run it from a tree (``PYTHONPATH=<tree>``) to measure that tree's
recorder; ``HIL_PURE_PYTHON=1`` for the pure path. ``--instructions``: the same under callgrind, instructions
a sample (the marginal of two lengths), which do not depend on the host's load.
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import console, load_line, machine  # noqa: E402

import msgspec  # noqa: E402

TOPICS = ["motor/current", "motor/omega", "motor/theta", "motor/voltage", "timeline/speed_ref",
          "bridge/EncoderFeedback.Count", "bridge/EncoderFeedback.Counter", "bridge/EncoderFeedback.Fault",
          "bridge/EncoderFeedback.stamp", "speed/angle", "speed/speed", "pid/error", "pid/u"]
CHECKED = ["speed/speed", "timeline/speed_ref", "pid/u"]


POOL = 1000  # rows of payloads, used in turn (made before timing: their making is not the recorder's)


def _payloads(steps: int) -> list[list[bytes]]:
    rng = random.Random(8)
    enc = msgspec.json.encode
    pool = [[enc({"value": rng.uniform(-30, 30)}) for _ in TOPICS] for _ in range(POOL)]
    return [pool[k % POOL] for k in range(steps)]


def run(steps: int, variant: str, payloads) -> float:
    """Wall seconds for ``steps`` steps of ``variant`` ("keep", "recorder", "recorder+tap")."""
    from hil.checks.store import ColumnStore
    from hil.record.writer import Recorder

    with tempfile.TemporaryDirectory() as d:
        tap = ColumnStore(CHECKED, spill_dir=d) if variant == "recorder+tap" else None
        rec = Recorder(os.path.join(d, "r.mcap"), tap=tap)
        for topic in TOPICS:
            rec.declare(topic, "")
        keep, flush, topics = rec.keep, rec.flush, TOPICS
        only_keep = variant == "keep"
        t0 = time.perf_counter()
        for k in range(steps):
            t = k * 1_000_000
            row = payloads[k]
            for i in range(13):
                keep((t, topics[i], k, "hil.Scalar", row[i]))
            if only_keep:
                if k % 100 == 99:
                    rec._pending.clear()
            else:
                flush(t)
        if not only_keep:
            rec.close()
        return time.perf_counter() - t0


def instructions(variant: str, steps: tuple[int, int] = (2000, 12000)) -> float:
    """Instructions a sample under callgrind: the marginal between two runs' totals."""
    totals = []
    for n in steps:
        with tempfile.TemporaryDirectory() as d:
            out = os.path.join(d, "cg.out")
            subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable, __file__,
                            "--counted", variant, "--steps", str(n)], check=True, capture_output=True)
            text = subprocess.run(["callgrind_annotate", out], capture_output=True, text=True).stdout
            line = next(ln for ln in text.splitlines() if "PROGRAM TOTALS" in ln)
            totals.append(int(line.split()[0].replace(",", "")))
    return (totals[1] - totals[0]) / ((steps[1] - steps[0]) * len(TOPICS))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--instructions", action="store_true", help="instructions a sample under callgrind")
    ap.add_argument("--counted", help=argparse.SUPPRESS)  # (one run of a variant, under callgrind)
    a = ap.parse_args()
    variants = ["keep", "recorder", "recorder+tap"]
    if a.counted:
        run(a.steps, a.counted, _payloads(a.steps))
        return 0
    import hil

    console.print(f"[bold]bench_recorder[/] {machine()}; hil from {os.path.dirname(hil.__file__)}"
                  f"{' (pure)' if os.environ.get('HIL_PURE_PYTHON') else ''}")
    if a.instructions:
        for v in variants:
            console.print(f"{v}: [bold]{instructions(v):,.0f} instructions a sample[/] (callgrind; {load_line()})")
        return 0
    payloads = _payloads(a.steps)
    times = {v: [] for v in variants}
    short = a.steps // 4
    for _ in range(a.repeats):  # interleaved: a noisy moment does not hit one variant only
        for v in variants:  # (the marginal of two lengths: a channel's first sample, a schema's making, are not per sample)
            dt = run(a.steps, v, payloads) - run(short, v, payloads)
            times[v].append(dt / ((a.steps - short) * len(TOPICS)) * 1e6)
    for v in variants:
        xs = sorted(times[v])
        console.print(f"{v}: [bold]{xs[len(xs) // 2]:.3f} µs a sample[/] (marginal, median of {a.repeats}; "
                      f"{xs[0]:.3f}-{xs[-1]:.3f}; {load_line()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
