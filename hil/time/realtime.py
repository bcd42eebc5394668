"""Real-time pacing on the monotonic clock, with per-node lateness, overrun and deadline statistics.

This machine class is noisy (a VM that gets descheduled for milliseconds), so the statistics report tails
rather than promise them; the overrun policy decides what happens to steps that are already late.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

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


#: A paced thread that finds its deadline passed still sleeps this long: a SCHED_FIFO loop that never slept
#: would keep every lower-priority thread off its CPU (with RT throttling off, for good).
YIELD_NS = 20_000


class Pacer:
    """Maps simulated time to the monotonic clock: simulated t happens at ``t0 + t / speed``.

    ``spin_ns``: how long before a deadline to stop sleeping and spin. Spinning buys precision with CPU,
    which is right for one process on its own core and wrong for several processes sharing few cores, and
    wrong under a real-time policy, whose sleeps wake on time (no timer slack) and whose spin would keep
    the CPU from everything below it. ``always_yield``: sleep even when the deadline has passed (a FIFO
    loop). ``slack(ns)``: called before each sleep with its length (the garbage collector's chance).
    """

    def __init__(self, speed: float = 1.0, t0_ns: int | None = None, spin_ns: int = SPIN_NS,
                 always_yield: bool = False, slack: Callable[[int], None] | None = None):
        if speed <= 0:
            raise ValueError("speed must be positive")
        self.speed, self.spin_ns = speed, spin_ns
        self.always_yield, self.slack = always_yield, slack
        self.t0_ns = time.monotonic_ns() if t0_ns is None else t0_ns

    def wall_of(self, t_ns: int) -> int:
        return self.t0_ns + int(t_ns / self.speed)

    def sim_now(self) -> int:
        return int((time.monotonic_ns() - self.t0_ns) * self.speed)

    def wait_until(self, t_ns: int) -> int:
        """Block until simulated ``t_ns`` is due; return how late we are, in wall ns (>= 0)."""
        target = self.wall_of(t_ns)
        now = time.monotonic_ns()
        if self.slack is not None and target - now > 0:
            self.slack(target - now)
            now = time.monotonic_ns()
        if target - now > self.spin_ns:
            time.sleep((target - now - self.spin_ns) / 1e9)
        elif self.always_yield and now >= target:
            time.sleep(YIELD_NS / 1e9)
        while (now := time.monotonic_ns()) < target:
            if not self.spin_ns:
                time.sleep(max(0, target - now) / 1e9)
        return now - target


@dataclass(frozen=True)
class Budget:
    """A real-time run's budget: per node, how many late steps (a count, or a share of its steps as
    ``"0.5%"``) and how late a step may start (ns; None: its deadline). ``nodes`` overrides per node."""

    max_late_steps: int | str = "1%"
    max_lateness_ns: int | None = None
    nodes: dict[str, tuple[int | str | None, int | None]] = field(default_factory=dict)

    def lateness_ns(self, node: str, deadline_ns: int) -> int:
        own = self.nodes.get(node, (None, None))[1]
        return own if own is not None else self.max_lateness_ns if self.max_lateness_ns is not None else deadline_ns

    def allowed(self, node: str, steps: int) -> int:
        """Late steps ``node`` may have out of ``steps``."""
        own = self.nodes.get(node, (None, None))[0]
        return allowance(own if own is not None else self.max_late_steps, steps)

    def spec(self, node: str) -> int | str:
        own = self.nodes.get(node, (None, None))[0]
        return own if own is not None else self.max_late_steps

    def judge(self, stats: dict[str, dict[str, float]]) -> list[str]:
        """Per node over its budget, why (``stats``: ``StepStats.summary()`` by node); empty: real time held."""
        out = []
        for node, s in stats.items():
            planned = int(s["steps"] + s["skipped"])
            late, allowed = int(s.get("late", s["skipped"])), self.allowed(node, planned)
            if late > allowed:
                out.append(f"node {node!r} {late} of {planned} steps late ({int(s['skipped'])} skipped, "
                           f"{int(s['overruns'])} past the deadline; max_late_steps {self.spec(node)!r}: {allowed})")
        return out


def allowance(spec: int | str, steps: int) -> int:
    """``max_late_steps`` as a count for ``steps`` steps: an int as it is, ``"N%"`` rounded down."""
    if isinstance(spec, int):
        return spec
    return int(parse_share(spec) * steps)


def parse_share(text: str) -> float:
    """``"0.5%"`` -> 0.005; ValueError otherwise."""
    body = text.strip()
    if not body.endswith("%"):
        raise ValueError(f"a count of steps or a share like '0.5%', got {text!r}")
    value = float(body[:-1])
    if not 0 <= value <= 100:
        raise ValueError(f"a share between 0% and 100%, got {text!r}")
    return value / 100


class StepStats:
    """Per-node real-time statistics, in arrays sized for the run (no allocation a step).

    ``lateness``: how much later than its release a step started, its release being the tick's time
    plus the steps run before it in this tick by the same thread (so another node's step is never
    counted as this node's lateness: docs/engine.md, "Lateness"); ``response``: end of the step against
    the tick's time (what the deadline is about); ``durations``: the step itself. A step is *late* when it
    started more than ``max_lateness_ns`` after its release or ended after its deadline; ``skipped``
    steps (policy ``skip``) are late too."""

    def __init__(self, period_ns: int, deadline_ns: int, capacity: int = 1024, max_lateness_ns: int | None = None):
        self.period_ns, self.deadline_ns = period_ns, deadline_ns
        self.max_lateness_ns = deadline_ns if max_lateness_ns is None else max_lateness_ns
        self.n = 0
        self._late = np.zeros(max(capacity, 1), dtype=np.int64)
        self._resp = np.zeros_like(self._late)
        self._dur = np.zeros_like(self._late)
        self.overruns = 0  # steps that ended after their deadline
        self.skipped = 0  # steps dropped by the "skip" policy
        self.late = 0  # steps run late (lateness beyond the budget's, or an overrun)

    @property
    def lateness(self) -> np.ndarray:
        return self._late[:self.n]

    @property
    def responses(self) -> np.ndarray:
        return self._resp[:self.n]

    @property
    def durations(self) -> np.ndarray:
        return self._dur[:self.n]

    def add(self, late_ns: int, duration_ns: int, response_ns: int | None = None) -> None:
        n = self.n
        if n == len(self._late):  # (more steps than planned: a catch-up run past its end)
            for name in ("_late", "_resp", "_dur"):
                setattr(self, name, np.concatenate([getattr(self, name), np.zeros_like(getattr(self, name))]))
        response = late_ns + duration_ns if response_ns is None else response_ns
        self._late[n] = late_ns
        self._resp[n] = response
        self._dur[n] = duration_ns
        self.n = n + 1
        over = response > self.deadline_ns
        if over:
            self.overruns += 1
        if over or late_ns > self.max_lateness_ns:
            self.late += 1

    def summary(self) -> dict[str, float]:
        late = (self.lateness if self.n else np.zeros(1, np.int64)).astype(np.float64) / 1e3
        dur = (self.durations if self.n else np.zeros(1, np.int64)).astype(np.float64) / 1e3
        resp = (self.responses if self.n else np.zeros(1, np.int64)).astype(np.float64) / 1e3
        p50, p99, p999 = np.percentile(late, [50, 99, 99.9])
        return {
            "steps": self.n,
            "jitter_mean_us": float(late.mean()),
            "jitter_p50_us": float(p50),
            "jitter_p99_us": float(p99),
            "jitter_p999_us": float(p999),
            "jitter_max_us": float(late.max()),
            "response_p99_us": float(np.percentile(resp, 99)),
            "response_max_us": float(resp.max()),
            "step_mean_us": float(dur.mean()),
            "step_max_us": float(dur.max()),
            "deadline_us": self.deadline_ns / 1e3,
            "max_lateness_us": self.max_lateness_ns / 1e3,
            "overruns": self.overruns,
            "skipped": self.skipped,
            "late": self.late + self.skipped,
        }


def spin_for(pacing, processes: int) -> int:
    """The pacer's spin time for a run: the given ``spin_ns``, else spin only if every process has a CPU."""
    import os

    if pacing.spin_ns is not None:
        return pacing.spin_ns
    return SPIN_NS if processes <= (os.cpu_count() or 1) else 0
