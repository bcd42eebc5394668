"""Terminal tables with rich: the checks of one run, and one row per run of a parameter sweep."""

from __future__ import annotations

from collections.abc import Mapping

import msgspec
from rich.console import Console
from rich.table import Table
from rich.text import Text

from hil.checks import CheckResult, fmt_value

_STYLE = {"PASS": "bold green", "FAIL": "bold red", "NOT EVALUABLE": "bold yellow", "NOT JUDGED": "bold yellow"}

#: Exit codes of `hil run` (DESIGN.md), as words for the sweep table.
EXIT_STATUS = {0: "passed", 1: "check failed", 2: "invalid input", 3: "run-time fault", 4: "real time lost",
               5: "inconclusive", 130: "interrupted"}


class SweepRow(msgspec.Struct, kw_only=True):
    """One run of a sweep: the swept parameter values, check counts, and the run's exit code."""

    params: dict[str, str | int | float | bool]
    passed: int
    failed: int
    exit_code: int
    run_dir: str | None = None


def print_summary(results: list[CheckResult], console: Console | None = None) -> Table:
    """Print a check / value / limit / PASS-FAIL table, then a one-line verdict."""
    console = console or Console()
    table = Table(title="checks", title_justify="left")
    for col in ("check", "value", "limit", "result"):
        table.add_column(col, justify="right" if col == "value" else "left")
    for r in results:
        # A check's name and message hold the user's text: shown verbatim (Text), never read as markup.
        table.add_row(Text(r.name), fmt_value(r.value, r.unit), Text(r.limit), Text(r.verdict, style=_STYLE[r.verdict]))
    console.print(table)
    for r in results:
        if not r.passed:
            console.print(Text.assemble((r.verdict, _STYLE[r.verdict]), f" {r.name}: {r.message}"), soft_wrap=True)
    failed = sum(not r.passed and r.evaluable for r in results)
    unevaluable = sum(not r.evaluable for r in results)
    unjudged = [r.unjudged for r in results if r.unjudged]
    if unjudged:
        console.print(f"[bold yellow]{len(unjudged)} of {len(results)} checks not judged[/] ({unjudged[0]})")
    elif unevaluable:
        console.print(f"[bold yellow]{unevaluable} of {len(results)} checks not evaluable[/] (the run stopped early)")
    elif failed:
        console.print(f"[bold red]{failed} of {len(results)} checks failed[/]")
    else:
        console.print(f"[bold green]all {len(results)} checks passed[/]")
    return table


def print_sweep_summary(rows: list[SweepRow | Mapping], console: Console | None = None) -> Table:
    """One row per run: swept values (one column per parameter), passed/failed counts, exit status."""
    console = console or Console()
    rows = [r if isinstance(r, SweepRow) else msgspec.convert(dict(r), SweepRow) for r in rows]
    names = list(dict.fromkeys(k for r in rows for k in r.params))
    table = Table(title="sweep", title_justify="left")
    table.add_column("#", justify="right")
    for n in names:
        table.add_column(n, justify="right")
    for col in ("passed", "failed", "status"):
        table.add_column(col, justify="right" if col != "status" else "left")
    for i, r in enumerate(rows):
        status = EXIT_STATUS.get(r.exit_code, f"exit {r.exit_code}")
        color = "green" if r.exit_code == 0 else "red"
        table.add_row(str(i), *(str(r.params.get(n, "")) for n in names), str(r.passed), str(r.failed),
                      f"[{color}]{status}[/]")
    console.print(table)
    ok = sum(r.exit_code == 0 for r in rows)
    console.print(f"{ok} of {len(rows)} runs passed")
    return table
