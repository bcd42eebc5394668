"""Real-time pacing on the monotonic clock, with per-node lateness, overrun and deadline statistics.

This machine class is noisy (a VM that gets descheduled for milliseconds), so the statistics report tails
rather than promise them; the overrun policy decides what happens to steps that are already late.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

#: Sleep until this close to a deadline, then spin: time.sleep alone wakes up hundreds of µs late.
SPIN_NS = 300_000


def monotonic_to_epoch(t_mono_ns: int) -> int:
    """A monotonic instant of this machine as wall-clock (epoch) ns: the form another machine can use."""
    return t_mono_ns + time.time_ns() - time.monotonic_ns()


def epoch_to_monotonic(t_epoch_ns: int) -> int:
    """A wall-clock (epoch) instant, e.g. from another machine, on this machine's monotonic clock. Across
    machines it is as right as their clocks agree (NTP: about a millisecond; PTP: microseconds)."""
    return t_epoch_ns - time.time_ns() + time.monotonic_ns()


class Pacer:
    """Maps simulated time to the monotonic clock: simulated t happens at ``t0 + t / speed``.

    ``spin_ns``: how long before a deadline to stop sleeping and spin. Spinning buys precision with CPU,
    which is right for one process on its own core and wrong for several processes sharing few cores.
    """

    def __init__(self, speed: float = 1.0, t0_ns: int | None = None, spin_ns: int = SPIN_NS):
        if speed <= 0:
            raise ValueError("speed must be positive")
        self.speed, self.spin_ns = speed, spin_ns
        self.t0_ns = time.monotonic_ns() if t0_ns is None else t0_ns

    def wall_of(self, t_ns: int) -> int:
        return self.t0_ns + int(t_ns / self.speed)

    def sim_now(self) -> int:
        return int((time.monotonic_ns() - self.t0_ns) * self.speed)

    def wait_until(self, t_ns: int) -> int:
        """Block until simulated ``t_ns`` is due; return how late we are, in wall ns (>= 0)."""
        target = self.wall_of(t_ns)
        now = time.monotonic_ns()
        if target - now > self.spin_ns:
            time.sleep((target - now - self.spin_ns) / 1e9)
        while (now := time.monotonic_ns()) < target:
            if not self.spin_ns:
                time.sleep(max(0, target - now) / 1e9)
        return now - target


@dataclass
class StepStats:
    """Per-node real-time statistics: lateness of each step start, step durations, overruns, skips."""

    period_ns: int
    deadline_ns: int
    lateness: list[int] = field(default_factory=list)
    durations: list[int] = field(default_factory=list)
    overruns: int = 0  # steps that ended after their deadline
    skipped: int = 0  # steps dropped by the "skip" policy

    def add(self, late_ns: int, duration_ns: int) -> None:
        self.lateness.append(late_ns)
        self.durations.append(duration_ns)
        if late_ns + duration_ns > self.deadline_ns:
            self.overruns += 1

    def summary(self) -> dict[str, float]:
        late = np.asarray(self.lateness or [0], dtype=np.float64) / 1e3
        dur = np.asarray(self.durations or [0], dtype=np.float64) / 1e3
        return {
            "steps": len(self.lateness),
            "jitter_mean_us": float(late.mean()),
            "jitter_p50_us": float(np.percentile(late, 50)),
            "jitter_p99_us": float(np.percentile(late, 99)),
            "jitter_p999_us": float(np.percentile(late, 99.9)),
            "jitter_max_us": float(late.max()),
            "step_mean_us": float(dur.mean()),
            "step_max_us": float(dur.max()),
            "overruns": self.overruns,
            "skipped": self.skipped,
        }


def spin_for(pacing, processes: int) -> int:
    """The pacer's spin time for a run: the given ``spin_ns``, else spin only if every process has a CPU."""
    import os

    if pacing.spin_ns is not None:
        return pacing.spin_ns
    return SPIN_NS if processes <= (os.cpu_count() or 1) else 0
