"""hil's example scenarios, shipped in the wheel as ``hil.examples`` (package data), so that a pip user
has something to run: ``hil run example:motor_speed_pid``, ``hil list`` names them, ``hil init DIR``
copies a starter set into a folder of one's own.

In the source tree this folder is ``scenarios/``; pyproject maps it under hil as the FMU sources are.
"""

from __future__ import annotations

import shutil
from importlib.resources import files
from pathlib import Path

#: What ``hil init`` copies: the default CAN slice, an FMU plant, the X3D with a ground station, a sweep,
#: a rig file for real hardware, and the README that explains them.
STARTER = ("README.md", "motor_speed_pid.yaml", "motor_speed_pid_fmu.yaml", "x3d_gcs.yaml",
           "sweeps/pid_gains.yaml", "rigs/bench-socketcan.yaml")

PREFIX = "example:"


def folder() -> Path:
    """Where the examples are (inside the installed package, or scenarios/ of a checkout)."""
    return Path(str(files(__name__)))


def names() -> list[str]:
    """Every example scenario, as ``hil run example:NAME`` takes it (its path without .yaml)."""
    root = folder()
    return sorted(p.relative_to(root).with_suffix("").as_posix() for p in root.rglob("*.yaml")
                  if not {"rigs", "fragments"} & set(p.relative_to(root).parts))  # (parts, not scenarios)


def resolve(name: str) -> Path:
    """``example:NAME`` (or ``NAME``) -> the example's file; LookupError naming the examples otherwise."""
    name = name.removeprefix(PREFIX).removesuffix(".yaml")
    path = folder() / f"{name}.yaml"
    if name not in names():
        raise LookupError(f"no example {name!r} (hil list scenarios names them, e.g. example:motor_speed_pid)")
    return path


def copy_starter(dest: str | Path, *, force: bool = False) -> list[Path]:
    """Copy the starter set into ``dest`` (made if missing); FileExistsError for a file already there
    unless ``force``. Returns the files written."""
    root, dest = folder(), Path(dest)
    targets = [(root / rel, dest / rel) for rel in STARTER]
    clash = [str(t) for _, t in targets if t.exists()]
    if clash and not force:
        raise FileExistsError(f"{', '.join(clash)} already exist (--force overwrites them)")
    for src, target in targets:
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, target)
    return [t for _, t in targets]
