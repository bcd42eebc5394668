"""A sweep's manifest in its output folder: what the sweep is (``sweep.json``) and every finished point
(``points.jsonl``, one line appended as each result arrives), so an interrupted sweep resumes where it was.
"""

from __future__ import annotations

import hashlib
import json
import os
from typing import Any

import msgspec

from hil.sweep.grid import Point
from hil.sweep.point import PointResult

SWEEP_FILE, POINTS_FILE = "sweep.json", "points.jsonl"


class ManifestError(Exception):
    """The folder holds another sweep (or none) — resuming it would mix results."""


def fingerprint(document: dict[str, Any], points: list[Point]) -> str:
    """What makes two sweeps the same: the resolved document and every point with its seed."""
    text = msgspec.json.encode([document, points], order="sorted")
    return hashlib.sha256(text).hexdigest()[:16]


class Manifest:
    def __init__(self, out_dir: str):
        self.out_dir = out_dir
        self.sweep_path = os.path.join(out_dir, SWEEP_FILE)
        self.points_path = os.path.join(out_dir, POINTS_FILE)

    def create(self, scenario_file: str, fp: str, points: list[Point], runs: str) -> None:
        os.makedirs(self.out_dir, exist_ok=True)
        meta = {"scenario": scenario_file, "fingerprint": fp, "runs": runs, "points": len(points)}
        with open(self.sweep_path, "w") as f:
            json.dump(meta, f, indent=1)
        open(self.points_path, "w").close()

    def runs(self) -> str | None:
        """Where the sweep in this folder put its run folders (None if there is none)."""
        if not os.path.exists(self.sweep_path):
            return None
        with open(self.sweep_path) as f:
            return json.load(f).get("runs")

    def resume(self, fp: str) -> dict[int, PointResult]:
        """The finished points of the sweep in this folder; ManifestError if it is not this sweep."""
        if not os.path.exists(self.sweep_path):
            raise ManifestError(f"{self.out_dir} holds no sweep to resume (no {SWEEP_FILE})")
        with open(self.sweep_path) as f:
            meta = json.load(f)
        if meta.get("fingerprint") != fp:
            raise ManifestError(f"{self.out_dir} holds another sweep ({meta.get('scenario')}): the scenario, its "
                                "overrides or its points changed since; start a new one with --out")
        done: dict[int, PointResult] = {}
        good: list[bytes] = []
        if os.path.exists(self.points_path):
            with open(self.points_path, "rb") as f:
                for line in f:
                    try:  # stdlib json: it keeps inf (a metric "never reached"), which JSON proper cannot
                        r = msgspec.convert(json.loads(line), PointResult)
                    except (ValueError, msgspec.ValidationError):
                        continue  # the last line of an interrupted write
                    done[r.point.index] = r
                    good.append(line.rstrip(b"\n") + b"\n")
        # Without the torn line: the next result must start a line of its own.
        with open(self.points_path, "wb") as f:
            f.writelines(good)
        return done

    def append(self, result: PointResult) -> None:
        with open(self.points_path, "ab") as f:
            f.write(json.dumps(msgspec.to_builtins(result)).encode() + b"\n")
            f.flush()
            os.fsync(f.fileno())
