"""The engine's clocks: virtual time (no waiting) and real time paced on the monotonic clock, with the
overrun policy and per-node statistics. The engine asks the clock when a tick may run and whether a late
step still runs; nodes never see the clock, only the time it hands them."""

from __future__ import annotations

import time
from typing import Callable

from hil.engine.system import Pacing
from hil.time.realtime import Pacer, StepStats, spin_for


#: A paced wait longer than this is cut into slices, calling ``idle`` between them.
IDLE_NS = 100_000_000


class VirtualClock:
    """Lockstep: a tick runs as soon as the previous one is done."""

    virtual = True  # devices are synchronised between steps
    paces = False  # no wall-clock waits, skips or step statistics
    stats: dict[str, StepStats] = {}

    def wait_until(self, t_ns: int) -> int:
        return 0

    def admit(self, name: str, late_ns: int) -> bool:
        return True

    def begin(self, name: str) -> int:
        return 0

    def end(self, name: str, t_ns: int, started: int) -> None:
        pass


class FreeClock(VirtualClock):
    """No pacing and no traffic sync: every tick runs at once and devices read whatever has arrived, as in
    real time. For tests that talk to peers outside the run (a ground station, a raw socket)."""

    virtual = False


class PacedClock:
    """Real time: simulated ``t`` happens at ``t0 + t / speed``; a step later than its deadline is skipped
    (``overrun: skip``) or run late (``catch_up``); lateness, response and duration of every step are kept.

    A node's release in a tick is the tick's time plus what this thread spent on the steps before it in
    that tick: its lateness is what the machine and the loop added, never another node's step (those are
    in its response: end of step against the tick's time, which the deadline judges)."""

    virtual = False
    paces = True

    def __init__(self, pacing: Pacing, periods: dict[str, int], *, t0_ns: int | None = None, processes: int = 1,
                 idle: Callable[[], None] | None = None, end_ns: int | None = None):
        """``idle()`` is called at least every ``IDLE_NS`` of a long wait (the runner watches its processes);
        ``end_ns`` sizes the statistics (preallocated). The OS settings adjust the pacer (``hil.engine.rtos``)."""
        self.pacing, self.idle = pacing, idle
        self.pacer = Pacer(pacing.speed, t0_ns=t0_ns, spin_ns=spin_for(pacing, processes))
        #: Time 0 is the first step's, not the clock's making: the engine sets it once the nodes are open
        #: (unless a start was given, which other processes share).
        self.rebase = t0_ns is None
        self.skip = pacing.overrun == "skip"
        budget = pacing.budget
        self.stats = {}
        for name, p in periods.items():
            deadline = int((pacing.deadline_ns or p) / pacing.speed)
            capacity = (end_ns // p + 2) if end_ns is not None else 1024
            self.stats[name] = StepStats(p, deadline, capacity, budget.lateness_ns(name, deadline))
        self._busy = 0  # wall ns this thread spent on the tick's steps so far

    def wait_until(self, t_ns: int) -> int:
        if self.idle is not None:
            while self.pacer.wall_of(t_ns) - time.monotonic_ns() > IDLE_NS:
                time.sleep(IDLE_NS / 1e9)
                self.idle()
        self._busy = 0
        return self.pacer.wait_until(t_ns)

    def admit(self, name: str, late_ns: int) -> bool:
        st = self.stats[name]
        if self.skip and late_ns > st.deadline_ns:
            st.skipped += 1  # this step's slot has passed: drop it rather than run it late
            return False
        return True

    def begin(self, name: str) -> int:
        return time.monotonic_ns()

    def end(self, name: str, t_ns: int, started: int) -> None:
        now = time.monotonic_ns()
        duration = now - started
        wall = self.pacer.wall_of(t_ns)
        self.stats[name].add(started - wall - self._busy, duration, now - wall)
        self._busy += duration
