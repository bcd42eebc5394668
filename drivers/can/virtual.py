"""python-can's in-process ``virtual`` bus with a cheaper send, and a non-blocking read without BusABC overhead.

:class:`can.interfaces.virtual.VirtualBus` deep-copies every frame for every receiver (about 7 us a copy
here). :class:`VirtualBus` makes a shallow copy with a fresh payload (0.3 us: the fields ``can.Message``
would set, set directly) and is otherwise the same class: it joins the same channels, so it talks to stock ``virtual`` buses too. A copy
keeps the sender's ``channel`` when it has one (hil's ports mark their frames there, as ``udp_multicast``
carries it on the wire); a stock ``virtual`` bus stamps its own channel id.
``recv_nowait`` takes the next queued frame without ``BusABC.recv``'s timing loop (CanPort uses it; no
software filters are installed on these buses). An unbounded receive queue (``rx_queue_size`` 0, the
default) is a ``queue.SimpleQueue``: the same ``put``/``get`` for the other buses of the channel, without
``queue.Queue``'s condition variables (about 1.2 us a frame).
"""

from __future__ import annotations

import queue
import time
from typing import Any

import can
from can.interfaces.virtual import VirtualBus as _VirtualBus, channels_lock


_new, _Message = object.__new__, can.Message


class VirtualBus(_VirtualBus):
    def __init__(self, channel: Any = "channel-0", receive_own_messages: bool = False, rx_queue_size: int = 0,
                 **kwargs: Any) -> None:
        super().__init__(channel, receive_own_messages, rx_queue_size, **kwargs)
        if rx_queue_size <= 0:
            with channels_lock:  # (no frame can be in it yet: it joined the channel just now)
                fast: queue.SimpleQueue = queue.SimpleQueue()
                self.channel[self.channel.index(self.queue)] = fast
                self.queue = fast

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        channel = self.channel_id if msg.channel is None else msg.channel
        all_sent = True
        for bus_queue in self.channel:
            own = bus_queue is self.queue
            if own and not self.receive_own_messages:
                continue
            # What can.Message(..., check=False) makes of these fields, set directly (a quarter of its time).
            copy = _new(_Message)
            copy.timestamp = timestamp
            copy.arbitration_id = msg.arbitration_id
            copy.is_extended_id = msg.is_extended_id
            copy.is_remote_frame = msg.is_remote_frame
            copy.is_error_frame = msg.is_error_frame
            copy.channel = channel
            copy.data = bytearray() if msg.is_remote_frame else bytearray(msg.data)
            copy.dlc = len(copy.data) if msg.dlc is None else msg.dlc
            copy.is_fd = msg.is_fd
            copy.is_rx = not own
            copy.bitrate_switch = msg.bitrate_switch
            copy.error_state_indicator = msg.error_state_indicator
            try:
                bus_queue.put(copy, block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError("Could not send message to one or more recipients")

    def recv_nowait(self) -> can.Message | None:
        self._check_if_open()
        try:
            return self.queue.get_nowait()
        except queue.Empty:
            return None
