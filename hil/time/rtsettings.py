"""What a real-time process asks the OS for, and what it got: scheduling policy and priority, CPU affinity,
locked memory, and Python's garbage collector kept out of the steps.

Each setting is applied to the stepping thread (Linux schedules threads: policy and affinity set here
belong to the thread that calls ``apply``, and to threads it starts later), reported as asked vs got, and
undone by ``restore`` (a test runs many runs in one process). A setting the OS refuses is a one-line
warning that names it and how to grant it, never an exception: the run goes on without it, and says so.

The garbage collector: ``slack`` collects everything reachable once, freezes it (``gc.freeze``: setup's
objects are never scanned again), disables the automatic collector and collects the young generation only
in a step's slack, when the pacer is about to sleep long enough for it (``Collector.in_slack``); ``off``
never collects during the run unless the objects allocated since pass ``OFF_BOUND`` (then in the slack, and
counted as forced). The stepping loop allocates little (the statistics are preallocated: ``StepStats``), so
a 1 kHz run collects a few times a second.
"""

from __future__ import annotations

import ctypes
import gc
import os
import sys
import time
from dataclasses import dataclass, field

POLICIES = {"other": os.SCHED_OTHER, "fifo": os.SCHED_FIFO, "rr": os.SCHED_RR}
_NAMES = {v: f"SCHED_{k.upper()}" for k, v in POLICIES.items()}
MCL_CURRENT, MCL_FUTURE = 1, 2
#: ``gc: slack``: collect in a step's slack only if the pacer will sleep at least this long afterwards.
GC_SLACK_NS = 400_000
#: ``gc: off``: this many new container objects (``gc.get_count()[0]``) force a collection in the slack.
OFF_BOUND = 2_000_000

_HOW_NICE = ("run as root, or grant CAP_SYS_NICE (setcap cap_sys_nice+ep {exe}), or raise RLIMIT_RTPRIO "
             "(ulimit -r 99; limits.conf: '@realtime - rtprio 99')")
_HOW_MLOCK = "run as root, or raise RLIMIT_MEMLOCK (ulimit -l unlimited; limits.conf: '@realtime - memlock unlimited')"


@dataclass(frozen=True)
class RtSettings:
    """What one process asks for. ``priority`` 1-99 for fifo/rr; ``cpus`` None: the OS's choice."""

    policy: str = "other"
    priority: int = 0
    cpus: tuple[int, ...] | None = None
    mlock: bool = False
    gc: str = "default"  # default | slack | off

    @property
    def asks(self) -> bool:
        return self != RtSettings()

    @property
    def realtime_policy(self) -> bool:
        return self.policy in ("fifo", "rr")


@dataclass
class Outcome:
    """One setting: what was asked, what the process has now, and a warning when the OS refused."""

    setting: str
    asked: str
    got: str
    warning: str = ""

    def line(self) -> str:
        return f"{self.setting}: asked {self.asked}, got {self.got}"


class Collector:
    """The garbage collector during the run (``gc: slack | off``): collections only in a step's slack."""

    def __init__(self, mode: str):
        self.mode = mode
        self.collections = 0
        self.forced = 0
        self.max_ns = 0
        self.total_ns = 0

    def in_slack(self, slack_ns: int) -> None:
        """The pacer is about to sleep ``slack_ns``: collect now if it is worth it and fits."""
        if slack_ns < GC_SLACK_NS:
            return
        young = gc.get_count()[0]
        if self.mode == "off":
            if young < OFF_BOUND:
                return
            self.forced += 1
        elif young < gc.get_threshold()[0]:
            return
        t = time.perf_counter_ns()
        # The young generations only (their size is bounded by the thresholds: tens of µs); the oldest, whose
        # collection costs milliseconds after an import, waits for the end of the run.
        gc.collect(1 if gc.get_count()[1] >= gc.get_threshold()[1] else 0)
        d = time.perf_counter_ns() - t
        self.collections += 1
        self.total_ns += d
        self.max_ns = max(self.max_ns, d)

    def summary(self) -> str:
        if not self.collections:
            return "no collection during the run"
        forced = f", {self.forced} forced by the bound" if self.forced else ""
        return (f"{self.collections} collections in the slack{forced}, max {self.max_ns / 1e3:.0f} µs, "
                f"total {self.total_ns / 1e6:.1f} ms")


@dataclass
class Applied:
    """The settings as applied in this process: the outcomes, the collector, and how to undo them."""

    settings: RtSettings
    outcomes: list[Outcome] = field(default_factory=list)
    collector: Collector | None = None
    _undo: list = field(default_factory=list)

    @property
    def warnings(self) -> list[str]:
        return [o.warning for o in self.outcomes if o.warning]

    def lines(self) -> list[str]:
        out = [o.line() for o in self.outcomes]
        if self.collector is not None:
            out.append(f"gc during the run: {self.collector.summary()}")
        return out

    def restore(self) -> None:
        """Undo what ``apply`` did, newest first (a failure to undo is ignored: the process keeps it)."""
        while self._undo:
            try:
                self._undo.pop()()
            except OSError:
                pass


def _policy_text(policy: int, priority: int) -> str:
    name = _NAMES.get(policy, str(policy))
    return f"{name} {priority}" if policy in (os.SCHED_FIFO, os.SCHED_RR) else name


def _libc():
    return ctypes.CDLL(None, use_errno=True)


def locked_kib() -> int:
    """This process's locked memory (VmLck of /proc/self/status), KiB; 0 where unknown."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmLck:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def apply(settings: RtSettings) -> Applied:
    """Ask the OS for ``settings`` for the calling thread (and this process's memory); never raises."""
    done = Applied(settings)
    if not settings.asks:
        return done
    if settings.policy != "other" or settings.priority:
        _apply_policy(settings, done)
    if settings.cpus is not None:
        _apply_cpus(settings, done)
    elif settings.realtime_policy and len(os.sched_getaffinity(0)) > 1:
        # No CPUs named: keep the first for everything else. Several FIFO loops that together want more than
        # the CPUs they share would starve every other thread (their own Zenoh threads too: with RT
        # throttling off, for good); on the other CPUs they only compete with each other.
        _apply_cpus(RtSettings(cpus=tuple(sorted(os.sched_getaffinity(0))[1:])), done, note=" (default: all but the first)")
    if settings.mlock:
        _apply_mlock(done)
    if settings.gc != "default":
        _apply_gc(settings, done)
    return done


def _apply_policy(s: RtSettings, done: Applied) -> None:
    before = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    asked = _policy_text(POLICIES[s.policy], s.priority)
    warning = ""
    try:
        os.sched_setscheduler(0, POLICIES[s.policy], os.sched_param(s.priority if s.realtime_policy else 0))
        done._undo.append(lambda: os.sched_setscheduler(0, before[0], os.sched_param(before[1])))
    except OSError as exc:
        warning = (f"realtime.policy/priority: {asked} refused ({exc.strerror}): "
                   + _HOW_NICE.format(exe=os.path.realpath(sys.executable)))
    got = _policy_text(os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    done.outcomes.append(Outcome("scheduling", asked, got, warning))


def _apply_cpus(s: RtSettings, done: Applied, note: str = "") -> None:
    before = os.sched_getaffinity(0)
    asked = ",".join(map(str, s.cpus)) + note
    warning = ""
    try:
        os.sched_setaffinity(0, s.cpus)
        done._undo.append(lambda: os.sched_setaffinity(0, before))
    except OSError as exc:
        online = ",".join(map(str, sorted(os.sched_getaffinity(0))))
        warning = (f"realtime.cpus: CPUs {asked} refused ({exc.strerror}): this process may use CPUs {online}; "
                   f"name CPUs among them (a cpuset or container may restrict them)")
    got = ",".join(map(str, sorted(os.sched_getaffinity(0))))
    done.outcomes.append(Outcome("cpus", asked, got, warning))


def _apply_mlock(done: Applied) -> None:
    libc = _libc()
    warning = ""
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        err = ctypes.get_errno()
        warning = f"realtime.mlock: mlockall refused ({os.strerror(err)}): {_HOW_MLOCK}"
    else:
        done._undo.append(libc.munlockall)
    kib = locked_kib()
    done.outcomes.append(Outcome("mlock", "all memory locked (current and future)",
                                 f"{kib / 1024:.0f} MiB locked" if kib else "nothing locked", warning))


def _apply_gc(s: RtSettings, done: Applied) -> None:
    was_enabled = gc.isenabled()
    gc.collect()
    gc.freeze()  # what setup built is never scanned again
    gc.disable()

    def undo() -> None:
        gc.unfreeze()
        if was_enabled:
            gc.enable()

    done._undo.append(undo)
    done.collector = Collector(s.gc)
    frozen = gc.get_freeze_count()
    asked = {"slack": "frozen after setup, collected in a step's slack",
             "off": f"frozen after setup, no collection (unless {OFF_BOUND:,} new objects)"}[s.gc]
    done.outcomes.append(Outcome("gc", asked, f"{frozen:,} objects frozen, automatic collection off"))
