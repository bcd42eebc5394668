"""Scenarios in other formats: ``hil run SYSTEM.ssp`` runs what ``hil import ssp`` would have written.

A package registers a converter for a file suffix in the entry-point group ``hil.scenario_formats``
(hil's own: ``ssp = "hil.drivers.fmu.ssp:scenario_file"``): a function that takes the file's path and
returns the path of a scenario YAML made from it (which the loader then reads like any other; its relative
paths are the converted file's). A file it cannot convert raises an exception with an ``.what`` (the
message) and optionally ``.file`` and ``.line``: an invalid scenario (exit 2) at that place. The core knows
no format: it looks the suffix up, nothing more.
"""

from __future__ import annotations

from importlib.metadata import entry_points
from pathlib import Path

from .errors import ScenarioError

ENTRY_GROUP = "hil.scenario_formats"


def converters() -> dict[str, str]:
    """suffix (without the dot) -> ``module:function`` of every registered converter."""
    return {ep.name: ep.value for ep in entry_points(group=ENTRY_GROUP)}


def scenario_file(path: str | Path) -> str | Path:
    """``path`` itself for a YAML scenario (or any suffix no converter claims); else the converted scenario."""
    suffix = Path(path).suffix.lstrip(".").lower()
    if suffix in ("", "yaml", "yml"):
        return path
    found = [ep for ep in entry_points(group=ENTRY_GROUP) if ep.name == suffix]
    if not found:
        return path
    convert = found[0].load()
    try:
        return convert(str(path))
    except OSError as exc:
        raise ScenarioError(f"cannot read it: {exc.strerror or exc}", file=str(path)) from None
    except Exception as exc:
        what = getattr(exc, "what", None)
        if what is None:
            raise
        raise ScenarioError(what, file=getattr(exc, "file", None) or str(path), line=getattr(exc, "line", None)) from None
