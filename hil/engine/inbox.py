"""Where the samples from the bus wait for a node process's main thread, which checks and applies them.

Two ways in. Every subscription's Zenoh callback puts its sample in a ``queue.SimpleQueue`` (a C call on
Zenoh's thread) that the main thread blocks on: each frame takes Zenoh's receiving thread through the GIL
and it wakes the main thread -- two threads, two hand-overs on the path of every frame. Or (opt-in, ``HIL_FRAME_RECEIVE=fifo``), when a process
waits on the frames of one other process only (two process groups: each waits on the other), those frames
go to a Zenoh ``FifoChannel`` instead and the main thread blocks in its ``recv()`` (in Rust, the GIL
released): Zenoh's thread hands the frame over without Python, the main thread wakes once. Measured
(``bench/bench_hop.py --receive fifo``, docs/PERFORMANCE.md): a raw round trip between two processes 0.55-0.8x
of the callback's; the CAN slice in two groups gained nothing clear from it.

Zenoh's ``recv()`` has no timeout, and the main thread must also hear the rest (the leader's word, its
liveliness token: rare) and give up waiting now and then (to tell the leader what it waits on, to send
what it holds). So a sample of the rest, once queued, wakes the main thread by putting an empty frame on
the FIFO's key to this session only (``SESSION_LOCAL``: nobody else sees it; tagged with the run's secret like
every frame, so it is taken as the no-op it is, not counted as dropped), and so does a thread that looks
every ``WAKE_EVERY_S`` whether a wait has passed its timeout.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from typing import Any, Iterator

import zenoh

#: How often the timeout thread looks at a blocked wait: the precision of a wait's timeout (the waits time
#: out after 20 ms to 1 s; a timeout only makes the main thread look around once more).
WAKE_EVERY_S = 0.01
#: ``fifo`` (opt-in): a process that waits on one other takes its frames from a FIFO; ``callback`` (the default):
#: every sample through the queue. Measured on the CAN slice in two groups it was not a clear win (FIFO 430 against
#: 501 us a step at load 4, 591 against 546 at load 1.5-2: docs/PERFORMANCE.md), so it stays opt-in.
RECEIVE_ENV = "HIL_FRAME_RECEIVE"
#: Frames the FIFO holds before Zenoh's thread waits for the main thread to take them.
FIFO_CAPACITY = 1 << 16


def fifo_receive() -> bool:
    return os.environ.get(RECEIVE_ENV, "callback") == "fifo"


class Inbox:
    """The samples from the bus that the main thread has not taken yet."""

    def __init__(self) -> None:
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._fifo: Any = None  # the FIFO subscription's handler (None: every sample is in the queue)
        self._wake: Any = None  # () -> None: the empty frame on the FIFO's key, to this session only
        self._deadline = 0.0  # monotonic s at which a blocked ``get`` should return (0: none blocked)
        self._closed = threading.Event()
        self._lock = threading.Lock()  # a wake and ``close``

    def callback(self) -> Any:
        """The handler of a subscription whose samples go to the queue."""
        if self._wake is None:  # (a C call on Zenoh's thread: no Python runs there)
            return zenoh.handlers.Callback(self._queue.put, indirect=False)
        return zenoh.handlers.Callback(self._put_and_wake, indirect=False)

    def subscribe_fifo(self, session: zenoh.Session, key: str, wake_key: str, wake_payload: bytes,
                       wake_attachment: bytes | None) -> Any:
        """The subscription to ``key`` through a FIFO the main thread blocks in; declare it before the others.
        ``wake_payload`` on ``wake_key`` (which ``key`` matches; tagged ``wake_attachment``): a frame that the
        main thread takes as a no-op."""
        sub = session.declare_subscriber(key, zenoh.handlers.FifoChannel(FIFO_CAPACITY))
        self._fifo = sub.handler

        def wake() -> None:
            with self._lock:  # (never while the session closes: Zenoh raises "Already borrowed" in its close)
                if not self._closed.is_set():
                    session.put(wake_key, wake_payload, attachment=wake_attachment,
                                allowed_destination=zenoh.Locality.SESSION_LOCAL)

        self._wake = wake
        threading.Thread(target=self._timeouts, name="hil-inbox", daemon=True).start()
        return sub

    def wake_by(self, fd: int) -> None:
        """A sample for the queue also writes to ``fd``: a pipe the main thread's ``poll`` watches beside the
        frames' sockets (``hil.engine.sockets``); declare the subscriptions after this."""
        def wake() -> None:
            with self._lock:
                if not self._closed.is_set():
                    try:
                        os.write(fd, b"w")
                    except BlockingIOError:  # (full: the main thread has more than enough to wake it)
                        pass

        self._wake = wake

    def _put_and_wake(self, sample: Any) -> None:
        self._queue.put(sample)
        self._wake()

    def _timeouts(self) -> None:
        """(A thread) Wake a ``get`` blocked past its timeout."""
        while not self._closed.wait(WAKE_EVERY_S):
            deadline = self._deadline
            if deadline and time.monotonic() >= deadline:
                self._deadline = 0.0
                try:
                    self._wake()
                except zenoh.ZError:  # (the session is closing)
                    return

    def drain(self) -> Iterator[Any]:
        """Every sample that has come in, without blocking."""
        fifo, q = self._fifo, self._queue
        if fifo is not None:
            while (sample := fifo.try_recv()) is not None:
                yield sample
        while not q.empty():
            yield q.get_nowait()

    def get(self, timeout_s: float) -> Any:
        """The next sample (from the FIFO first), or None after about ``timeout_s``."""
        if self._fifo is None:
            try:
                return self._queue.get(timeout=timeout_s)
            except queue.Empty:
                return None
        if not self._queue.empty():
            return self._queue.get_nowait()
        self._deadline = time.monotonic() + timeout_s
        try:
            return self._fifo.recv()  # (a sample for the queue wakes it too: it is taken by the next drain)
        except zenoh.ZError:  # the subscription was undeclared: nothing more comes
            self._closed.wait(timeout_s)
            return None
        finally:
            self._deadline = 0.0

    def close(self) -> None:
        """No wake from here on (before the session closes)."""
        with self._lock:
            self._closed.set()
