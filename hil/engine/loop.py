"""The one stepping loop. Every layout and clock runs its local nodes here: the schedule, the order within
a tick, sampled-data visibility, out-of-bus traffic sync, the watchdog, statistics and progress. The clock
(virtual or paced) says when a tick may run; the transport (local, or Zenoh between processes) says what
a step must wait for and where samples go.

Out-of-bus traffic (CAN frames, MAVLink datagrams) in virtual time: before a node's step at ``t``, each of
its devices is synced to the number of messages every *other* node had sent on that device before ``t`` —
the local nodes' counts as of the start of the tick, plus what the transport knows of other processes.
"""

from __future__ import annotations

import time
from typing import Callable, Iterator

from hil.engine.clock import PacedClock, VirtualClock
from hil.engine.host import NodeHost
from hil.engine.local import LocalTransport
from hil.engine.rtos import apply_realtime
from hil.engine.system import System
from hil.engine.transport import Transport
from hil.engine.watchdog import Watchdog
from hil.node import NodeError
from hil.time.rtsettings import Applied
from hil.time.schedule import Schedule

#: How often (simulated ns) the progress callback is told the time.
PROGRESS_NS = 100_000_000


class Engine:
    def __init__(self, system: System, hosts: list[NodeHost], *, clock: VirtualClock | PacedClock | None = None,
                 transport: Transport | None = None, progress: Callable[[int], None] | None = None,
                 end_ns: int | None = None):
        self.system, self.hosts = system, hosts
        self.clock = clock or VirtualClock()
        self.transport: Transport = transport or LocalTransport(system)
        self.progress = progress
        self.steps = 0  # ticks run
        self.t_ns = 0  # the next tick is at or after this
        self.end_ns = system.end_ns if end_ns is None else end_ns
        self._synced = [h for h in hosts if h.node.exchanges]
        self._exchanges, self._others = _device_plans(hosts)
        self._ticks: Iterator[tuple[int, list[int]]] | None = None
        self._next: tuple[int, list[int]] | None = None
        self._last_report = 0
        self._dog: Watchdog | None = None
        self._order = list(range(len(hosts)))
        #: Real time: what this process asked the OS for and got (``hil.time.rtsettings.Applied``).
        self.realtime: Applied | None = None
        #: What went wrong in the nodes' ``stop()`` (reported with the run's outcome).
        self.stop_errors: list[str] = []

    @property
    def stats(self) -> dict:
        return self.clock.stats

    def realtime_report(self) -> dict[str, list[str]]:
        """Real time: what this process asked the OS for and got, and the warnings (empty: nothing asked)."""
        rt = self.realtime
        if rt is None or not rt.settings.asks:
            return {}
        return {"settings": rt.lines(), "warnings": rt.warnings}

    # -- lifecycle ----------------------------------------------------------------------------------
    def start(self, t_ns: int = 0) -> None:
        # The order within a tick: by deadline in real time (the earliest first), then as declared. Steps of
        # one tick never see each other's samples (sampled data: a wire delivers after at least 1 ns), so no
        # data dependency constrains it; in virtual time the declared order is kept.
        stats = self.clock.stats if self.clock.paces else {}
        self._order = sorted(range(len(self.hosts)), key=lambda i: (
            stats[self.hosts[i].name].deadline_ns if self.hosts[i].name in stats else 0, i))
        entries = [(h.name, h.member.period_ns, h.member.offset_ns) for h in (self.hosts[i] for i in self._order)]
        self._ticks = iter(Schedule(entries, self.end_ns))
        self._next = next(self._ticks, None)
        for host in self.hosts:
            self._watched(f"{host.label} in start", lambda: host.start(t_ns))
        self.transport.started(self.hosts)

    def _watched(self, what: str, fn: Callable[[], None]) -> None:
        if self._dog is None:
            fn()
        else:
            self._dog.call(what, fn)

    def run(self) -> None:
        """Open, start, run every tick to the end, finish with the transport, stop: every phase watched (a
        node that does not come back is named), every node stopped whatever happened. A failure in ``stop``
        ends an otherwise good run; after another failure it is kept in ``stop_errors``."""
        with Watchdog(self.system.stall_timeout_s) as dog:
            self._dog = dog
            applied = None
            try:
                for host in self.hosts:
                    dog.call(f"{host.label} in open", host.open)
                self.start(0)
                if self.clock.paces:  # after setup, open and start (their objects frozen), before the first step
                    applied = self.realtime = apply_realtime(self.system.pacing, self.hosts, self.clock, dog)
                    if self.clock.rebase:
                        self.clock.pacer.t0_ns = time.monotonic_ns()
                self.run_until(self.end_ns + 1)  # the last tick is at the end itself
                self.transport.finish(self.end_ns, self.clock.stats, self.realtime_report())
            except KeyboardInterrupt:
                fired = dog.take()
                if fired:
                    raise dog.error(fired) from None
                raise
            finally:
                dog.disarm()
                if applied is not None:
                    applied.restore()
                self.stop()
            if self.stop_errors:
                raise NodeError("; ".join(self.stop_errors))

    def stop(self) -> None:
        """Stop every node, each watched; failures go to ``stop_errors`` (the run's own outcome comes first)."""
        self.transport.stopping()
        interrupted = None
        for host in self.hosts:
            try:
                self._watched(f"{host.label} in stop", host.stop)
            except NodeError as exc:
                self.stop_errors.append(str(exc))
            except KeyboardInterrupt as exc:  # the user's: stop the others first
                interrupted = exc
        if interrupted is not None:
            raise interrupted

    # -- the loop -----------------------------------------------------------------------------------
    def _calls(self) -> list[tuple]:
        """What every step needs of its host, in the schedule's order, looked up once rather than per step:
        the host, its label, the node (not its ``step``: a node may rebind it as it runs), its device plan
        (virtual time only) and the transport's hooks around its step."""
        synced = bool(self._synced) and self.clock.virtual
        out = []
        for i in self._order:
            h = self.hosts[i]
            out.append((h, h.label, h.node, self._others[i] if synced else None, *self.transport.hooks(h)))
        return out

    def run_until(self, end_ns: int) -> None:
        """Run every tick before ``end_ns`` (:func:`_run_ticks`)."""
        _run_ticks(self, end_ns)


def _run_ticks(engine: Engine, end_ns: int) -> None:
    """``engine``'s ticks before ``end_ns``: per due host the transport's wait, its inputs and devices synced
    (``prepare``), the step (``NodeHost.step``, inlined: this is every step's path), the transport's
    acknowledgement; per tick the transport's ``after_tick`` and progress. (A function of its own: compiled,
    its host, node and watchdog are typed (``loop.pxd``), their calls and the node's ``now_ns`` C-level.)"""
    clock, transport, dog, progress = engine.clock, engine.transport, engine._dog, engine.progress
    exchanges = engine._exchanges if engine._synced and clock.virtual else None
    paced = clock.paces
    calls, ticks, tick = engine._calls(), engine._ticks, engine._next
    try:
        while tick is not None and tick[0] < end_ns:
            t, due = tick
            late = clock.wait_until(t) if paced else 0
            counts = [ex.sent for ex in exchanges] if exchanges is not None else None  # before this tick
            for i in due:
                host, label, node, plan, before, elsewhere, after = calls[i]
                if paced:
                    if not clock.admit(host.name, late):
                        continue
                    started = clock.begin(host.name)
                if before is not None:
                    before(t)
                others = _others_sent(plan, elsewhere, counts, t) if plan is not None else None  # (may wait)
                if dog is not None:
                    dog.arm(label, t)
                host.prepare(t, others)
                node.now_ns = t
                try:
                    node.step(t)
                except (NodeError, KeyboardInterrupt):
                    raise
                except (Exception, SystemExit) as exc:
                    raise host.step_error(t, exc) from exc
                if after is not None:
                    after(t)
                if paced:
                    clock.end(host.name, t, started)
            if dog is not None:
                dog.disarm()
            transport.after_tick(t)
            engine.steps += 1  # (the runner reads these two as the run goes)
            engine.t_ns = t + 1
            if progress is not None and t - engine._last_report >= PROGRESS_NS:
                engine._last_report = t
                progress(t)
            tick = next(ticks, None)
    finally:
        engine._next = tick  # (the tick that failed, if one did: as the runner found it)
    engine.t_ns = max(engine.t_ns, end_ns)


def _device_plans(hosts: list[NodeHost]) -> tuple[list, list[tuple[tuple[str, tuple[int, ...]], ...] | None]]:
    """The device-traffic arithmetic as indices, once: every local exchange, and per host the devices it
    syncs with the exchanges of the *other* local hosts on each (what they sent before a tick is theirs)."""
    exchanges = [ex for h in hosts for ex in h.node.exchanges]
    plans: list[tuple[tuple[str, tuple[int, ...]], ...] | None] = []
    for h in hosts:
        mine = h.node.exchanges
        devices = dict.fromkeys(ex.device for ex in mine)
        plans.append(tuple(
            (dev, tuple(j for j, ex in enumerate(exchanges) if ex.device == dev and not any(ex is m for m in mine)))
            for dev in devices) if mine else None)
    return exchanges, plans


def _others_sent(plan, elsewhere: Callable[[str, int], int] | None, counts: list[int], t: int) -> dict[str, int]:
    """What every other node had sent on each of a host's devices before ``t``: the local ones (``counts``,
    as of the tick's start: this host has not stepped yet) and, from the transport, those elsewhere."""
    others = {}
    for dev, idx in plan:
        n = elsewhere(dev, t) if elsewhere is not None else 0
        for j in idx:
            n += counts[j]
        others[dev] = n
    return others
