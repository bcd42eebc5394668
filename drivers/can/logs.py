"""Protocol logs of a CAN port that other tools read, written by python-can's own writers.

``log`` is candump's log format (``can.CanutilsLogWriter``: can-utils' ``canplayer``, ``log2asc``, cantools'
``logreader``), ``asc`` Vector's ASCII log (``can.ASCWriter``: CANalyzer, CANoe, asammdf) and ``blf`` Vector's
binary log (``can.BLFWriter``). Each file is opened by suffix as ``python -m can.logger -f FILE`` would, so
``can.LogReader`` reads every one back; FD frames (BRS, ESI) are kept in all three. A port logs hil's Frames
(:mod:`.frame`): the candump writer writes a classic data frame's line from its fields, and every other frame
reaches python-can's writers as the ``can.Message`` they take (``as_message``).

Error frames (SocketCAN's: the class bits in ``arbitration_id``, controller state and counters in ``data``):

* ``blf`` keeps all of it, and python-can reads it back exactly.
* ``log`` holds them as candump writes them: ``CAN_ERR_FLAG`` | the class bits, then the 8 data bytes
  (``20000240#0000000000000800`` for a bus-off with TEC 8). python-can's own writer puts every error frame down as
  a bus error (``20000080#``), losing its class, so :class:`CandumpLogWriter` writes that line instead. Note
  python-can's reader (4.6) returns only lines with the bus-error bit as error frames, without their data; the
  others it reads as extended data frames -- can-utils reads them all.
* ``asc`` has an ``ErrorFrame`` line at the frame's time: Vector's format has no place for SocketCAN's class
  and data.
"""

from __future__ import annotations

import os
from typing import Any

import can
from can.io.canutils import CAN_ERR_FLAG

from .frame import Frame, as_message

#: The formats a port can write, by file suffix.
FORMATS = ("log", "asc", "blf")


class CandumpLogWriter(can.CanutilsLogWriter):
    """python-can's candump writer, with error frames as candump writes them (see the module docstring)."""

    def on_message_received(self, msg: Frame | can.Message) -> None:
        channel, stamp = msg.channel, msg.timestamp
        if not (msg.is_error_frame or msg.is_remote_frame or msg.is_fd) and type(channel) is str \
                and type(stamp) is float and not channel.isdigit():
            # a classic data frame, every frame of a run: python-can's line in one format (4 a step in the slice)
            first = self.last_timestamp
            if first is None:  # (python-can's rule: a log's times never go back before its first frame's)
                first = self.last_timestamp = stamp or 0.0
            aid = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
            self.file.write(f"({first if stamp < first else stamp:f}) {channel} {aid}#{msg.data.hex().upper()}"
                            f"{' R' if msg.is_rx else ' T'}\n")
            return None
        if not msg.is_error_frame:
            return super().on_message_received(as_message(msg))
        if self.last_timestamp is None:  # (python-can's rule: a log's times never go back)
            self.last_timestamp = msg.timestamp or 0.0
        timestamp = self.last_timestamp if msg.timestamp is None or msg.timestamp < self.last_timestamp else msg.timestamp
        channel = msg.channel if msg.channel is not None else self.channel
        if isinstance(channel, int) or (isinstance(channel, str) and channel.isdigit()):
            channel = f"can{channel}"
        self.file.write(f"({timestamp:f}) {channel} {CAN_ERR_FLAG | (msg.arbitration_id & 0x1FFFFFFF):08X}#"
                        f"{bytes(msg.data).hex().upper()}\n")


def open_logs(path: str, formats: tuple[str, ...], channel: str) -> list[Any]:
    """One writer per format, at ``path`` with the format's suffix (``can0.ctl.log`` -> ``can0.ctl.asc``)."""
    stem = os.path.splitext(path)[0]
    writers = []
    for fmt in formats:
        if fmt not in FORMATS:
            raise ValueError(f"CAN log format {fmt!r} is not one of {', '.join(FORMATS)}")
        if fmt == "log":
            writers.append(CandumpLogWriter(f"{stem}.log", channel=channel))
        else:
            writers.append(MessageWriter(can.Logger(f"{stem}.{fmt}")))
    return writers


def log_at(writers: list[Any], msg: Frame | can.Message, stamp: float) -> None:
    """One entry in each log, at time ``stamp`` (the frame itself keeps its timestamp)."""
    kept, msg.timestamp = msg.timestamp, stamp
    try:
        for writer in writers:
            writer.on_message_received(msg)
    finally:
        msg.timestamp = kept


class MessageWriter:
    """One of python-can's writers, handed ``can.Message``s of the port's Frames."""

    def __init__(self, writer: can.io.generic.MessageWriter) -> None:
        self.writer = writer

    def on_message_received(self, msg: Frame | can.Message) -> None:
        self.writer.on_message_received(as_message(msg))

    def stop(self) -> None:
        self.writer.stop()
