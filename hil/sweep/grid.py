"""A sweep's points: the parameter combinations times the seeds, each with a seed of its own.

A point's seed is a stable hash (BLAKE2b, not Python's salted ``hash()``) of the sweep's seed and the
point's coordinates, so it is the same on every machine, in every process and on every resume.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from typing import Any

import msgspec

from hil.scenario.loader import Loaded, sweep_points


class Point(msgspec.Struct, frozen=True, kw_only=True, omit_defaults=True):
    """One run of a sweep: its place in the grid, the values it sets and the seed it runs with."""

    index: int
    params: dict[str, Any]
    replicate: int
    seed: int
    #: The folder (and task) name, when not the index (``seed-5`` of ``hil run --seeds``).
    name: str = ""

    @property
    def key(self) -> str:
        """The point's folder name and task name: its name, or its index zero-padded."""
        return self.name or f"{self.index:04d}"


def point_seed(sweep_seed: int, params: dict[str, Any], replicate: int) -> int:
    """A 32-bit seed from the sweep's seed and the point's coordinates (order of ``params`` does not matter)."""
    coords = json.dumps([sweep_seed, sorted(params.items()), replicate], separators=(",", ":"), default=str)
    return int.from_bytes(hashlib.blake2b(coords.encode(), digest_size=4).digest(), "big")


def seed_points(seeds: Sequence[int], params: Sequence[Mapping[str, Any]] = ({},)) -> list[Point]:
    """One point a seed for each ``params`` combination (scenario path -> value, as ``--set``), the seeds of
    one combination together, each run with that very seed (seed K is ``hil run --seed K``). One combination:
    the points are named ``seed-K`` (``hil run --seeds``' folders)."""
    one = len(params) == 1
    return [Point(index=i, params=dict(values), replicate=rep, seed=int(s), name=f"seed-{int(s)}" if one else "")
            for i, (values, rep, s) in enumerate((v, rep, s) for v in params for rep, s in enumerate(seeds))]


def parse_seeds(text: str) -> list[int]:
    """``--seeds``: ``50`` (seeds 1 to 50), ``1-50``, ``3,7,9`` or a mix (``1-10,20``); ascending, each once."""
    seeds: set[int] = set()
    text = str(text).strip()
    try:
        if text.isdigit():
            seeds.update(range(1, int(text) + 1))
        else:
            for part in text.split(","):
                lo, dash, hi = part.strip().partition("-")
                first, last = int(lo), int(hi) if dash else int(lo)
                if first < 0 or last < first:
                    raise ValueError
                seeds.update(range(first, last + 1))
    except ValueError:
        raise ValueError(f"--seeds takes a count (50), a range (1-50) or a list (3,7,9), got {text!r}") from None
    if not seeds:
        raise ValueError(f"--seeds: no seeds in {text!r}")
    if len(seeds) > 10_000:
        raise ValueError(f"--seeds: at most 10,000 seeds, got {len(seeds):,}")
    return sorted(seeds)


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
