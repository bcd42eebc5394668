"""Run outputs for people and CI: JUnit XML, a Markdown report with plots and its HTML page, terminal tables.

The names below are loaded on first use (PEP 562): ``hil.report.paper``'s registry, which every ``hil``
command's parser reads, must not pull matplotlib into each node process of a procs run (seconds of start-up).
"""

from __future__ import annotations

import importlib
from typing import Any

_WHERE = {
    "write_html": ".html", "write_junit": ".junit", "write_report": ".markdown", "PlotSpec": ".plots", "plot_signal": ".plots",
    "plot_specs": ".plots", "EXIT_STATUS": ".table", "SweepRow": ".table", "print_summary": ".table",
    "print_sweep_summary": ".table",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = globals()[name] = getattr(importlib.import_module(module, __name__), name)
    return value
