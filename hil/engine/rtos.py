"""A real-time process's requests to the OS, made where the engine starts stepping: after every node is set
up and open, before the first step (so that setup's allocations are frozen out of the garbage collector,
and the watchdog thread exists to be given a priority above the loop's).

The stepping thread gets the policy, priority and CPUs of its process group (``Pacing.settings_for``); the
watchdog thread runs one priority above it on any CPU, so that a runaway step under SCHED_FIFO is still
interrupted (``realtime.step_budget``); the pacer then sleeps to every deadline instead of spinning, and
sleeps even when late, so that a FIFO loop always yields its CPU (``hil.time.realtime.Pacer``)."""

from __future__ import annotations

import os

from hil.engine.system import Pacing
from hil.engine.watchdog import Watchdog
from hil.time.rtsettings import Applied, Outcome, apply

#: Under a real-time policy the pacer spins this long before a deadline (the wake-up latency of a sleep).
RT_SPIN_NS = 30_000
#: The step budget under a real-time policy when the scenario names none (wall seconds).
RT_STEP_BUDGET_S = 1.0


def apply_realtime(pacing: Pacing, hosts: list, clock, dog: Watchdog) -> Applied:
    """Ask the OS for this process's settings (its group: the first host's), wire the outcome into the
    pacer and the watchdog; returns what was applied (``restore()`` undoes it)."""
    settings = pacing.settings_for(hosts[0].member.process if hosts else "")
    applied = apply(settings)
    rt = settings.realtime_policy and os.sched_getscheduler(0) in (os.SCHED_FIFO, os.SCHED_RR)
    pacer = clock.pacer
    if rt:
        if pacing.spin_ns is None:  # a FIFO thread's sleep wakes nearly on time (no timer slack): spin only
            pacer.spin_ns = RT_SPIN_NS  # the last few µs, so that lower priorities keep the CPU meanwhile
        pacer.always_yield = True
        _watchdog_above(dog, os.sched_getparam(0).sched_priority, applied)
    if applied.collector is not None:
        pacer.slack = applied.collector.in_slack
    budget_ns = pacing.step_budget_ns
    if budget_ns is not None or rt:
        dog.budget_steps(budget_ns / 1e9 if budget_ns is not None else RT_STEP_BUDGET_S)
    return applied


def _watchdog_above(dog: Watchdog, priority: int, applied: Applied) -> None:
    """The watchdog's thread one priority above the loop (it sleeps but for a moment every 0.1 s)."""
    tid = dog.thread_id
    if tid is None:
        return
    try:
        os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(min(99, priority + 1)))
    except OSError as exc:
        applied.outcomes.append(Outcome(
            "watchdog", f"SCHED_FIFO {min(99, priority + 1)}", "not given",
            f"realtime: the watchdog thread could not be given priority {priority + 1} ({exc.strerror}): a "
            f"runaway step may hold its CPU until it returns"))
    else:
        applied.outcomes.append(Outcome("watchdog", f"SCHED_FIFO {min(99, priority + 1)}",
                                        f"SCHED_FIFO {os.sched_getparam(tid).sched_priority}"))
