"""One point of a sweep, run where a worker is: the scenario with the point's values, in virtual time,
into its own run folder; what comes back is small (verdicts, metrics, the recording's digest).

This module is what a Dask worker imports: it must not import the CLI, and every run closes its Zenoh
session before it returns (``hil.runner.run`` does, in a ``with``).
"""

from __future__ import annotations

import copy
import hashlib
import os
import shutil
import socket
import tempfile
import time
from typing import Any

import msgspec

from hil.checks import CheckResult
from hil.runner.run import FAULT, INTERRUPTED, INVALID, run
from hil.scenario.errors import ScenarioError
from hil.scenario.loader import apply_override, validate
from hil.sweep.grid import Point


class PointTask(msgspec.Struct, frozen=True, kw_only=True):
    """What a worker needs: the resolved document (overrides applied, before the point's values), the file
    it came from (relative paths in it are resolved from there), the point, and where its folder goes."""

    document: dict[str, Any]
    file: str
    point: Point
    #: A local (or shared) folder the run writes into, or an fsspec URL its folder is uploaded to.
    runs: str


class PointResult(msgspec.Struct, kw_only=True):
    point: Point
    exit_code: int
    results: list[CheckResult] = []
    error: str | None = None
    #: Where the run's folder is (a path on ``host``'s machine, or the URL it was uploaded to).
    run_dir: str | None = None
    #: SHA-256 of the run's recording.mcap (the same sweep gives the same digests in every layout).
    digest: str | None = None
    #: Wall seconds of the run itself, and of the whole point on the worker (set-up, checks, reports, upload).
    wall_s: float = 0.0
    task_s: float = 0.0
    host: str = ""  # host:pid of the process that ran it

    @property
    def params(self) -> dict[str, Any]:
        return self.point.params

    @property
    def replicate(self) -> int:
        return self.point.replicate

    @property
    def seed(self) -> int:
        return self.point.seed

    @property
    def metrics(self) -> dict[str, float | None]:
        """Check name -> its value (the metric it measured)."""
        return {r.name: r.value for r in self.results}


class PointInterrupted(Exception):
    """The point's run was interrupted (Ctrl-C, SIGTERM): not a result. Dask retries it elsewhere; in this
    process the sweep stops, and a resume runs the point again."""


def is_url(runs: str) -> bool:
    return "://" in runs


def _digest(path: str) -> str | None:
    if not os.path.exists(path):
        return None
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _upload(local: str, url: str) -> None:
    import fsspec

    fs, root = fsspec.core.url_to_fs(url)
    fs.makedirs(root, exist_ok=True)
    for name in sorted(os.listdir(local)):
        fs.put(os.path.join(local, name), f"{root.rstrip('/')}/{name}", recursive=True)


def salvage(task: PointTask) -> PointResult | None:
    """The fault of a point whose worker died in it, as its run folder records it, or None (then the point
    is lost, and a resume runs it again). A node wedged in a C call cannot be interrupted off the main
    thread: the watchdog's last resort writes the run's outputs, error.log naming the node, then ends the
    worker's process (hil.engine.watchdog)."""
    if is_url(task.runs):
        return None
    dest = f"{task.runs.rstrip('/')}/{task.point.key}"
    try:
        with open(os.path.join(dest, "error.log"), encoding="utf-8") as f:
            lines = [line.strip() for line in f if line.strip()]
    except OSError:
        return None
    if not lines:
        return None
    return PointResult(point=task.point, exit_code=FAULT, error=f"{lines[-1]} (its worker process was ended)",
                       run_dir=dest, digest=_digest(os.path.join(dest, "recording.mcap")))


def run_point(task: PointTask) -> PointResult:
    """Run one point. A fault or an invalid value is a result (the sweep goes on), never an exception."""
    point = task.point
    t0 = time.perf_counter()
    host = f"{socket.gethostname()}:{os.getpid()}"  # which worker process ran it
    url = is_url(task.runs)
    dest = f"{task.runs.rstrip('/')}/{point.key}"
    out_dir = tempfile.mkdtemp(prefix=f"hil-point-{point.key}-") if url else dest
    try:
        doc = copy.deepcopy(task.document)
        doc.pop("sweep", None)
        for path, value in point.params.items():
            apply_override(doc, path, value)
        loaded = validate(doc, file=task.file)
        res = run(loaded, seed=point.seed, out_dir=out_dir, run_id=f"{loaded.scenario.name}-{point.key}")
        if res.exit_code == INTERRUPTED:
            raise PointInterrupted(res.error)
        result = PointResult(point=point, exit_code=res.exit_code, results=res.results, error=res.error,
                             run_dir=dest, digest=_digest(os.path.join(out_dir, "recording.mcap")),
                             wall_s=res.wall_s, host=host)
        if url:
            _upload(out_dir, dest)
        result.task_s = time.perf_counter() - t0
        return result
    except PointInterrupted:
        raise
    except ScenarioError as exc:
        return PointResult(point=point, exit_code=INVALID, error=str(exc), host=host)
    except Exception as exc:  # a bug in a node type or a driver: this point faults, the sweep goes on
        return PointResult(point=point, exit_code=FAULT, error=f"{type(exc).__name__}: {exc}", host=host,
                           run_dir=None if url else dest)
    finally:
        if url:
            shutil.rmtree(out_dir, ignore_errors=True)
