"""Who draws a report's figures and writes its page: this process (``HERE``), or the run's report process,
which imported matplotlib and markdown-it while the run ran (``hil.runner.report_process``). The same code
draws the same files either way."""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

from .plots import Drawing


class Renderer(Protocol):
    def draw(self, drawings: list[Drawing]) -> list[str | None]:
        """Each figure drawn: None where it was, else why not (one line). OSError: the run's fault, raised."""

    def page(self, report_md: Path) -> Path:
        """report.html written beside ``report_md``, from it; its path."""


class _Here:
    def draw(self, drawings: list[Drawing]) -> list[str | None]:
        from .plots import draw

        return draw(drawings)

    def page(self, report_md: Path) -> Path:
        from .html import write_html

        return write_html(report_md)


HERE: Renderer = _Here()
