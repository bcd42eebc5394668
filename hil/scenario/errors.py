"""Scenario errors that name the file, the line and the path in the document."""

from __future__ import annotations

import re

#: Characters that would break the one-line ``file:line: ...`` form or a terminal: C0/C1 controls, line
#: and paragraph separators, bidirectional overrides.
_UNPRINTABLE = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069]")


#: An error echoes the value it refuses; a value of 100,000 items is cut, the message stays readable.
MAX_MESSAGE = 500


def printable(text: str) -> str:
    """``text`` on one line: each unprintable character as its escape (``\\r``, ``\\x07``, ``\\u202e``)."""
    return _UNPRINTABLE.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), text)


class ScenarioError(Exception):
    """Invalid input (exit code 2). ``str()`` is the message a user sees: ``file:line: path: what``."""

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None, path: str | None = None):
        message, path = printable(message), printable(path) if path else path
        if len(message) > MAX_MESSAGE:
            message = message[:MAX_MESSAGE] + f"… ({len(message) - MAX_MESSAGE:,} more characters)"
        self.message, self.file, self.line, self.path = message, file, line, path
        where = printable(file) if file else "<scenario>"
        if line is not None:
            where += f":{line}"
        super().__init__(f"{where}: {path + ': ' if path else ''}{message}")
