"""Stop a run whose node does not come back from a step: the message names the node and the step."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time


#: The signal that interrupts the main thread when a node does not come back.
SIGNAL = signal.SIGUSR2


class Watchdog:
    def __init__(self, timeout_s: float):
        self.timeout_s = timeout_s
        self.fired: str | None = None
        self._previous = None  # the handler of SIGNAL before this watchdog (set on entry)
        self._what: str | None = None
        self._t: int | None = None
        self._since = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="hil-watchdog", daemon=True)

    def __enter__(self) -> "Watchdog":
        # A signal of our own, with our own handler: SIGINT may be ignored in this process (a parent that
        # ignores it passes that on to its children), and then the watchdog could not interrupt a node.
        self._previous = None
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(SIGNAL, self._interrupt)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._previous is not None:
            signal.signal(SIGNAL, self._previous)

    def _interrupt(self, signum, frame) -> None:
        if self.fired:
            raise KeyboardInterrupt(self.fired)

    def arm(self, what: str, t_ns: int | None = None) -> None:
        """Watch a call; ``what`` names it (a node), ``t_ns`` the step (formatted only if the dog fires)."""
        self._since, self._what, self._t = time.monotonic(), what, t_ns

    def disarm(self) -> None:
        self._what = None

    def _watch(self) -> None:
        while not self._stop.wait(min(0.1, self.timeout_s / 4)):
            what, t = self._what, self._t
            if what is not None and time.monotonic() - self._since > self.timeout_s:
                at = f" at step t={t / 1e9:.6f} s" if t is not None else ""
                self.fired = f"{what}{at} did not return within {self.timeout_s:g} s"
                # A real signal, so that even a blocking wait in the node is interrupted (KeyboardInterrupt).
                signal.pthread_kill(threading.main_thread().ident,
                                    SIGNAL if self._previous is not None else signal.SIGINT)
                if self._stop.wait(10.0):
                    return
                print(f"hil: {self.fired}; the node ignores interruption, exiting", file=sys.stderr)
                os._exit(3)
