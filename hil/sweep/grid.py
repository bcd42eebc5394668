"""A sweep's points: the parameter combinations times the seeds, each with a seed of its own.

A point's seed is a stable hash (BLAKE2b, not Python's salted ``hash()``) of the sweep's seed and the
point's coordinates, so it is the same on every machine, in every process and on every resume.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import msgspec

from hil.scenario.loader import Loaded, sweep_points


class Point(msgspec.Struct, frozen=True, kw_only=True):
    """One run of a sweep: its place in the grid, the values it sets and the seed it runs with."""

    index: int
    params: dict[str, Any]
    replicate: int
    seed: int

    @property
    def key(self) -> str:
        """The point's folder name and task name: its index, zero-padded."""
        return f"{self.index:04d}"


def point_seed(sweep_seed: int, params: dict[str, Any], replicate: int) -> int:
    """A 32-bit seed from the sweep's seed and the point's coordinates (order of ``params`` does not matter)."""
    coords = json.dumps([sweep_seed, sorted(params.items()), replicate], separators=(",", ":"), default=str)
    return int.from_bytes(hashlib.blake2b(coords.encode(), digest_size=4).digest(), "big")


def expand(loaded: Loaded) -> list[Point]:
    """Every point, combinations in the sweep's order and each combination's seeds together. A sweep that
    sets ``seed`` itself runs with the seed it sets."""
    spec, base = loaded.sweep, loaded.scenario.seed
    points = []
    for params in sweep_points(loaded):
        for rep in range(spec.seeds):
            seed = params["seed"] if "seed" in params else point_seed(base, params, rep)
            points.append(Point(index=len(points), params=params, replicate=rep, seed=int(seed)))
    return points
