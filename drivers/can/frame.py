"""hil's own CAN frame: what its emulated buses, their medium and its ports carry, by python-can's field names.

A :class:`Frame` has the fields of :class:`can.Message` that a frame on a bus has, under the same names
(``arbitration_id``, ``is_extended_id``, ``data``, ``dlc``, ``timestamp``, ``channel``, ``is_rx``, the remote,
error, FD, BRS and ESI flags), so a node's code reads it as it reads a ``can.Message``; ``message()`` makes the
``can.Message``. Compiled (setup.py), it is an extension type whose fields are C struct slots, so that the
virtual bus's copy, the medium and the port read and write them without the interpreter's attribute lookup
(python-can's ``Message`` is a Python class with ``__slots__``: every read is a type lookup and a descriptor
call, a dozen a copy); pure, it is a Python class with ``__slots__``.

A ``can.Message`` is made where a frame leaves hil: a real adapter, python-can's own buses on the same
channel, the logs' writers (:mod:`.logs`).
"""

from __future__ import annotations

from typing import Any

import can


class Frame:
    """One CAN frame (see the module docstring); made as ``can.Message`` is, from the same keywords (``check``:
    python-can's checks of the fields, which raise its ``ValueError``)."""

    __slots__ = ("timestamp", "arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame", "channel",
                 "dlc", "data", "is_fd", "is_rx", "bitrate_switch", "error_state_indicator")

    def __init__(self, timestamp: float = 0.0, arbitration_id: int = 0, is_extended_id: bool = True,
                 is_remote_frame: bool = False, is_error_frame: bool = False, channel: Any = None,
                 dlc: int | None = None, data: Any = None, is_fd: bool = False, is_rx: bool = True,
                 bitrate_switch: bool = False, error_state_indicator: bool = False, check: bool = False) -> None:
        self.timestamp = timestamp
        self.arbitration_id = arbitration_id
        self.is_extended_id = bool(is_extended_id)
        self.is_remote_frame = bool(is_remote_frame)
        self.is_error_frame = bool(is_error_frame)
        self.channel = channel
        self.data = bytearray() if data is None else bytearray(data)
        self.dlc = len(self.data) if dlc is None else dlc
        self.is_fd = bool(is_fd)
        self.is_rx = bool(is_rx)
        self.bitrate_switch = bool(bitrate_switch)
        self.error_state_indicator = bool(error_state_indicator)
        if check:
            can.Message(**{k: getattr(self, k) for k in Frame.__slots__}, check=True)

    def message(self) -> can.Message:
        """This frame as python-can's ``can.Message`` (a copy: what leaves hil)."""
        return can.Message(timestamp=self.timestamp, arbitration_id=self.arbitration_id,
                           is_extended_id=self.is_extended_id, is_remote_frame=self.is_remote_frame,
                           is_error_frame=self.is_error_frame, channel=self.channel, dlc=self.dlc,
                           data=bytes(self.data), is_fd=self.is_fd, is_rx=self.is_rx,
                           bitrate_switch=self.bitrate_switch, error_state_indicator=self.error_state_indicator,
                           check=False)

    def __len__(self) -> int:
        return self.dlc  # (as can.Message's)

    def __repr__(self) -> str:
        return "hil." + repr(self.message())

    def __str__(self) -> str:
        return str(self.message())


def copy_frame(src: Frame, timestamp: Any, channel: Any, is_rx: bool) -> Frame:
    """A copy of ``src`` with a fresh payload, stamped and marked anew (the in-process bus's copy for a receiver)."""
    f = Frame.__new__(Frame)
    f.timestamp = timestamp
    f.arbitration_id = src.arbitration_id
    f.is_extended_id = src.is_extended_id
    f.is_remote_frame = src.is_remote_frame
    f.is_error_frame = src.is_error_frame
    f.channel = channel
    f.data = bytearray() if src.is_remote_frame else bytearray(src.data)
    f.dlc = src.dlc
    f.is_fd = src.is_fd
    f.is_rx = is_rx
    f.bitrate_switch = src.bitrate_switch
    f.error_state_indicator = src.error_state_indicator
    return f


def frame_of(msg: Any, timestamp: Any, channel: Any, is_rx: bool) -> Frame:
    """``msg`` (a ``can.Message``, a Frame, anything with their fields) as a Frame stamped and marked anew, with a
    fresh payload: what ``can.Message(..., check=False)`` makes of its fields (a missing ``dlc``: the data's)."""
    f = Frame.__new__(Frame)
    f.timestamp = timestamp
    f.arbitration_id = msg.arbitration_id
    f.is_extended_id = bool(msg.is_extended_id)
    f.is_remote_frame = remote = bool(msg.is_remote_frame)
    f.is_error_frame = bool(msg.is_error_frame)
    f.channel = channel
    f.data = data = bytearray() if remote or msg.data is None else bytearray(msg.data)
    dlc = msg.dlc
    f.dlc = len(data) if dlc is None else dlc
    f.is_fd = bool(msg.is_fd)
    f.is_rx = is_rx
    f.bitrate_switch = bool(msg.bitrate_switch)
    f.error_state_indicator = bool(msg.error_state_indicator)
    return f


def as_frame(msg: Any) -> Frame:
    """``msg`` itself if it is a Frame, else a Frame of its fields (``frame_of``, its stamp, channel and is_rx kept)."""
    if type(msg) is Frame:
        return msg
    return frame_of(msg, msg.timestamp, msg.channel, msg.is_rx)


def as_message(msg: Any) -> can.Message:
    """``msg`` itself if it is not a Frame (a ``can.Message``), else the Frame's ``can.Message``."""
    return msg.message() if type(msg) is Frame else msg
