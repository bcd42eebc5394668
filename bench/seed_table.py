"""Every shipped single-run scenario on seeds 1-N: per check, how many seeds pass and the worst seed (the
table of docs/seeds.md).

    python bench/seed_table.py [--seeds 50] [--workers 2] [--out docs/seeds.md] [SCENARIO ...]

Without scenarios it takes every scenario under scenarios/ that is a single run with checks (not a sweep,
not a real-time one: x3d_gcs is ten minutes of wall clock for a ground station, without checks). Seed s is
``hil run SCENARIO --seed s``, run here without the report and plots (only the verdicts are kept), on a
pool of ``--workers`` processes; each result goes into ``--cache`` (JSON lines) as it comes, so an
interrupted table resumes. The worst seed of a check is a failing one when there is one, else the one
nearest its limit: the largest value under ``<=`` or ``by``, the smallest under ``>=``, the farthest from
the middle of an interval.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import ROOT, machine  # noqa: E402

from hil.scenario.loader import load  # noqa: E402


def shipped() -> list[Path]:
    out = []
    for path in sorted((ROOT / "scenarios").glob("**/*.yaml")):
        loaded = load(str(path))
        if loaded.sweep.params or loaded.sweep.seeds > 1 or not loaded.scenario.checks:
            continue
        if loaded.scenario.clock == "realtime":
            continue
        out.append(path)
    return out


def nearness(value: float | None, limit: str) -> float:
    """How close ``value`` is to failing ``limit`` (larger = closer), for picking the worst seed."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return math.inf
    if limit.startswith(">="):
        return -value
    m = re.match(r"\[(.*), (.*)\]", limit)
    if m:
        lo, hi = float(m.group(1)), float(m.group(2))
        return abs(value - (lo + hi) / 2) / ((hi - lo) / 2) if hi > lo else abs(value - lo)
    return value


def fmt(v) -> str:
    return "—" if v is None else ("never" if isinstance(v, float) and math.isinf(v) else f"{v:.4g}")


def run_one(job: tuple[str, int]) -> dict:
    """One seed of one scenario, its verdicts only (in a worker process)."""
    from hil.runner.run import run

    path, seed = job
    tmp = tempfile.mkdtemp(prefix="seed-table-")
    try:
        res = run(load(path), seed=seed, out_dir=tmp, reports=False)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {"scenario": path, "seed": seed, "exit": res.exit_code, "error": res.error, "wall_s": res.wall_s,
            "checks": [{"name": c.name, "passed": c.passed, "value": c.value, "unit": c.unit, "limit": c.limit}
                       for c in res.results]}


def table(done: dict[tuple[str, int], dict], scenarios: list[str], seeds: list[int]) -> tuple[list[str], int]:
    lines = [f"| Scenario | Check | Passed (of {len(seeds)}) | Worst seed | Its value | Limit |",
             "|---|---|---|---|---|---|"]
    failing = 0
    for path in scenarios:
        results = [done[(path, s)] for s in seeds if (path, s) in done]
        rel = Path(path).resolve().relative_to(ROOT).as_posix()
        if len(results) < len(seeds):
            lines.append(f"| `{rel}` | (only seeds {_ran(results)} ran) | {len(results)} runs | — | — | — |")
        for r in results:
            if r["exit"] not in (0, 1):
                lines.append(f"| `{rel}` | (the run) | — | {r['seed']} | exit {r['exit']} | {r['error']} |")
        names = [c["name"] for c in next((r["checks"] for r in results if r["checks"]), [])]
        for i, name in enumerate(names):
            per = [(r["seed"], r["checks"][i]) for r in results if len(r["checks"]) > i]
            passed = sum(c["passed"] for _, c in per)
            bad = [(s, c) for s, c in per if not c["passed"]] or per
            seed, worst = max(bad, key=lambda sc: nearness(sc[1]["value"], sc[1]["limit"]))
            failing += passed < len(per)
            lines.append(f"| `{rel}` | {name} | {passed} | {seed} | {fmt(worst['value'])} {worst['unit']} | "
                         f"{worst['limit']} |")
    return lines, failing


def _ran(results: list[dict]) -> str:
    s = sorted(r["seed"] for r in results)
    return f"{s[0]}-{s[-1]}" if s and s == list(range(s[0], s[-1] + 1)) else ", ".join(map(str, s)) or "none"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", type=Path)
    ap.add_argument("--seeds", type=int, default=50, help="seeds 1..N (default 50)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache", type=Path, default=Path("seed_table.jsonl"), help="results so far (JSON lines)")
    ap.add_argument("--out", type=Path, help="write the Markdown table here (default: print it)")
    ap.add_argument("--cached", action="store_true", help="run nothing: the table of what --cache holds")
    args = ap.parse_args()
    scenarios = [str(p.resolve()) for p in (args.scenarios or shipped())]
    seeds = list(range(1, args.seeds + 1))
    done: dict[tuple[str, int], dict] = {}
    if args.cache.exists():
        for line in args.cache.read_text(encoding="utf-8").splitlines():
            r = json.loads(line)
            done[(r["scenario"], r["seed"])] = r
    todo = [] if args.cached else [(p, s) for p in scenarios for s in seeds if (p, s) not in done]
    t0 = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool, args.cache.open("a", encoding="utf-8") as cache:
        for r in pool.imap(run_one, todo):
            done[(r["scenario"], r["seed"])] = r
            cache.write(json.dumps(r) + "\n")
            cache.flush()
    lines, failing = table(done, scenarios, seeds)
    cpu = sum(done[(p, s)]["wall_s"] for p in scenarios for s in seeds if (p, s) in done)
    head = [f"Made by `python bench/seed_table.py --seeds {args.seeds} --workers {args.workers}` on {machine()}: "
            f"{cpu:.0f} s of runs" + ("" if args.cached else f" ({time.perf_counter() - t0:.0f} s wall this sitting)")
            + f"; {failing} check(s) fail on some seed.", ""]
    text = "\n".join(head + lines) + "\n"
    if args.out:
        args.out.write_text(text, encoding="utf-8")
    else:
        print(text)
    return 0 if failing == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
