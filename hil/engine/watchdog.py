"""Stop a run whose node does not come back from a call (setup, open, start, a step, stop): the message
names the node, the phase and the step. A node that ignores the interruption gets a last resort: the
registered last words (the runner writes its outputs), then exit 3.

The interruption is a signal when the run is on the main thread (it breaks any blocking wait). Off the
main thread (a sweep's point on a Dask worker) a signal would hit the worker's own loop, so the watched
thread gets an asynchronous KeyboardInterrupt instead: it breaks a node looping in Python, though not one
blocked inside a C call, which only the last resort ends."""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from typing import Any, Callable

from hil.node import RealTimeLost, StallError

#: The signal that interrupts the main thread when a node does not come back.
SIGNAL = signal.SIGUSR2

#: Called (from the watchdog's thread, with the reason) before a last-resort exit: the runner closes its
#: recording and writes its reports there, as the main thread is wedged in a node.
LAST_WORDS: list[Callable[[str], None]] = []

_monotonic = time.monotonic  # (a module global: no attribute lookup on ``time`` at every step)


class Armed:
    """What the watched call is, the one state every step changes: ``arm`` and ``disarm`` (before and after
    every step of every node). A base of its own so that, compiled, these are C slots and C methods
    (``watchdog.pxd``) while :class:`Watchdog` stays a Python class (the benches stretch its patience)."""

    def __init__(self) -> None:
        self._what: str | None = None
        self._t: int | None = None
        self._since = 0.0
        self._calls = 0  # counts arm/disarm: the main thread came back when it changes
        self.fired: str | None = None
        self._previous = None  # the handler of SIGNAL before this watchdog (set on entry)

    def arm(self, what: str, t_ns: int | None = None) -> None:
        """Watch a call; ``what`` names it (a node), ``t_ns`` the step (formatted only if the dog fires)."""
        self._since, self._what, self._t = _monotonic(), what, t_ns
        self._calls += 1

    def disarm(self) -> None:
        self._what = None
        self._calls += 1
        if self.fired and self._previous is None:  # off the main thread: an interrupt sent too late goes
            self._withdraw()

    def _withdraw(self) -> None:  # pragma: no cover (Watchdog's)
        raise NotImplementedError


class Watchdog(Armed):
    def __init__(self, timeout_s: float):
        super().__init__()
        self.timeout_s = timeout_s
        #: How long an interrupted node has to come back before the last resort.
        self.grace_s = max(1.0, min(10.0, timeout_s))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="hil-watchdog", daemon=True)
        self._watched = threading.main_thread().ident  # the thread that runs the nodes (set on entry)
        self._interrupting = threading.Lock()  # an asynchronous interrupt is sent only while the call is out
        self.step_budget_s: float | None = None  # real time: a step's budget (``budget_steps``)
        self._lost = False

    def __enter__(self) -> "Watchdog":
        # A signal of our own, with our own handler: SIGINT may be ignored in this process (a parent that
        # ignores it passes that on to its children), and then the watchdog could not interrupt a node.
        self._previous = None
        self._watched = threading.get_ident()
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(SIGNAL, self._interrupt)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(1.0)  # gone with the watch (a later fork finds one thread)
        if self._previous is not None:
            signal.signal(SIGNAL, self._previous)

    @property
    def thread_id(self) -> int | None:
        """The watching thread's OS id (for its scheduling), once it runs."""
        return self._thread.native_id

    def _interrupt(self, signum, frame) -> None:
        if self.fired:
            raise KeyboardInterrupt(self.fired)

    def budget_steps(self, budget_s: float) -> None:
        """Real time: a step (a call armed with its ``t_ns``) that runs longer than ``budget_s`` ends the run
        as real time lost (``RealTimeLost``), naming the node; the other calls keep the stall timeout."""
        self.step_budget_s = budget_s

    def _withdraw(self) -> None:
        with self._interrupting:
            _async_raise(self._watched, None)

    def take(self) -> str | None:
        """Why the dog fired (None if it did not), clearing it: a KeyboardInterrupt without it is the user's."""
        fired, self.fired = self.fired, None
        return fired

    def error(self, fired: str) -> StallError:
        """The exception for what fired: a step past its real-time budget, or a stall."""
        lost, self._lost = self._lost, False
        return RealTimeLost(fired) if lost else StallError(fired)

    def call(self, what: str, fn: Callable[[], Any], t_ns: int | None = None) -> Any:
        """``fn()`` watched; a call that does not come back raises StallError naming ``what``."""
        self.arm(what, t_ns)
        try:
            return fn()
        except KeyboardInterrupt:
            fired = self.take()
            if fired:
                raise self.error(fired) from None
            raise
        finally:
            self.disarm()

    def _watch(self) -> None:
        while not self._stop.wait(min(0.1, self.timeout_s / 4, (self.step_budget_s or 1.0) / 4)):
            what, t, calls = self._what, self._t, self._calls
            budget = self.step_budget_s if t is not None and self.step_budget_s is not None else None
            if what is None or time.monotonic() - self._since <= (budget or self.timeout_s):
                continue
            at = f" at step t={t / 1e9:.6f} s" if t is not None else ""
            if budget is not None:
                self._lost = True
                self.fired = (f"{RealTimeLost.PREFIX}{what}{at} ran longer than its step budget of {budget:g} s "
                              f"(realtime.step_budget)")
            else:
                self.fired = f"{what}{at} did not return within {self.timeout_s:g} s"
            if self._previous is not None:
                # A real signal, so that even a blocking wait in the node is interrupted (KeyboardInterrupt).
                signal.pthread_kill(self._watched, SIGNAL)
            else:
                with self._interrupting:
                    if self._calls == calls:
                        _async_raise(self._watched, KeyboardInterrupt)
            deadline = time.monotonic() + self.grace_s
            while self._calls == calls:  # the main thread has not come back from the node
                if self._stop.wait(0.05):
                    return
                if time.monotonic() > deadline:
                    self._last_resort(self.fired)

    def _last_resort(self, why: str) -> None:
        message = f"{why}; the node ignores interruption, exiting"
        print(f"hil: {message}", file=sys.stderr)
        for words in list(LAST_WORDS):
            try:
                words(message)
            except BaseException as exc:  # the exit below must happen
                print(f"hil: while writing the outputs: {type(exc).__name__}: {exc}", file=sys.stderr)
        sys.stderr.flush()
        os._exit(3)


def _async_raise(thread_id: int, exc: type[BaseException] | None) -> None:
    """Raise ``exc`` in thread ``thread_id`` at its next Python instruction (None withdraws a pending one)."""
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread_id), ctypes.py_object(exc) if exc else None)
