"""Run outputs for people and CI: JUnit XML, a Markdown report with plots, terminal tables."""

from .junit import write_junit
from .markdown import write_report
from .plots import PlotSpec, plot_signal, plot_specs
from .table import EXIT_STATUS, SweepRow, print_summary, print_sweep_summary

__all__ = [
    "EXIT_STATUS", "PlotSpec", "SweepRow", "plot_signal", "plot_specs", "print_summary",
    "print_sweep_summary", "write_junit", "write_report",
]
