"""The runner's side of a run spread over processes (``hil.engine.remote`` says how they keep in lockstep).

The leader hosts the timeline and records every sample of the run, flushing the recorder up to the time
all nodes have acknowledged and saying it on ``@ctl`` (``recorded``) each half lead window; it judges
stalls (no acknowledgement from anyone for ``stall_timeout``: the laggard is named with its step and what
it waits on) and dead processes (``alive()`` raises), and says go, stop and abort.
"""

from __future__ import annotations

import collections
import time
from functools import partial
from typing import Any, Callable

import zenoh

from hil.bus import keys
from hil.bus.auth import FrameSigner
from hil.bus.header import Header
from hil.engine import protocol
from hil.engine.host import NodeHost
from hil.engine.local import LocalTransport
from hil.engine.remote import (BATCH_NS, BATCH_TICKS, LEAD_WINDOW_NS, LEADER_POLL_S, LEADER_QUEUE, REALTIME_SLACK_NS,
                               RECORDED_EVERY_NS, RUNNER_KEY, ProcessLink, crossing)
from hil.engine.system import System
from hil.engine.transport import StepHooks
from hil.node import NodeError, RealTimeLost, StallError
from hil.time.duration import format_ns


class ZenohLeader:
    """``local``: the nodes of this process (the timeline). ``recorder`` keeps the topics ``records(topic)``
    accepts, the other processes' too (``schemas``: topic -> schema name); ``alive()`` raises for a dead node
    process; ``signer`` (the run's secret) tags every frame sent and checks every frame received; ``sockets``:
    the frames come and go over these (``hil.engine.sockets``), and ``lost(process)`` raises for a process
    whose socket closed before its end."""

    def __init__(self, system: System, session: zenoh.Session, local: list[str], *, recorder: Any = None,
                 records: Callable[[str], bool] | None = None, alive: Callable[[], None] | None = None,
                 schemas: dict[str, str] | None = None, signer: FrameSigner | None = None, sockets: Any = None,
                 lost: Callable[[str], None] | None = None):
        self.system, self.session, self.virtual = system, session, system.virtual
        self.link = ProcessLink(system, session, local, record=self._record, poll_s=LEADER_POLL_S, signer=signer)
        self.link.discard_unread = True  # nobody else reads the timeline's frames unless a node waits on it
        self.link.sockets, self._lost = sockets, lost
        self.link.watch, self.link.patience = self._watch, self._patience
        self.local = LocalTransport(system, recorder=recorder, records=records, session=session, mirror=True,
                                    forward=self.link.outbox)
        self._alive, self._schemas = alive or (lambda: None), schemas or {}
        # The node processes' samples that come in their frames (``remote.crossing``): what is waited for.
        self._crossing = crossing(system, None if recorder is None else records or (lambda topic: True))
        self._crossing_topics: dict[str, dict[str, str]] = {}  # node -> ``_topics``
        self._status: dict[str, protocol.Status] = {}  # node -> what it said it waits on
        self._subs: list[Any] = []
        self._token: Any = None
        self._recorded_upto = -1
        self._said_recorded = -1  # the time ``@recorded`` said last
        #: Virtual time: the furthest a node process's acknowledged step was ahead of what was recorded.
        self.lead_ns = 0

    @property
    def peers(self) -> dict:
        """Node name -> what this process knows of it (``hil.engine.remote._Peer``): every node process's."""
        return self.link.peers

    @property
    def dropped(self) -> collections.Counter:
        """Frames from the bus that were not taken here, by reason."""
        return self.link.dropped

    @property
    def recorder(self) -> Any:
        return self.local.recorder

    # -- building -----------------------------------------------------------------------------------
    def wire(self, hosts: list[NodeHost]) -> None:
        """The timeline's outputs; the recorder hears every frame of the run; every process's frames come in
        through one queue, taken in batches (no Python on a Zenoh thread, no wake-up a frame)."""
        self.local.wire(hosts)
        self.link.wire(hosts)
        s, run = self.session, self.system.run_id
        for peer in self.peers.values():
            for pname, port in peer.member.manifest.get("outputs", {}).items():
                if self.recorder is not None:
                    self.recorder.declare(f"{peer.member.name}/{pname}", port["unit"])
        self._subs.append(s.declare_subscriber(keys.control_key(run, "status", "*"), self._on_status))
        if self.link.sockets is None:  # (else they come over the sockets)
            self.link.acks = s.declare_subscriber(keys.control_key(run, "ack", "*"), zenoh.handlers.FifoChannel(LEADER_QUEUE))
            self._subs.append(self.link.acks)
        # Followers watch it: a partition or a router restart ends their run too, never a hang.
        self._token = s.liveliness().declare_token(keys.control_key(run, "alive", RUNNER_KEY))

    def _on_status(self, sample) -> None:
        """(zenoh-python's callback thread) What a node says it has been waiting on for a while."""
        st = self.link.frame(sample, protocol.decode_status)
        if st is None:
            return
        if st.node not in self.peers:
            self.link.drop("unknown source")
            return
        self._status[st.node] = st

    def _record(self, topic: str, header: Header, payload: bytes) -> None:
        """A sample of another process, recorded when the recording keeps it (until the run stops)."""
        recorder = self.local.recorder
        if recorder is not None and self.local.keeps(topic):
            recorder.add(topic, self._schemas.get(topic, "hil.Log"), header, payload)

    # -- the engine's hooks (``hil.engine.transport.Transport``) -------------------------------------
    def hooks(self, host: NodeHost) -> StepHooks:
        return StepHooks(partial(self._before, host), partial(self.link.sent_elsewhere, host),
                         partial(self.link.ack, host))

    def _before(self, host: NodeHost, t_ns: int) -> None:
        self.link.pump()
        if self.virtual:  # (its timeline is held back by ``after_tick``, not by a lead window)
            self.link.wait_inputs(host, t_ns)

    def started(self, hosts: list[NodeHost]) -> None:
        for h in hosts:
            self.link.ack(h, protocol.STARTED)
        self.link.send()

    def after_tick(self, t_ns: int) -> None:
        link = self.link
        link.held += 1
        if not self.virtual or link.held >= BATCH_TICKS or t_ns - link.held_since >= BATCH_NS:
            link.send()
        self.check()
        if not self.virtual:
            if self.recorder is not None:
                self.recorder.flush(t_ns - REALTIME_SLACK_NS)
        elif self._flush(t_ns) < t_ns - LEAD_WINDOW_NS:  # the timeline waits for the rest of the run
            link.wait(lambda: self._flush(t_ns) >= t_ns - LEAD_WINDOW_NS // 2)

    def _flush(self, local_t: int) -> int:
        """Record everything every node has acknowledged and delivered; the time recorded up to. Each time that
        moved ``RECORDED_EVERY_NS`` on, the node processes hear it (they step at most the window beyond it)."""
        upto, newest = local_t, -1
        for peer in self.peers.values():
            if peer.done is not None:
                seqs = peer.done.seqs
                last = peer.member.last_step_at_or_before(peer.done.t)  # (it ran to the end)
                newest = max(newest, -1 if last is None else last)
            elif peer.acked is None:
                return self._recorded_upto
            else:
                m, acked = peer.member, peer.acked
                # everything it publishes from now on is stamped at its next step or later
                upto = min(upto, acked + m.period_ns - 1 if acked >= m.offset_ns else m.offset_ns - 1)
                newest = max(newest, acked)
                seqs = peer.newest()[0]
            have, topics = self.link.have, self._topics(peer)
            if any(have.get(topic, 0) < seq for port, seq in seqs.items() if (topic := topics.get(port)) is not None):
                return self._recorded_upto
        if upto > self._recorded_upto:
            self._recorded_upto = upto
            if self.recorder is not None:
                self.recorder.flush(upto)
            if upto - self._said_recorded >= RECORDED_EVERY_NS:
                self._said_recorded = upto
                self.link.put(self.link.ctl_key, protocol.encode(protocol.Control(op="recorded", t=upto)),
                              congestion_control=zenoh.CongestionControl.BLOCK)  # (never dropped: a follower may wait on it)
        if newest - self._recorded_upto > self.lead_ns:
            self.lead_ns = newest - self._recorded_upto
        return self._recorded_upto

    def _topics(self, peer) -> dict[str, str]:
        """Port -> topic of ``peer``'s outputs that come in its frames (asked every tick: made once)."""
        topics = self._crossing_topics.get(peer.member.name)
        if topics is None:
            name = peer.member.name
            topics = self._crossing_topics[name] = {port: f"{name}/{port}" for port in peer.outputs
                                                    if self._crossing(f"{name}/{port}")}
        return topics

    def finish(self, end_ns: int, stats: dict[str, Any], realtime: dict[str, list[str]] | None = None) -> None:
        """Wait for every node process's last step and samples (recording on meanwhile), then record the rest."""
        link = self.link
        link.last_progress = time.monotonic()
        peers = list(self.peers.values())

        def finished() -> bool:
            if self.virtual:  # recording on meanwhile: a node process may wait for that to step its last steps
                self._flush(end_ns)
            return all(p.done is not None for p in peers)

        link.wait(finished)
        final = {topic: seq for p in peers for port, seq in (p.done.seqs or {}).items()
                 if self._crossing(topic := f"{p.member.name}/{port}")}
        if self.virtual:
            link.wait(lambda: all(link.have.get(t, 0) >= s for t, s in final.items()))
        link.pump()
        if self.recorder is not None:
            self.recorder.flush()

    def stopping(self) -> None:
        self.local.stopping()

    # -- watching the run ---------------------------------------------------------------------------
    def _watch(self) -> None:
        """A node's own report of its failure first; then dead or lost processes."""
        for peer in self.peers.values():
            if peer.error is not None:
                text = peer.error.error
                raise (RealTimeLost if text.startswith(RealTimeLost.PREFIX) else StallError if peer.error.stall
                       else NodeError)(text)
        self._alive()
        sockets = self.link.sockets
        if sockets is not None and sockets.lost and self._lost is not None:
            for peer in self.peers.values():
                if peer.done is None and peer.key in sockets.lost:
                    self._lost(peer.member.process)

    def _patience(self) -> None:
        if time.monotonic() - self.link.last_progress > self.system.stall_timeout_s:
            raise StallError(self._describe_stall())

    def _describe_stall(self) -> str:
        live = [p for p in self.peers.values() if p.done is None]
        if not live:
            return f"no node answered within {self.system.stall_timeout_s:g} s"
        laggard = min(live, key=lambda p: -2 if p.acked is None else p.acked)
        m, acked = laggard.member, laggard.acked
        nxt = m.offset_ns if acked is None or acked < m.offset_ns else acked + m.period_ns
        # What it said it waits on, and who still waits (at the step they reported) on what.
        said = [(f"at t={format_ns(st.t)} it waits for " if name == m.name else f"{name!r} waits at t={format_ns(st.t)} for ")
                + st.waiting for name, st in sorted(self._status.items(), key=lambda kv: kv[0] != m.name)
                if name == m.name or self.peers[name].acked is None or self.peers[name].acked < st.t]
        if acked is None:  # it never got to a step: its process is still in setup, open() or start()
            return (f"node {m.name!r} never started: no first step within {self.system.stall_timeout_s:g} s (it hangs "
                    f"before it, in its setup, open() or start(); its output: logs/{m.process or m.name}.log)"
                    + "".join(f"; {w}" for w in said))
        return (f"node {m.name!r} stalled at step t={nxt / 1e9:.6f} s: no progress within "
                f"{self.system.stall_timeout_s:g} s" + "".join(f"; {w}" for w in said))

    def check(self) -> None:
        """Take what came in; raise for a failed or dead node."""
        self.link.wait(lambda: True)

    def say(self, op: str, t0_wall: int = 0) -> None:
        """The leader's word to every process."""
        self.link.last_progress = time.monotonic()
        self.link.put(self.link.ctl_key, protocol.encode(protocol.Control(op=op, t0_wall=t0_wall)),
                      congestion_control=zenoh.CongestionControl.BLOCK)

    def all_dropped(self) -> dict[str, int]:
        """The view at the end: frames dropped here and in every node process (reason -> count)."""
        total = collections.Counter(self.dropped)
        for peer in self.peers.values():
            if peer.done is not None:
                total.update(peer.done.dropped)
        return dict(total)

    def close(self) -> None:
        self.link.closed.set()
        for sub in self._subs:
            try:
                sub.undeclare()
            except Exception:
                pass
        self._subs = []
        if self._token is not None:
            try:
                self._token.undeclare()
            except Exception:
                pass
            self._token = None
        self.local.close()
        if self.link.sockets is not None:
            self.link.sockets.close()
