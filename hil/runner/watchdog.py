"""Stop a run whose node does not come back from a step: the message names the node and the step."""

from __future__ import annotations

import _thread
import threading
import time


class Watchdog:
    def __init__(self, timeout_s: float):
        self.timeout_s = timeout_s
        self.fired: str | None = None
        self._what: str | None = None
        self._since = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="hil-watchdog", daemon=True)

    def __enter__(self) -> "Watchdog":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()

    def arm(self, what: str) -> None:
        self._since, self._what = time.monotonic(), what

    def disarm(self) -> None:
        self._what = None

    def _watch(self) -> None:
        while not self._stop.wait(min(0.1, self.timeout_s / 4)):
            what = self._what
            if what is not None and time.monotonic() - self._since > self.timeout_s:
                self.fired = f"{what} did not return within {self.timeout_s:g} s"
                _thread.interrupt_main()  # raises KeyboardInterrupt in the runner's thread
                return
