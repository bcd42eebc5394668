"""A node process's side of a run spread over processes (``hil.engine.remote`` says how they keep in
lockstep): it steps its nodes as far as their inputs and devices allow and the lead window ahead of what
the leader has recorded, acknowledges every step, hears the leader's go, stop and abort, and ends its run
when the leader's liveliness token leaves the bus (``RunLost``)."""

from __future__ import annotations

import collections
import threading
from functools import partial
from typing import Any, Callable

import zenoh

from hil.bus import keys
from hil.bus.auth import FrameSigner
from hil.bus.session import token_alive
from hil.engine import inbox, protocol
from hil.engine.host import NodeHost
from hil.engine.local import LocalTransport
from hil.engine.remote import (BATCH_NS, BATCH_TICKS, EVERY_TICK, LEAD_WINDOW_NS, RUNNER_KEY, ProcessLink, RunAborted, RunLost,
                               _proc_key, crossing)
from hil.engine.system import System
from hil.engine.transport import StepHooks
from hil.time.duration import format_ns


class ZenohFollower:
    """``local``: the nodes of this process; ``signer`` (the run's secret) tags every frame sent and checks
    every frame received; ``records``: the topics the runner records (None: it records nothing), which with
    those read in other processes are all that go in this process's frames (``remote.crossing``);
    ``sockets``: the frames go and come over these instead of Zenoh (``hil.engine.sockets``)."""

    def __init__(self, system: System, session: zenoh.Session, local: list[str], *, signer: FrameSigner | None = None,
                 records: Callable[[str], bool] | None = None, sockets: Any = None):
        self.system, self.session, self.virtual = system, session, system.virtual
        self.link = ProcessLink(system, session, local, signer=signer)
        self.link.sockets = sockets
        self.link.watch = self._watch
        self.local = LocalTransport(system, session=session, mirror=True, forward=self.link.outbox,
                                    forwards=crossing(system, records))
        self._subs: list[Any] = []
        self._hosts: list[NodeHost] = []
        self._ticks = 0

    @property
    def peers(self) -> dict:
        return self.link.peers

    @property
    def dropped(self) -> collections.Counter:
        """Frames from the bus that were not taken here, by reason."""
        return self.link.dropped

    @property
    def control(self) -> protocol.Control | None:
        """The leader's last word."""
        return self.link.control

    # -- building -----------------------------------------------------------------------------------
    def wire(self, hosts: list[NodeHost]) -> None:
        """These nodes' outputs; subscriptions to the leader's word and token and to the frames of the
        processes they wait on (producers of their inputs, other users of their devices)."""
        self.local.wire(hosts)
        self._hosts = hosts
        link, s, run = self.link, self.session, self.system.run_id
        link.wire(hosts)
        for source in link.feeds:
            link.have[source] = 0
        wanted = {src.partition("/")[0] for src in link.feeds}
        for h in hosts:
            for dev in self.system.member(h.name).exchanges:
                wanted |= {p.member.name for p in link.by_device.get(dev, [])}
        procs = sorted({self.system.member(name).process for name in wanted})
        frames = [keys.control_key(run, "ack", _proc_key(proc)) for proc in procs]
        if link.sockets is not None:  # the frames come over sockets; the rest wakes the main thread's poll
            link.inbox.wake_by(link.sockets.wake_fd)
            frames = []
        elif procs and inbox.fifo_receive():  # the main thread blocks in Zenoh's FIFO (``hil.engine.inbox``) ...
            others = set(self.system.processes()) - {hosts[0].member.process}
            if len(procs) == 1 or set(procs) == others:  # ... on one key: one process's, or every other's
                key = frames[0] if len(procs) == 1 else keys.control_key(run, "ack", "*")
                wake = protocol.encode(protocol.Frame(acks=[]))
                self._subs.append(link.inbox.subscribe_fifo(s, key, frames[0], wake, link.tag(frames[0], wake)))
                frames = []
        take = link.inbox.callback()
        self._subs.append(s.declare_subscriber(link.ctl_key, take))
        self._subs.append(s.liveliness().declare_subscriber(keys.control_key(run, "alive", RUNNER_KEY), take,
                                                            history=True))
        for key in frames:
            self._subs.append(s.declare_subscriber(key, take))
        if hosts and self.virtual:
            threading.Thread(target=link.flush_long_steps, name="hil-long-step", daemon=True).start()

    # -- the engine's hooks (``hil.engine.transport.Transport``) -------------------------------------
    def hooks(self, host: NodeHost) -> StepHooks:
        return StepHooks(partial(self._before, host), partial(self.link.sent_elsewhere, host),
                         partial(self.link.ack, host))

    def _before(self, host: NodeHost, t_ns: int) -> None:
        link = self.link
        link.pump()
        if not self.virtual:  # nobody waits in real time: hear the leader's abort here
            if link.control is not None and link.control.op == "abort":
                raise RunAborted("the run was stopped by the runner")
            return
        if t_ns > link.recorded_said + LEAD_WINDOW_NS:  # ahead of what the run has recorded: let the others catch up
            link.wait(lambda: t_ns <= link.recorded_said + LEAD_WINDOW_NS,
                      lambda: f"the recording to reach {format_ns(t_ns - LEAD_WINDOW_NS)} (it holds what is before "
                              f"{format_ns(link.recorded_said + 1)}; a node process runs at most "
                              f"{format_ns(LEAD_WINDOW_NS)} ahead of it)",
                      host.name, t_ns)
        link.wait_inputs(host, t_ns)

    def started(self, hosts: list[NodeHost]) -> None:
        for h in hosts:
            self.link.ack(h, protocol.STARTED)
        self.link.send()

    def after_tick(self, t_ns: int) -> None:
        # Virtual time: a process that runs ahead sends every BATCH_TICKS ticks; one that is waited on
        # sends when it waits itself (``ProcessLink.wait``), i.e. every tick in lockstep.
        link = self.link
        link.held += 1
        if (not self.virtual or link.held >= BATCH_TICKS or t_ns - link.held_since >= BATCH_NS
                or (EVERY_TICK and link.blocked and link.waited_on)):
            link.send()
        link.blocked = False
        if link.runner_gone:  # real time waits on nothing: look every tick
            self._check_runner()
        self._ticks += 1
        if self.virtual and self._ticks % 64 == 0:
            for peer in self.peers.values():
                peer.prune(t_ns)

    def finish(self, end_ns: int, stats: dict[str, Any], realtime: dict[str, list[str]] | None = None) -> None:
        """Say so, with final counts and statistics; return when the runner says stop."""
        for h in self._hosts:
            st = stats.get(h.name)
            first = h is self._hosts[0]  # (once a process)
            self.link.ack(h, end_ns, done=True, stats=st.summary() if st is not None else None,
                          dropped=dict(self.dropped) if first else {}, realtime=(realtime or {}) if first else {})
        self.link.send()
        self.wait_control("stop")

    def stopping(self) -> None:
        self.local.stopping()

    # -- the leader ---------------------------------------------------------------------------------
    def _watch(self) -> None:
        if self.link.control is not None and self.link.control.op == "abort":
            raise RunAborted("the run was stopped by the runner")
        if self.link.runner_gone:
            self._check_runner()
        if self.link.sockets is not None and RUNNER_KEY in self.link.sockets.lost:
            raise RunLost(f"lost the runner of run {self.system.run_id!r}: its socket closed (it died)")

    def _check_runner(self) -> None:
        """Raise ``RunLost`` if the leader's token went away and does not answer any more."""
        if self.link.runner_gone:
            if not token_alive(self.session, keys.control_key(self.system.run_id, "alive", RUNNER_KEY)):
                raise RunLost(f"lost the runner of run {self.system.run_id!r}: its session left the bus (it died, "
                              f"or the link to it or the router went down)")
            self.link.runner_gone = False

    def failed(self, error: str, stall: bool) -> None:
        """This process's run ended in an error: the leader names it (once, by the first node)."""
        self.link.hold(protocol.Ack(node=self._hosts[0].name, done=True, error=error, stall=stall,
                                    dropped=dict(self.dropped)))
        self.link.send()

    def wait_control(self, op: str, timeout_s: float | None = None) -> protocol.Control:
        """Wait for the leader's ``op`` (``go``, ``stop``); an abort ends the wait too."""
        try:
            self.link.wait(lambda: self.control is not None and self.control.op == op, timeout_s=timeout_s)
        except RunAborted:
            pass
        return self.control

    def close(self) -> None:
        self.link.inbox.close()  # (first: no wake put on the session from here on)
        self.link.closed.set()
        for sub in self._subs:
            try:
                sub.undeclare()
            except Exception:
                pass
        self._subs = []
        self.local.close()
        if self.link.sockets is not None:  # (after the inbox: nothing wakes its pipe any more)
            self.link.sockets.close()
