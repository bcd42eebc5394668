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

from .frame import Frame, as_frame, as_message

#: The formats a port can write, by file suffix.
FORMATS = ("log", "asc", "blf")


class CandumpLogWriter(can.CanutilsLogWriter):
    """python-can's candump writer, with error frames as candump writes them (see the module docstring), and a
    classic data frame's line (every frame of a run: 4 a step in the slice) made in one piece: python-can's line,
    its ``) <channel> <ID>#`` part kept per channel and ID, its time from integers (:func:`candump_time`)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._prefixes: dict[tuple[str, int, bool], str] = {}

    def on_message_received(self, msg: Frame | can.Message) -> None:
        stamp = msg.timestamp
        if type(stamp) is float and not (msg.is_error_frame or msg.is_remote_frame or msg.is_fd):
            first = self.last_timestamp
            if first is None:  # (python-can's rule: a log's times never go back before its first frame's)
                first = self.last_timestamp = stamp or 0.0
            line = _data_line(self._prefixes, msg if type(msg) is Frame else as_frame(msg),
                              first if stamp < first else stamp)
            if line is not None:
                self.file.write(line)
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


#: The most ``) <channel> <ID>#`` parts a candump writer keeps (emptied when full: a bus of random IDs).
PREFIXES = 4096


def _data_line(prefixes: dict, msg: Frame, stamp: float) -> str | None:
    """python-can's candump line of a classic data frame at ``stamp``; None when python-can's writer must make it
    (no string channel, or a number: python-can writes ``can<n>``)."""
    channel = msg.channel
    if type(channel) is not str:
        return None
    key = (channel, msg.arbitration_id, msg.is_extended_id)
    prefix = prefixes.get(key)
    if prefix is None:
        if channel.isdigit():
            return None
        if len(prefixes) >= PREFIXES:
            prefixes.clear()
        aid = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
        prefix = prefixes[key] = f") {channel} {aid}#"
    return f"({candump_time(stamp)}{prefix}{msg.data.hex().upper()}{' R' if msg.is_rx else ' T'}\n"


def candump_time(stamp: float) -> str:
    """``f"{stamp:f}"`` (a candump time: seconds to 6 decimals, the double's exact value rounded half to even)
    without a float-to-decimal conversion: between 2**29 and 2**30 s (every log time of hil: :data:`LOG_EPOCH
    <hil.drivers.can.port.LOG_EPOCH>` + up to 127 million s) a double is a whole number of 2**-23 s, and
    10**6 / 2**23 = 15625 / 2**17, so the microseconds are integer arithmetic (none of it near 2**63)."""
    if not 536870912.0 <= stamp < 1073741824.0:
        return f"{stamp:f}"
    units = int(stamp * 8388608.0)  # the stamp in 2**-23 s, exactly
    low = (units & 0x1FFFF) * 15625
    us = (units >> 17) * 15625 + (low >> 17)
    rest = low & 0x1FFFF
    if rest > 0x10000 or (rest == 0x10000 and us & 1):
        us += 1
    return f"{us // 1000000}.{us % 1000000:06d}"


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
