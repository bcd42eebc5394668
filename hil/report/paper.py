"""A paper beside our runs: one mechanism for every seed paper (``hil report <paper> [RUN...]``).

Each paper is one module ``hil/report/papers/<name>.py`` registered in :data:`PAPERS`, with
``write_report(run_dirs, out_dir) -> Path`` and ``SCENARIOS`` (the folder ``hil report`` runs when no run
folder is given). The paper's numbers live verbatim in ``hil/report/data/<file>.json`` with their
``"source"`` (:func:`paper_data`); ours are computed from the runs' recordings. The shared parts are here:
the side-by-side table (:class:`Row`, :func:`comparison_table`) and writing the Markdown. Paper values
are targets put beside ours, never results.
"""

from __future__ import annotations

import importlib
import json
import math
from collections.abc import Iterable
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from types import ModuleType

#: Report name -> ``module:function`` writing it. A new paper adds one line and one module.
PAPERS: dict[str, str] = {
    "x3d": "hil.report.papers.x3d:write_report",
    "odometry": "hil.report.papers.odometry:write_report",
    "omni": "hil.report.papers.omni:write_report",
    "force_feedback": "hil.report.papers.force_feedback:write_report",
}


def paper_module(name: str) -> ModuleType:
    """The module of a registered paper; KeyError lists the papers there are."""
    if name not in PAPERS:
        raise KeyError(f"no paper report {name!r}; there are: {', '.join(sorted(PAPERS))}")
    return importlib.import_module(PAPERS[name].partition(":")[0])


def write_paper_report(name: str, run_dirs: list[str | Path], out_dir: str | Path) -> Path:
    """Write paper ``name``'s report of ``run_dirs`` into ``out_dir``; returns the Markdown file's path."""
    module = paper_module(name)
    return getattr(module, PAPERS[name].partition(":")[2])(run_dirs, out_dir)


def run_folders(paths: Iterable[str | Path]) -> list[Path]:
    """Run folders: each path that holds a recording, else every run folder below it (a sweep's points)."""
    out = []
    for p in map(Path, paths):
        if (p / "recording.mcap").exists():
            out.append(p)
        elif p.is_dir():
            out.extend(sorted(r.parent for r in p.glob("**/recording.mcap")))
        else:
            raise ValueError(f"{p}: no such run folder")
    return out


def read_scenario(run_dir: str | Path) -> dict:
    """A run folder's resolved ``scenario.yaml``; ValueError when the folder is not a run's. Read with libyaml
    where it is there: a report may read hundreds (ruamel's pure-Python loader is about 10x slower)."""
    import yaml

    path = Path(run_dir)
    scen = path / "scenario.yaml"
    if not scen.is_file() or not (path / "recording.mcap").is_file():
        raise ValueError(f"{path}: not a run folder (needs scenario.yaml and recording.mcap)")
    return yaml.load(scen.read_text(encoding="utf-8"), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))


def paper_data(file: str) -> dict:
    """A paper's tables as shipped (``hil/report/data/<file>.json``); each must say where it is from."""
    name = file if file.endswith(".json") else f"{file}.json"
    data = json.loads(files("hil.report").joinpath("data", name).read_text(encoding="utf-8"))
    if not data.get("source"):
        raise ValueError(f"hil/report/data/{name}: a paper's data must carry its 'source'")
    return data


@dataclass
class Row:
    """One quantity of the side-by-side table: the paper's value beside ours.

    ``label`` is a string or a tuple (one string per leading column). A value is a number, a string
    printed as it is (e.g. "never"), or None (not given). ``diff`` says how the two are compared:
    ``percent`` of the paper's, ``points`` (for quantities that are already percentages), ``abs`` (ours −
    paper's, in ``unit``) or ``none``.
    """

    label: str | tuple[str, ...]
    paper: float | str | None
    ours: float | str | None
    unit: str = ""
    note: str = ""
    diff: str = "percent"
    digits: str = ".3g"

    def cells(self) -> list[str]:
        labels = list(self.label) if isinstance(self.label, tuple) else [self.label]
        return labels + [self._value(self.paper, "g"), self._value(self.ours, self.digits), self.difference(),
                         self.note]

    def _value(self, v, digits: str) -> str:
        if v is None:
            return "—"
        if isinstance(v, str):
            return v
        if math.isinf(v):
            return "never" if v > 0 else "−∞"
        return f"{v:{digits}}" + (f" {self.unit}" if self.unit else "")

    def difference(self) -> str:
        """Ours against the paper's, as ``diff`` says; "—" where either is missing or not a number."""
        a, b = self.ours, self.paper
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (a, b)) or self.diff == "none":
            return "—"
        if self.diff == "points":
            return f"{a - b:+.3g} pt"
        if self.diff == "abs":
            return f"{a - b:+.3g}" + (f" {self.unit}" if self.unit else "")
        if b == 0:
            return "—"
        return f"{100 * (a - b) / b:+.0f} %"


def comparison_table(rows: list[Row], first: str | tuple[str, ...] = "Quantity") -> list[str]:
    """Markdown lines: the leading column(s) ``first``, then Paper | Ours | Difference | Note."""
    heads = (list(first) if isinstance(first, tuple) else [first]) + ["Paper", "Ours", "Difference", "Note"]
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    lines += ["| " + " | ".join(r.cells()) + " |" for r in rows]
    return lines


def write_markdown(path: str | Path, lines: list[str]) -> Path:
    """The report's Markdown file (its folder made), ending in one newline."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines).rstrip() + "\n", encoding="utf-8")
    return path
