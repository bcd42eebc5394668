"""The errors of an FMU: :class:`FmuError` (a fault: which file, which call, when, what the FMU logged) and
:class:`FmuTerminated` (the FMU ended its simulation: a normal end)."""

from __future__ import annotations

import zipfile
import zlib
from typing import Sequence

from hil.node import NodeError

#: FMI status codes by value (fmi2Status / fmi3Status).
STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


class FmuError(NodeError):
    """An FMU failed: which file, which call, at what simulated time, and what the FMU logged."""

    def __init__(self, path: str, call: str, message: str, *, time: float | None = None,
                 status: int | None = None, log: Sequence[str] = ()):
        self.path, self.call, self.time, self.status, self.log = path, call, time, status, list(log)
        where = f" at t = {time:.9g} s" if time is not None else ""
        text = f"FMU {path}: {call} {message}{where}"
        if self.log:  # one line, as every run-time error is printed (a newline would show as an escape)
            text += "; FMU log: " + " | ".join(" ".join(line.split()) for line in self.log)
        super().__init__(text)


class FmuTerminated(Exception):
    """The FMU asked to end the simulation (``terminateSimulation``, or fmi2DoStep's discard with the
    ``fmi2Terminated`` status): a normal end of the model's simulation, not a fault."""

    def __init__(self, path: str, time: float):
        self.path, self.time = path, time
        super().__init__(f"FMU {path} requested the end of the simulation at t = {time:.9g} s")



#: What reading a damaged zip member raises: a CRC mismatch (BadZipFile), corrupt deflate data (zlib.error),
#: a member cut short (EOFError).
ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError)


def zip_error(exc: Exception) -> str:
    """A zip failure as one line: ``Bad CRC-32 for file 'x'`` means the archive is corrupt."""
    text = str(exc) or type(exc).__name__
    if isinstance(exc, ZIP_ERRORS):
        return f"the archive is corrupt ({text})"
    return text
