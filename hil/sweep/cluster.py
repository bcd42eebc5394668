"""Where a sweep's points run: in this process (``--workers 1``), on a Dask ``LocalCluster`` embedded here
(one single-threaded worker process per core: runs are CPU-bound Python), or on an existing Dask cluster
by its scheduler's address or scheduler file.

A worker that dies mid-point has its points re-run on another worker by the scheduler (up to
``distributed.scheduler.allowed-failures`` times); a point lost more often comes back as ``Lost``, unless
its run folder says why (a node wedged beyond interruption: then it is that fault, exit 3).
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from hil.sweep.point import PointInterrupted, PointResult, PointTask, run_point, salvage

#: Retries of a point whose task raised (run_point returns faults as results; this covers the transport).
RETRIES = 2


@dataclass
class Lost:
    """A point no worker could finish (its workers kept dying); not recorded, so a resume runs it again."""

    task: PointTask
    error: str


class InProcess:
    """The points one after another in this process: for debugging (breakpoints, tracebacks)."""

    description = "in this process"

    def run(self, tasks: Iterable[PointTask], name: str) -> Iterator[PointResult | Lost]:
        for task in tasks:
            try:
                yield run_point(task)
            except PointInterrupted as exc:
                raise KeyboardInterrupt(str(exc)) from None


class OnDask:
    """The points as tasks of a Dask client, results as they complete."""

    def __init__(self, client, description: str):
        self.client, self.description = client, description

    def run(self, tasks: Iterable[PointTask], name: str) -> Iterator[PointResult | Lost]:
        from distributed import as_completed

        # Named keys: the dashboard shows which point is where, and a resubmitted point is the same task.
        futures = {self.client.submit(run_point, t, key=f"hil-point-{name}-{t.point.key}", retries=RETRIES): t
                   for t in tasks}
        try:
            for fut in as_completed(futures):
                try:
                    yield fut.result()
                except Exception as exc:  # KilledWorker: it took its workers down every time
                    yield salvage(futures[fut]) or Lost(futures[fut], f"{type(exc).__name__}: {exc}")
                finally:
                    fut.release()
        finally:
            self.client.cancel(list(futures))


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


@contextlib.contextmanager
def open_executor(workers: int | None = None, scheduler: str | None = None):
    """The executor for ``--workers``/``--scheduler``: a scheduler address (``tcp://host:8786``) or a
    scheduler file (written by ``dask scheduler --scheduler-file``) joins that cluster; otherwise
    ``workers`` 1 runs in this process and any other number (default: one per core) a LocalCluster."""
    if scheduler is None and workers == 1:
        yield InProcess()
        return
    from distributed import Client, LocalCluster

    if scheduler is not None:
        kw = {"scheduler_file": scheduler} if os.path.isfile(scheduler) else {"address": scheduler}
        with Client(timeout="20s", **kw) as client:
            yield OnDask(client, f"on {client.scheduler.address} ({len(client.scheduler_info()['workers'])} workers)")
        return
    import dask

    n = workers or default_workers()
    # Dask's statistical profiler samples every thread's stack each 10 ms under the GIL: on pure-Python runs
    # it made a point ~20 % slower (bench/bench_sweep.py). The nannies hand this config to their workers.
    with dask.config.set({"distributed.worker.profile.enabled": False}), \
            LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                         silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield OnDask(client, f"on a local Dask cluster of {n} worker processes")
