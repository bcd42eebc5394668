"""A paper beside our runs: one mechanism for every seed paper (``hil report <paper> [RUN...]``).

Each paper is a system's module (``hil/systems/<paper>/report.py``) registered in the ``hil.reports``
entry-point group (``name = "package.module:write_report"``, :func:`papers`), with
``write_report(run_dirs, out_dir) -> Path`` and ``SCENARIOS`` (the folder ``hil report`` runs when no run
folder is given). The paper's numbers live verbatim in its package's ``data/<file>.json`` with their
``"source"`` (:func:`paper_data`); ours are computed from the runs' recordings. The shared parts are here:
the side-by-side table (:class:`Row`, :func:`comparison_table`) and writing the Markdown. Paper values
are targets put beside ours, never results.

Ours is normally a value per seed (``hil report --seeds N`` runs each scenario on seeds 1..N): the row shows
the mean ± its 95 % Student-t interval and the range, and says whether the paper's number is "within" that
interval or the interval lies "above" or "below" it (:meth:`Row.verdict`), so a match is not one lucky draw.
Per-seed rows of the same table are folded into such rows by :func:`merge_rows`.
"""

from __future__ import annotations

import importlib
import json
from importlib.metadata import entry_points
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from types import ModuleType

import numpy as np

from hil.checks.stats import mean_interval

def papers() -> dict[str, str]:
    """Report name -> ``module:function`` writing it, as the installed packages register them (group
    ``hil.reports``): a new paper adds one entry point and one module, the framework names none."""
    return dict(sorted((ep.name, ep.value) for ep in entry_points(group="hil.reports")))


def paper_module(name: str) -> ModuleType:
    """The module of a registered paper; KeyError lists the papers there are."""
    known = papers()
    if name not in known:
        raise KeyError(f"no paper report {name!r}; there are: {', '.join(known) or 'none installed'}")
    return importlib.import_module(known[name].partition(":")[0])


def write_paper_report(name: str, run_dirs: list[str | Path], out_dir: str | Path) -> Path:
    """Write paper ``name``'s report of ``run_dirs`` into ``out_dir``; returns the Markdown file's path."""
    module = paper_module(name)
    return getattr(module, papers()[name].partition(":")[2])(run_dirs, out_dir)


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


def paper_data(file: str, package: str) -> dict:
    """A paper's tables as shipped in its system's package (``<package>/data/<file>.json``; a report passes
    its ``__package__``); each must say where it is from."""
    name = file if file.endswith(".json") else f"{file}.json"
    data = json.loads(files(package).joinpath("data", name).read_text(encoding="utf-8"))
    if not data.get("source"):
        raise ValueError(f"{package.replace('.', '/')}/data/{name}: a paper's data must carry its 'source'")
    return data


@dataclass
class Row:
    """One quantity of the side-by-side table: the paper's value beside ours.

    ``label`` is a string or a tuple (one string per leading column). A value is a number, a string
    printed as it is (e.g. "never"), or None (not given); ours may also be a list, one value per seed.
    ``diff`` says how the two are compared: ``percent`` of the paper's, ``points`` (for quantities that are
    already percentages), ``abs`` (ours − paper's, in ``unit``) or ``none``; over seeds, of ours' mean.
    """

    label: str | tuple[str, ...]
    paper: float | str | None
    ours: float | str | None | list[float]
    unit: str = ""
    note: str = ""
    diff: str = "percent"
    digits: str = ".3g"

    @property
    def seeds(self) -> bool:
        return isinstance(self.ours, list)

    @property
    def mean(self) -> float | str | None:
        """Ours as one number: the value, or the mean over seeds (inf when a seed's is inf)."""
        if not self.seeds:
            return self.ours
        return float(np.mean(self.ours)) if self.ours else None

    def cells(self) -> list[str]:
        labels = list(self.label) if isinstance(self.label, tuple) else [self.label]
        return labels + [self._value(self.paper, "g"), self._ours(), self.difference(), self.note]

    def _ours(self) -> str:
        if not self.seeds:
            return self._value(self.ours, self.digits)
        x = np.asarray(self.ours, dtype=float)
        if x.size == 0:
            return "—"
        if x.size == 1 or not np.all(np.isfinite(x)):
            never = int(np.sum(np.isinf(x)))
            return (self._value(float(x[0]), self.digits) + " (1 seed)" if x.size == 1 else
                    f"never in {never} of {x.size} seeds" + (
                        f"; else {self._num(float(np.min(x[np.isfinite(x)])))}–{self._value(float(np.max(x[np.isfinite(x)])), self.digits)}"
                        if never < x.size else ""))
        m, lo, hi = mean_interval(x)
        return (f"{self._num(m)} ± {self._num((hi - lo) / 2)}" + (f" {self.unit}" if self.unit else "")
                + f" (range {self._num(float(x.min()))}–{self._num(float(x.max()))}, {x.size} seeds)")

    def _num(self, v: float) -> str:
        return f"{v:{self.digits}}"

    def verdict(self) -> str:
        """Over seeds: the paper's number "within" ours' 95 % interval of the mean, or the interval "above"
        or "below" it; "—" for one value, a missing one or a run that never got there."""
        if not self.seeds or not isinstance(self.paper, (int, float)) or len(self.ours) < 2:
            return "—"
        x = np.asarray(self.ours, dtype=float)
        if not np.all(np.isfinite(x)) or not math.isfinite(self.paper):
            return "—"
        _, lo, hi = mean_interval(x)
        return "within" if lo <= self.paper <= hi else ("above" if lo > self.paper else "below")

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
        a, b = self.mean, self.paper
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (a, b)) or self.diff == "none":
            return "—"
        if self.diff == "points":
            return f"{a - b:+.3g} pt"
        if self.diff == "abs":
            return f"{a - b:+.3g}" + (f" {self.unit}" if self.unit else "")
        if b == 0:
            return "—"
        return f"{100 * (a - b) / b:+.0f} %"


def merge_rows(per_seed: Sequence[Sequence[Row]]) -> list[Row]:
    """One run's rows per seed (the same quantities in the same order) -> rows of ours over the seeds. A note
    every seed has differently is the first seed's (said so); one only some seeds have says so."""
    if not per_seed:
        return []
    first = per_seed[0]
    if any(len(rows) != len(first) or [r.label for r in rows] != [r.label for r in first] for rows in per_seed):
        raise ValueError("merge_rows: the seeds' rows differ (not runs of the same scenario)")
    out = []
    for i, row in enumerate(first):
        values = [rows[i].ours for rows in per_seed]
        if not all(isinstance(v, (int, float)) for v in values):  # a string (or none): as the first seed has it
            out.append(row)
            continue
        notes = list(dict.fromkeys(rows[i].note for rows in per_seed))
        note = (notes[0] if len(notes) == 1 else f"seed 1: {row.note}" if all(notes)
                else "; ".join(n for n in notes if n) + " (some seeds)")
        out.append(Row(row.label, row.paper, [float(v) for v in values], row.unit, note, row.diff, row.digits))
    return out


def comparison_table(rows: list[Row], first: str | tuple[str, ...] = "Quantity") -> list[str]:
    """Markdown lines: the leading column(s) ``first``, then Paper | Ours | Difference | Note; with rows over
    seeds, ours is "mean ± 95 % (range, seeds)" and a column "Ours vs paper (95 %)" gives the verdict."""
    seeds = any(r.seeds for r in rows)
    heads = (list(first) if isinstance(first, tuple) else [first]) + ["Paper", "Ours", "Difference"]
    heads += ["Ours vs paper (95 %)", "Note"] if seeds else ["Note"]
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for r in rows:
        cells = r.cells()
        if seeds:
            cells.insert(len(cells) - 1, r.verdict())
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def write_markdown(path: str | Path, lines: list[str]) -> Path:
    """The report's Markdown file (its folder made), ending in one newline."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines).rstrip() + "\n", encoding="utf-8")
    return path
