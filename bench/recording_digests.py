"""SHA-256 of the recording of every shipped single-run scenario, to prove a refactor changes no byte.

    python bench/recording_digests.py [--layout inproc|procs] [--only NAME ...] [--check FILE] > digests.json

The output holds the digests and the environment they were made in (Python, numpy, scipy, fmpy, ...,
the C compiler that built the FMUs): the same code gives other bytes with another numerical library or
compiler, so ``--check`` against a file from another environment says so and exits 3 (not comparable)
instead of reporting changes. tests/test_recordings_unchanged.py checks a representative set against
tests/data/recording_digests.json; a change that is meant to alter a recording regenerates that file
(``--only NAME ... --update tests/data/recording_digests.json``) and says why in its commit.

Each scenario runs in virtual time with its own seed and duration (x3d_gcs, which waits for a ground
station for 600 s, is cut to 20 s); a scenario with a ``sweep:`` of its own (flower.yaml) gets one digest
over its points' recordings. ``--check FILE`` compares with an earlier output and exits 1 naming
every scenario whose recording changed. Scenarios that need hardware or a real-time clock are skipped.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# Hardware or serial lines, a rig file, and the sweeps whose points are shipped single runs already (``hil
# run`` of flower.yaml is one run, so it stays).
SKIP = {"x3d_hover_serial", "can/motor_speed_slcan", "rigs/bench-socketcan", "sweeps/pid_gains",
        "force_feedback/experiment"}
SETS = {"x3d_gcs": ["duration=20s"]}


LIBRARIES = ("numpy", "scipy", "fmpy", "pymavlink", "cantools", "python-can", "msgspec", "mcap", "control",
             "filterpy", "ruckig", "eclipse-zenoh")


def environment() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    env = {"python": platform.python_version(), "machine": platform.machine()}
    for lib in LIBRARIES:
        try:
            env[lib] = version(lib)
        except PackageNotFoundError:
            env[lib] = "missing"
    cc = shutil.which("cc") or shutil.which("gcc")
    env["cc"] = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.splitlines()[0] if cc else "none"
    return env


def scenarios() -> list[str]:
    names = []
    for path in sorted((ROOT / "scenarios").rglob("*.yaml")):
        name = str(path.relative_to(ROOT / "scenarios").with_suffix(""))
        if name not in SKIP and not name.startswith("fragments/"):  # (parts that scenarios include)
            names.append(name)
    return names


def digest(name: str, layout: str, library: str | None = None) -> tuple[str, str]:
    env = {**os.environ, "HIL_RECORDING_LIBRARY": library} if library else None
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "hil.cli", "run", str(ROOT / "scenarios" / f"{name}.yaml"), "-q",
               "--layout", layout, "--out", tmp, "--clock", "virtual"]
        for s in SETS.get(name, []):
            cmd += ["--set", s]
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
        rec = Path(tmp) / "recording.mcap"
        print(f"{name}: exit {proc.returncode}", file=sys.stderr)
        points = sorted(Path(tmp).glob("points/*/recording.mcap"))
        if not rec.exists() and points:  # a scenario with its own sweep: one digest over its points' recordings
            h = hashlib.sha256()
            for p in points:
                h.update(p.parent.name.encode() + hashlib.sha256(p.read_bytes()).digest())
            return name, h.hexdigest()
        if not rec.exists():
            return name, f"no recording (exit {proc.returncode}): {proc.stderr.strip()[-200:]}"
        return name, hashlib.sha256(rec.read_bytes()).hexdigest()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--layout", default="inproc", choices=["inproc", "procs"])
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--check", type=Path, help="compare with an earlier output; exit 1 if a recording changed")
    ap.add_argument("--update", type=Path, help="write these scenarios' digests into an earlier output")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--library", help="the writer's name in each file's Header instead of hil's (the Foxglove SDK's "
                    "'foxglove-sdk-python/0.30.3 mcap-rust/0.26.0' gives the files that SDK wrote: the writers' "
                    "equivalence check against digests made with it)")
    a = ap.parse_args()
    names = a.only or scenarios()
    with ThreadPoolExecutor(a.jobs) as pool:
        got = dict(pool.map(lambda n: digest(n, a.layout, a.library), names))
    if a.update:
        old = json.loads(a.update.read_text()) if a.update.exists() else {}
        old = {"environment": environment(), "digests": {**old.get("digests", {}), **got}}
        a.update.write_text(json.dumps(old, indent=1, sort_keys=True) + "\n")
        return 0
    if not a.check:
        json.dump({"environment": environment(), "digests": got}, sys.stdout, indent=1, sort_keys=True)
        print()
        return 0
    want = json.loads(a.check.read_text())
    if "digests" in want:  # (a bare {name: digest} file is compared as it is)
        here = environment()
        differ = {k: (v, here.get(k)) for k, v in want["environment"].items() if here.get(k) != v}
        if differ:
            print("not comparable: made with " + ", ".join(f"{k} {v}, here {h}" for k, (v, h) in differ.items()))
            return 3
        want = want["digests"]
    changed = [n for n in names if want.get(n) != got[n]]
    for n in names:
        print(f"{'CHANGED' if n in changed else 'same   '} {n}  {got[n][:16]}  (was {str(want.get(n))[:16]})")
    return 1 if changed else 0


if __name__ == "__main__":
    sys.exit(main())
