"""Protocol logs of a CAN port that other tools read, written by python-can's own writers.

``log`` is candump's log format (``can.CanutilsLogWriter``: can-utils' ``canplayer``, ``log2asc``, cantools'
``logreader``), ``asc`` Vector's ASCII log (``can.ASCWriter``: CANalyzer, CANoe, asammdf) and ``blf`` Vector's
binary log (``can.BLFWriter``). Each file is opened by suffix with :class:`can.Logger`, exactly as
``python -m can.logger -f FILE`` would, so ``can.LogReader`` reads every one back; FD frames (BRS, ESI) and
error frames are kept in all three.
"""

from __future__ import annotations

import os

import can

#: The formats a port can write, by file suffix.
FORMATS = ("log", "asc", "blf")


def open_logs(path: str, formats: tuple[str, ...], channel: str) -> list[can.io.generic.MessageWriter]:
    """One writer per format, at ``path`` with the format's suffix (``can0.ctl.log`` -> ``can0.ctl.asc``)."""
    stem = os.path.splitext(path)[0]
    writers = []
    for fmt in formats:
        if fmt not in FORMATS:
            raise ValueError(f"CAN log format {fmt!r} is not one of {', '.join(FORMATS)}")
        kwargs = {"channel": channel} if fmt == "log" else {}
        writers.append(can.Logger(f"{stem}.{fmt}", **kwargs))
    return writers
