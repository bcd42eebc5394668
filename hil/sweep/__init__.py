"""Sweeps and Monte Carlo: a scenario's grid of points (parameters × seeds), each an independent
virtual-time run, in this process, on an embedded Dask LocalCluster, or on an existing Dask cluster."""

from hil.sweep.grid import Point, expand, point_seed
from hil.sweep.manifest import ManifestError
from hil.sweep.point import PointResult, PointTask, run_point
from hil.sweep.sweep import SweepResult, run_sweep

__all__ = ["ManifestError", "Point", "PointResult", "PointTask", "SweepResult", "expand", "point_seed",
           "run_point", "run_sweep"]
