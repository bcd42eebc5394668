"""Scenario errors that name the file, the line and the path in the document."""

from __future__ import annotations


class ScenarioError(Exception):
    """Invalid input (exit code 2). ``str()`` is the message a user sees: ``file:line: path: what``."""

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None, path: str | None = None):
        self.message, self.file, self.line, self.path = message, file, line, path
        where = file or "<scenario>"
        if line is not None:
            where += f":{line}"
        super().__init__(f"{where}: {path + ': ' if path else ''}{message}")
