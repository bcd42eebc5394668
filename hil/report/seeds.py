"""The merged report of ``hil run --seeds``: each check's statistical verdict (pass count, pass rate with its
Clopper-Pearson interval, the value's distribution, the worst seed and the command that reproduces it
alone), every seed's run, a JUnit file with one testcase a check carrying the verdict, and the terminal table."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from os import PathLike
from pathlib import Path
from typing import Any

import xml.etree.ElementTree as ET
from rich.console import Console
from rich.table import Table
from rich.text import Text

from hil.checks import fmt_value
from hil.checks.montecarlo import FAIL, INCONCLUSIVE, PASS, SeedsVerdict, overall

from .junit import _clean
from .markdown import _table
from .table import EXIT_STATUS

_STYLE = {PASS: "bold green", FAIL: "bold red", INCONCLUSIVE: "bold yellow"}


def _short(x: float | None, unit: str) -> str:
    """A table's value: four significant digits (the details keep six)."""
    if x is None or unit == "s" or not math.isfinite(x):
        return fmt_value(x, unit)
    return f"{x:.4g}" + (f" {unit}" if unit else "")


def _dist(v: SeedsVerdict) -> list[str]:
    d = v.values
    if d is None:
        return ["—"] * 4
    return [_short(x, v.unit) for x in (d.mean, d.p5, d.p50, d.p95)]


def _rate(v: SeedsVerdict) -> str:
    return f"{v.passed}/{v.runs} [{v.rate_low * 100:.1f}, {v.rate_high * 100:.1f}] %"


def _worst(v: SeedsVerdict) -> str:
    return f"{_short(v.worst_value, v.unit)} (seed {v.worst_seed})"


def verdict_rows(items: Sequence[tuple[str | None, SeedsVerdict]]) -> tuple[list[str], list[list[str]]]:
    """Markdown header and rows: one a check (``items``: (combination or None, verdict))."""
    combos = any(c is not None for c, _ in items)
    header = [*(["combination"] if combos else []), "check", "verdict", "rule", "passed [interval]", "mean", "p5",
              "p50", "p95", "worst (seed)"]
    rows = [[*([c or ""] if combos else []), v.name, v.verdict if v.verdict == PASS else f"**{v.verdict}**", v.rule,
             _rate(v), *_dist(v), _worst(v)] for c, v in items]
    return header, rows


def write_seeds_report(
    out_dir: str | PathLike[str],
    *,
    name: str,
    summary: dict[str, str],
    verdicts: Sequence[SeedsVerdict],
    runs: Sequence[Any],
    command: Callable[[int], str],
    exit_code: int,
    notes: Sequence[str] = (),
) -> Path:
    """Write ``out_dir/report.md`` and ``out_dir/junit.xml``. ``runs``: each seed's PointResult in seed order;
    ``command(seed)``: the command that reproduces that seed alone."""
    out = Path(out_dir)
    verdict = overall(verdicts) if verdicts else ("PASS" if exit_code == 0 else "FAIL")
    faulted = [r for r in runs if r.exit_code in (2, 3)]
    head = (f"**Result: ERROR** — {len(faulted)} of {len(runs)} seeds did not run to the end." if faulted else
            f"**Result: {verdict}** — " + ", ".join(f"{sum(v.verdict == k for v in verdicts)} {k}"
                                                     for k in (PASS, FAIL, INCONCLUSIVE)
                                                     if any(v.verdict == k for v in verdicts)) + f" of {len(verdicts)} checks over {len(runs)} seeds.")
    lines = [f"# hil run --seeds: {name}", "", head, ""]
    lines += _table(["Item", "Value"], [[k, v] for k, v in summary.items()]) + [""]
    lines += ["## Checks over seeds", ""]
    header, rows = verdict_rows([(None, v) for v in verdicts])
    lines += _table(header, rows) + [""]
    lines += [f"Verdicts: PASS, FAIL, or INCONCLUSIVE (too few seeds to decide the rule at its confidence; exit 5). "
              "Pass-rate intervals are Clopper-Pearson (exact), at the rule's confidence (95 % without a rule). "
              "A check without an acceptance rule passes only if it passed on every seed; `nees`/`nis` checks "
              "are judged by the pooled Monte Carlo test.", ""]
    lines += ["### Details", ""]
    for v in verdicts:
        how = f" Measured on the {v.definition}." if v.definition else ""
        lines += [f"- **{v.verdict}** `{v.name}` — {v.rule}: {v.statistic}.{how} Worst seed {v.worst_seed} "
                  f"({fmt_value(v.worst_value, v.unit)}), alone: `{command(v.worst_seed)}`"]
    lines += [""] + [f"- {n}" for n in notes] + ([""] if notes else [])
    names = [v.name for v in verdicts]
    lines += ["## Every seed", ""]
    seed_rows = []
    for r in runs:
        cells = {c.name: ("✅ " if c.passed else "❌ ") + fmt_value(c.value, c.unit) for c in r.results}
        seed_rows.append([str(r.seed), EXIT_STATUS.get(r.exit_code, f"exit {r.exit_code}"),
                          *(cells.get(n, "") for n in names), r.run_dir or ""])
    lines += _table(["seed", "status", *names, "run folder"], seed_rows) + [""]
    if faulted:
        lines += ["## Faults", ""] + [f"- seed {r.seed}: {r.error} (alone: `{command(r.seed)}`)" for r in faulted] + [""]
    _write_junit(out / "junit.xml", name, verdicts, runs, command)
    path = out / "report.md"
    out.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines).rstrip() + "\n", encoding="utf-8")
    return path


def _write_junit(path: Path, name: str, verdicts: Sequence[SeedsVerdict], runs: Sequence[Any],
                 command: Callable[[int], str]) -> None:
    """One testsuite, one testcase a check: FAIL a ``<failure>``, INCONCLUSIVE ``<skipped>`` (neither passed
    nor failed: more seeds decide), a seed that faulted an ``<error>`` testcase of its own."""
    faulted = [r for r in runs if r.exit_code in (2, 3)]
    counts = {"tests": len(verdicts) + len(faulted), "failures": sum(v.verdict == FAIL for v in verdicts),
              "errors": len(faulted), "skipped": sum(v.verdict == INCONCLUSIVE for v in verdicts)}
    wall = sum(getattr(r, "wall_s", 0.0) for r in runs)
    root = ET.Element("testsuites", {"name": _clean(name), **{k: str(v) for k, v in counts.items() if k != "skipped"},
                                     "time": f"{wall:.3f}"})
    suite = ET.SubElement(root, "testsuite", {"name": _clean(f"{name}[{len(runs)} seeds]"),
                                               **{k: str(v) for k, v in counts.items()}, "time": f"{wall:.3f}"})
    props = ET.SubElement(suite, "properties")
    ET.SubElement(props, "property", {"name": "seeds", "value": _clean(",".join(str(r.seed) for r in runs))})
    for v in verdicts:
        case = ET.SubElement(suite, "testcase", {"name": _clean(v.name), "classname": _clean(f"{name}.{v.kind}"),
                                                 "time": "0"})
        text = _clean(f"{v.message}\nworst seed {v.worst_seed}: {fmt_value(v.worst_value, v.unit)}; alone: "
                      f"{command(v.worst_seed)}")
        if v.verdict == FAIL:
            ET.SubElement(case, "failure", {"message": _clean(v.message), "type": v.kind}).text = text
        elif v.verdict == INCONCLUSIVE:
            ET.SubElement(case, "skipped", {"message": _clean(v.message)})
        ET.SubElement(case, "system-out").text = text
    for r in faulted:
        case = ET.SubElement(suite, "testcase", {"name": f"seed {r.seed}", "classname": _clean(name), "time": "0"})
        ET.SubElement(case, "error", {"message": _clean(r.error or "fault"), "type": "RunError"}).text = _clean(
            f"{r.error}\nalone: {command(r.seed)}")
    ET.indent(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)


def print_seeds_summary(verdicts: Sequence[SeedsVerdict], command: Callable[[int], str],
                        console: Console | None = None) -> Table:
    """The checks over seeds as a terminal table, then each FAIL/INCONCLUSIVE's worst seed and its command."""
    console = console or Console()
    n = verdicts[0].runs if verdicts else 0
    table = Table(title=f"checks over {n} seeds", title_justify="left")
    for col in ("check", "passed", "pass rate", "p50", "p95", "worst (seed)", "verdict"):
        table.add_column(col, justify="left" if col in ("check", "verdict") else "right")
    for v in verdicts:
        d = _dist(v)
        table.add_row(Text(v.name), f"{v.passed}/{v.runs}", f"{v.rate_low * 100:.1f}-{v.rate_high * 100:.1f} %",
                      d[2], d[3], _worst(v), Text(v.verdict, style=_STYLE[v.verdict]))
    console.print(table)
    for v in verdicts:
        if v.verdict != PASS:
            console.print(Text.assemble((v.verdict, _STYLE[v.verdict]), f" {v.name}: {v.rule}; {v.statistic}"),
                          soft_wrap=True)
            console.print(Text(f"  worst seed {v.worst_seed}, alone: {command(v.worst_seed)}"), soft_wrap=True)
    verdict = overall(verdicts) if verdicts else PASS
    counts = ", ".join(f"{sum(v.verdict == k for v in verdicts)} {k}" for k in (PASS, FAIL, INCONCLUSIVE)
                       if any(v.verdict == k for v in verdicts))
    console.print(Text(f"{verdict} over {n} seeds: {counts} of {len(verdicts)} checks", style=_STYLE[verdict]))
    return table
