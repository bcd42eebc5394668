"""Sweep throughput and per-point overhead: the same 40-point sweep run as the old sequential loop, in
this process, and on a Dask LocalCluster of 1 and 2 worker processes (``--workers 2``, the default here).

    python bench/bench_sweep.py [--points 40] [--duration 2s]

The scenario is tests/scenarios/first_order_pid.yaml (kp x seeds), sized so that one run takes about a
second here. Runs/minute counts from the first submission to the last result (cluster start-up, a fixed
cost, is shown apart). Overhead per point = workers x wall / points - mean time of a point on its worker
(scheduling, result transfer, idle workers at the end), against that mean. A plain multiprocessing pool
of two processes is the control: it shows what this machine's cores give, without Dask. A second table times Dask
alone: round trips of a no-op task returning a PointResult-sized answer. All in one run: compare ratios.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from tempfile import TemporaryDirectory

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import ROOT, console, load_line, machine, markdown, show, table  # noqa: E402

from hil.scenario import load  # noqa: E402
from hil.sweep import expand, run_point  # noqa: E402
from hil.sweep.cluster import OnDask  # noqa: E402
from hil.sweep.point import PointTask  # noqa: E402


def scenario(points: int, duration: str):
    kps = [1.0 + 0.25 * i for i in range(points // 4)]
    return load(ROOT / "tests/scenarios/first_order_pid.yaml", overrides=[
        f"duration={duration}", f"sweep={{params: {{rig.nodes.pid.params.kp: {kps}}}, seeds: 4}}"])


def sequential(loaded, out: str) -> tuple[float, list[float]]:
    """The loop `hil run` had: each point validated and run one after another, in this process."""
    tasks = [PointTask(document=loaded.document, file=loaded.file, point=p, runs=out) for p in expand(loaded)]
    t0, times = time.perf_counter(), []
    for task in tasks:
        t = time.perf_counter()
        run_point(task)
        times.append(time.perf_counter() - t)
    return time.perf_counter() - t0, times


def bare_pool(loaded, out: str, workers: int) -> tuple[float, list[float]]:
    """The control: the same points on a plain multiprocessing pool (no Dask), to tell the machine's
    parallelism from the engine's."""
    import multiprocessing

    tasks = [PointTask(document=loaded.document, file=loaded.file, point=p, runs=out) for p in expand(loaded)]
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        pool.map(_import_hil, range(workers))
        t0 = time.perf_counter()
        results = pool.map(run_point, tasks, chunksize=1)
        return time.perf_counter() - t0, [r.task_s for r in results]


def _import_hil(_):
    __import__("hil.sweep.point")


def on_cluster(loaded, out: str, workers: int) -> tuple[float, float, list[float]]:
    """The sweep's points on a LocalCluster of ``workers`` processes: start-up s, wall s, each point's s."""
    tasks = [PointTask(document=loaded.document, file=loaded.file, point=p, runs=out) for p in expand(loaded)]
    t0 = time.perf_counter()
    with _cluster(workers) as client:
        client.wait_for_workers(workers)
        client.run(lambda: __import__("hil.sweep.point"))  # imports are start-up, not per point
        started = time.perf_counter()
        results = list(OnDask(client, "").run(tasks, f"bench{workers}"))
        wall = time.perf_counter() - started
    assert all(getattr(r, "exit_code", 3) in (0, 1) for r in results), results
    return started - t0, wall, [r.task_s for r in results]


def dask_round_trip(n: int = 200) -> tuple[float, float]:
    """Per-task wall of n no-op tasks (one after another, and all at once) on a 1-worker LocalCluster."""
    from hil.sweep.grid import Point
    from hil.sweep.point import PointResult

    answer = PointResult(point=Point(index=0, params={"kp": 1.0}, replicate=0, seed=1), exit_code=0,
                         digest="0" * 64, host="h:1")
    with _cluster(1) as client:
        client.submit(lambda x: x, answer, pure=False).result()
        t0 = time.perf_counter()
        for _ in range(n):
            client.submit(lambda x: x, answer, pure=False).result()
        serial = (time.perf_counter() - t0) / n
        t0 = time.perf_counter()
        client.gather([client.submit(lambda x: x, answer, pure=False) for _ in range(n)])
        batch = (time.perf_counter() - t0) / n
    return serial, batch


def _cluster(n: int):
    import contextlib
    import logging

    from distributed import Client, LocalCluster

    @contextlib.contextmanager
    def cm():
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                          silence_logs=logging.ERROR) as c, Client(c) as client:
            yield client
    return cm()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=40)
    ap.add_argument("--duration", default="2s")
    args = ap.parse_args()
    loaded = scenario(args.points, args.duration)
    n = len(expand(loaded))
    console.print(machine())
    rows = []
    with TemporaryDirectory() as tmp:
        wall, times = sequential(loaded, f"{tmp}/seq")
        base = n / wall * 60
        mean = statistics.mean(times)
        rows.append(["sequential loop (hil run before)", "-", f"{wall:.1f}", f"{base:.1f}", "1.00x", f"{mean:.2f}",
                     "-", load_line()])
        wall, task_s = bare_pool(loaded, f"{tmp}/pool", 2)
        mean = statistics.mean(task_s)
        rows.append(["control: multiprocessing pool, 2 processes", "-", f"{wall:.1f}", f"{n / wall * 60:.1f}",
                     f"{n / wall * 60 / base:.2f}x", f"{mean:.2f}", f"{(2 * wall / n - mean) * 1000:.0f} ms "
                     f"({(2 * wall / n - mean) / mean:.1%})", load_line()])
        for workers in (1, 2):
            startup, wall, task_s = on_cluster(loaded, f"{tmp}/w{workers}", workers)
            mean = statistics.mean(task_s)
            overhead = workers * wall / n - mean
            rows.append([f"LocalCluster, {workers} worker{'s' * (workers > 1)}", f"{startup:.1f}", f"{wall:.1f}",
                         f"{n / wall * 60:.1f}", f"{n / wall * 60 / base:.2f}x", f"{mean:.2f}",
                         f"{overhead * 1000:.0f} ms ({overhead / mean:.1%})", load_line()])
    t = table(f"{n}-point sweep of first_order_pid ({args.duration} simulated a point)",
              ["how", "start-up s", "wall s", "runs/min", "vs sequential", "mean point s", "overhead/point", "load"], rows)
    show(t)
    serial, batch = dask_round_trip()
    t2 = table("Dask alone: a no-op task returning a PointResult (1-worker LocalCluster)",
               ["submitted", "ms per task"], [["one at a time", f"{serial * 1000:.2f}"], ["200 at once", f"{batch * 1000:.2f}"]])
    show(t2)
    console.print(markdown(t))
    console.print(markdown(t2))


if __name__ == "__main__":
    main()
