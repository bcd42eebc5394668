"""One scenario over many seeds (and, optionally, values of its parameters): the runs the paper reports and
the seed table (``bench/seed_table.py``) judge a scenario on, on the sweep's executors (in this process, a
Dask LocalCluster, an existing cluster: :func:`hil.sweep.cluster.open_executor`).

Each run is a sweep point whose ``seed`` is set, so seed ``s`` here is exactly ``hil run SCENARIO --seed s``
(a sweep's own points draw hashed seeds instead). Results come back in the order asked for.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hil.runner.run import FAULT
from hil.scenario.loader import load
from hil.sweep.cluster import Lost, open_executor
from hil.sweep.grid import Point
from hil.sweep.point import PointResult, PointTask


def seed_points(seeds: Sequence[int], params: Sequence[Mapping[str, Any]] = ({},)) -> list[Point]:
    """Every ``params`` combination times every seed, the seeds of one combination together."""
    points = []
    for values in params:
        for rep, seed in enumerate(seeds):
            points.append(Point(index=len(points), params={**values, "seed": int(seed)}, replicate=rep, seed=int(seed)))
    return points


def run_seeds(scenario: str | Path, seeds: Sequence[int], out_dir: str | Path, *,
              params: Sequence[Mapping[str, Any]] = ({},), workers: int | None = None,
              scheduler: str | None = None) -> list[PointResult]:
    """Run ``scenario`` at each seed (for each ``params`` combination: scenario path -> value, as ``--set``)
    into ``out_dir/<index>``; a run no worker could finish comes back as a fault naming why."""
    loaded = load(str(scenario))
    runs = os.path.abspath(out_dir)
    tasks = [PointTask(document=loaded.document, file=os.path.abspath(loaded.file), point=p, runs=runs)
             for p in seed_points(seeds, params)]
    out: dict[int, PointResult] = {}
    with open_executor(workers, scheduler) as executor:
        for r in executor.run(tasks, f"{loaded.scenario.name}-seeds"):
            if isinstance(r, Lost):
                r = PointResult(point=r.task.point, exit_code=FAULT, error=f"lost: {r.error}")
            out[r.point.index] = r
    return [out[i] for i in sorted(out)]
