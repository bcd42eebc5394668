"""python-can's in-process ``virtual`` bus carrying hil's own frames, with a cheaper send and a non-blocking read.

:class:`can.interfaces.virtual.VirtualBus` deep-copies every ``can.Message`` for every receiver (about 7 us a
copy here). :class:`VirtualBus` hands each of hil's buses on the channel a :class:`~hil.drivers.can.frame.Frame`
(``copy_frame``: the fields set directly, a fresh payload; an extension type compiled) and is otherwise the same
class: it joins the same channels, so it talks to stock ``virtual`` buses too -- they get a ``can.Message``, and
what they send hil's buses read as a Frame. A copy keeps the sender's ``channel`` when it has one (hil's ports
mark their frames there, as ``udp_multicast`` carries it on the wire); a stock ``virtual`` bus stamps its own
channel id. python-can's ``recv`` on this bus returns a ``can.Message`` (what a python-can user of the interface
expects); ``recv_nowait`` (CanPort's) takes the next queued frame as a Frame, without ``BusABC.recv``'s timing
loop (no software filters are installed on these buses). An unbounded receive queue (``rx_queue_size`` 0, the
default) is a ``queue.SimpleQueue`` (:class:`FrameQueue`): the same ``put``/``get`` for the other buses of the
channel, without ``queue.Queue``'s condition variables (about 1.2 us a frame); a bounded one is python-can's and
gets ``can.Message``.
"""

from __future__ import annotations

import queue
import time
from typing import Any

import can
from can.interfaces.virtual import VirtualBus as _VirtualBus, channels_lock

from .frame import Frame, as_frame, as_message, copy_frame


class FrameQueue(queue.SimpleQueue):
    """The receive queue of one of hil's virtual buses: its senders put :class:`Frame` copies in it."""


class VirtualBus(_VirtualBus):
    def __init__(self, channel: Any = "channel-0", receive_own_messages: bool = False, rx_queue_size: int = 0,
                 **kwargs: Any) -> None:
        super().__init__(channel, receive_own_messages, rx_queue_size, **kwargs)
        if rx_queue_size <= 0:
            with channels_lock:  # (no frame can be in it yet: it joined the channel just now)
                fast = FrameQueue()
                self.channel[self.channel.index(self.queue)] = fast
                self.queue = fast

    def send(self, msg: Frame | can.Message, timeout: float | None = None) -> None:
        if not self._open:  # (python-can's _check_if_open, inlined: every frame)
            raise can.CanOperationError("Cannot operate on a closed bus")
        src = as_frame(msg)
        timestamp = src.timestamp if self.preserve_timestamps else time.time()
        channel = self.channel_id if src.channel is None else src.channel
        if not _put_copies(self.channel, self.queue, self.receive_own_messages, src, timestamp, channel, timeout):
            raise can.CanOperationError("Could not send message to one or more recipients")

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        msg, filtered = super()._recv_internal(timeout)  # (python-can's recv: a can.Message, as python-can's users expect)
        return as_message(msg), filtered

    def recv_nowait(self) -> Frame | None:
        if not self._open:  # (python-can's _check_if_open, inlined: every frame)
            raise can.CanOperationError("Cannot operate on a closed bus")
        try:
            msg = self.queue.get_nowait()
        except queue.Empty:
            return None
        return as_frame(msg)


def _put_copies(queues: list, own_queue: Any, own_too: bool, src: Frame, timestamp: Any, channel: Any,
                timeout: float | None) -> bool:
    """``send``'s copies of ``src``, one in each queue of the channel (this bus's only if it receives its own);
    False if a bounded queue stayed full."""
    all_sent = True
    for bus_queue in queues:
        own = bus_queue is own_queue
        if own and not own_too:
            continue
        if type(bus_queue) is FrameQueue:  # (unbounded: it never refuses a frame)
            bus_queue.put_nowait(copy_frame(src, timestamp, channel, not own))
            continue
        copy = src.message()  # a stock python-can bus (or a bounded queue): python-can's message
        copy.timestamp, copy.channel, copy.is_rx = timestamp, channel, not own
        try:
            bus_queue.put(copy, block=True, timeout=timeout)
        except queue.Full:
            all_sent = False
    return all_sent
