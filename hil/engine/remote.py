"""The Zenoh transport: the nodes of a run spread over processes, kept in lockstep without a central round.

Every process runs the same loop (``hil.engine.loop``) over its own nodes. A sample goes to the inputs it
feeds in this process directly, and to the others and the recorder in its node's frame: after every step
each node sends one message (``protocol.Ack``) with the step's samples and how far it is (cumulative
sequence numbers and out-of-bus counts) — one put a step instead of one a sample. (The per-port keys
``hil/<run>/<node>/<port>`` carry samples only while someone outside listens, ``hil bus echo``.) Before a
local node steps at ``t`` the transport waits, per input fed from another process, for the producer's
acknowledgement of its last step that ``t`` may see (``t - max(latency, 1)``) and for the samples it
names; per device, for every remote user's acknowledgement of its last step before ``t``. That is
conservative synchronisation with the wire latency as lookahead (Chandy–Misra–Bryant, the
acknowledgements acting as null messages): a node runs as far ahead as its inputs allow.

The leader (the runner's process, hosting the timeline) also records every sample, flushing the recorder
up to the time all nodes have acknowledged, detects stalls (no acknowledgement from anyone for
``stall_timeout``: the laggard is named with its step and what it waits on) and dead processes, and
says go, stop and abort. In real time there are no acknowledgements: every process paces its nodes from
the start time the leader sends, and reads whatever has arrived.
"""

from __future__ import annotations

import bisect
import collections
import threading
import time
from typing import Any, Callable

import msgspec
import zenoh

from hil.bus import keys
from hil.bus.codec import encode
from hil.bus.header import Header
from hil.engine import protocol
from hil.engine.host import NodeHost
from hil.engine.links import LinkModel
from hil.engine.local import LocalTransport
from hil.engine.system import System
from hil.node import NodeError, StallError
from hil.time.duration import format_ns

#: After this long waiting on another process, tell the leader what we wait on (it decides on a stall).
STATUS_AFTER_S = 1.0
#: The leader's own nodes (the timeline) run at most this far (simulated) ahead of what is recorded.
LEAD_WINDOW_NS = 200_000_000
#: Real time: samples may arrive this late (simulated ns) and still be recorded in order.
REALTIME_SLACK_NS = 50_000_000


def _proc_key(process: str) -> str:
    """A process's key chunk: its name, or ``-runner`` for the runner's (no node or group can be called that)."""
    return "-runner" if process.startswith("@") else process


class RunAborted(NodeError):
    """The leader ended the run (another node failed, or the user interrupted it)."""


class _Peer:
    """What this process knows of a node in another process: its acknowledgements, in time order."""

    __slots__ = ("member", "times", "history", "acked", "done", "error", "lag_ns")

    def __init__(self, member):
        self.member = member
        self.times: list[int] = []
        self.history: list[tuple[dict[str, int], dict[str, int]]] = []  # (seqs, sent) at each time
        self.acked: int | None = None  # the time of its newest acknowledgement
        self.done: protocol.Ack | None = None
        self.error: protocol.Ack | None = None
        self.lag_ns = 1  # the largest lag of a wait on it here: older acknowledgements can go

    def add(self, t_ns: int, seqs: dict[str, int], sent: dict[str, int]) -> None:
        self.times.append(t_ns)
        self.history.append((seqs, sent))
        self.acked = t_ns

    def at(self, t_ns: int) -> tuple[dict[str, int], dict[str, int]] | None:
        """(seqs, sent) as of its step ``t_ns`` (the newest acknowledgement at or before it); None if not in."""
        if self.acked is None or self.acked < t_ns:
            return None
        return self.history[bisect.bisect_right(self.times, t_ns) - 1]

    def newest(self) -> tuple[dict[str, int], dict[str, int]]:
        return self.history[-1]

    def prune(self, now_ns: int) -> None:
        """Forget acknowledgements no wait at or after ``now_ns`` can ask for."""
        i = bisect.bisect_right(self.times, now_ns - self.lag_ns) - 1
        if i > 0:
            del self.times[:i], self.history[:i]

    def need(self, bound_ns: int) -> int:
        """The step to wait for so as to see everything it published at or before ``bound_ns``."""
        last = self.member.last_step_at_or_before(bound_ns)
        return protocol.STARTED if last is None else last


class ZenohTransport(LocalTransport):
    """``local``: the nodes of this process. The ``leader`` (the runner) also records every sample, judges
    stalls (``alive()`` raises for a dead process) and speaks on ``@ctl``; followers hear it."""

    remote = True

    def __init__(self, system: System, session: zenoh.Session, local: list[str], *, leader: bool = False,
                 recorder: Any = None, records: Callable[[str], bool] | None = None,
                 alive: Callable[[], None] | None = None, schemas: dict[str, str] | None = None):
        super().__init__(system, recorder=recorder, records=records, session=session, mirror=True)
        self.local, self.leader, self.virtual = set(local), leader, system.virtual
        self._alive, self._schemas = alive or (lambda: None), schemas or {}
        self._inbox: collections.deque = collections.deque()
        self._cond = threading.Condition()
        self._waiting = False
        self.control: protocol.Control | None = None  # the leader's last word (followers)
        self._status: dict[str, str] = {}  # node -> what it said it waits on (leader)
        self.peers = {m.name: _Peer(m) for m in system.members if m.name not in self.local}
        self._by_device: dict[str, list[_Peer]] = {}
        for peer in self.peers.values():
            for dev in peer.member.exchanges:
                self._by_device.setdefault(dev, []).append(peer)
        self._remote_inputs: dict[str, list[tuple[str, str, int]]] = {}  # local node -> [(port, source, lag)]
        self._have: dict[str, int] = {}  # source topic -> newest sequence received
        self._subs: list[Any] = []
        self._frame_pub: Any = None
        self._tick: list[protocol.Ack] = []  # this tick's acknowledgements, sent together
        self._hosts: list[NodeHost] = []
        self._outbox: dict[str, list] = {}  # local node -> the samples of its current step
        self._last_progress = time.monotonic()
        self._recorded_upto = -1
        self._ticks = 0

    # -- building -----------------------------------------------------------------------------------
    def wire(self, hosts: list[NodeHost]) -> None:
        super().wire(hosts)
        self._hosts = hosts
        s, run = self.session, self.system.run_id
        nodes = {h.name: h.node for h in hosts}
        feeds: dict[str, list[LinkModel]] = {}
        for w in self.system.wires:
            if w.node in nodes and w.source_node not in self.local:
                feeds.setdefault(w.source, []).append(LinkModel(f"{w.source}->{w.node}/{w.port}",
                                                                nodes[w.node].inputs[w.port], w.latency_ns, w.faults()))
                self._remote_inputs.setdefault(w.node, []).append((w.port, w.source, w.lag_ns))
                peer = self.peers[w.source_node]
                peer.lag_ns = max(peer.lag_ns, w.lag_ns)
        self._feeds = feeds
        for h in hosts:
            self._outbox[h.name] = []
        if self.leader:  # the recorder hears every frame of the run; links take the samples they need
            for peer in self.peers.values():
                for pname, port in peer.member.manifest.get("outputs", {}).items():
                    if self.recorder is not None:
                        self.recorder.declare(f"{peer.member.name}/{pname}", port["unit"])
            wanted = set(self.peers)
            self._subs.append(s.declare_subscriber(keys.control_key(run, "status", "*"), self._on_status))
        else:
            for source in feeds:
                self._have[source] = 0
            wanted = {src.partition("/")[0] for src in feeds}  # producers, and the devices' other users
            for name in nodes:
                for dev in self.system.member(name).exchanges:
                    wanted |= {p.member.name for p in self._by_device.get(dev, [])}
            self._subs.append(s.declare_subscriber(keys.control_key(run, "ctl"), self._on_control))
        if self.leader:
            self._subs.append(s.declare_subscriber(keys.control_key(run, "ack", "*"), self._on_ack))
        else:
            for proc in sorted({self.system.member(name).process for name in wanted}):
                self._subs.append(s.declare_subscriber(keys.control_key(run, "ack", _proc_key(proc)), self._on_ack))
        if hosts:
            self._frame_pub = s.declare_publisher(keys.control_key(run, "ack", _proc_key(hosts[0].member.process)),
                                                  congestion_control=zenoh.CongestionControl.BLOCK)

    # -- callbacks (Zenoh threads): queue and wake, nothing else ------------------------------------
    def _push(self, item) -> None:
        self._inbox.append(item)
        if self._waiting:
            with self._cond:
                self._cond.notify()

    def _on_ack(self, sample) -> None:
        for ack in protocol.decode_frame(sample.payload.to_bytes()).acks:
            self._push(ack)

    def _on_control(self, sample) -> None:
        self._push(protocol.decode_control(sample.payload.to_bytes()))

    def _on_status(self, sample) -> None:
        st = protocol.decode_status(sample.payload.to_bytes())
        self._status[st.node] = f"at t={format_ns(st.t)} it waits for {st.waiting}"

    # -- the main thread's side ---------------------------------------------------------------------
    def _pump(self) -> None:
        inbox, have = self._inbox, self._have
        record = self.leader and self.recorder is not None
        feeds = self._feeds
        while inbox:
            item = inbox.popleft()
            if isinstance(item, protocol.Ack):
                peer = self.peers.get(item.node)
                if peer is None:
                    continue
                node = item.node
                for port, t, seq, raw in item.samples:
                    source, header, payload = f"{node}/{port}", Header(t, seq, node), bytes(raw)
                    for link in feeds.get(source, ()):
                        link.push(header, payload)
                    if seq > have.get(source, 0):
                        have[source] = seq
                    if record and self._keeps(source):
                        self.recorder.add(source, self._schemas.get(source, "hil.Log"), header, payload)
                self._last_progress = time.monotonic()
                if item.error:
                    peer.error = item
                if item.done:
                    peer.done = item
                    continue
                if not self.virtual:  # real time: samples only, nobody waits on a step
                    continue
                peer.add(item.t, item.seqs, item.sent)
                if self.leader:  # the leader only ever reads the newest
                    peer.prune(item.t + peer.lag_ns)
            else:
                self.control = item

    def _wait(self, ready: Callable[[], bool], what: Callable[[], str] | None = None, node: str = "",
              t_ns: int = 0, timeout_s: float | None = None) -> None:
        """Block until ``ready()``. A follower tells the leader what it waits on and ends on its abort; the
        leader judges stalls (no acknowledgement from anyone for ``stall_timeout``) and dead processes."""
        since = time.monotonic()
        reported = False
        while True:
            self._pump()
            if self.leader:
                self._alive()
                for peer in self.peers.values():
                    if peer.error is not None:
                        raise (StallError if peer.error.stall else NodeError)(peer.error.error)
            elif self.control is not None and self.control.op == "abort":
                raise RunAborted("the run was stopped by the runner")
            if ready():
                return
            now = time.monotonic()
            if timeout_s is not None and now - since > timeout_s:
                raise StallError(f"no word from the runner within {timeout_s:g} s")
            if self.leader and now - self._last_progress > self.system.stall_timeout_s:
                raise StallError(self._describe_stall())
            if what is not None and not reported and now - since > STATUS_AFTER_S:
                reported = True
                self.session.put(keys.control_key(self.system.run_id, "status", node),
                                 protocol.encode(protocol.Status(node=node, t=t_ns, waiting=what())))
            with self._cond:
                self._waiting = True
                if not self._inbox:
                    self._cond.wait(0.05)
                self._waiting = False

    def _describe_stall(self) -> str:
        live = [p for p in self.peers.values() if p.done is None]
        if not live:
            return f"no node answered within {self.system.stall_timeout_s:g} s"
        laggard = min(live, key=lambda p: -2 if p.acked is None else p.acked)
        m, acked = laggard.member, laggard.acked
        nxt = m.offset_ns if acked is None or acked < m.offset_ns else acked + m.period_ns
        waiting = self._status.get(m.name)
        return (f"node {m.name!r} stalled at step t={nxt / 1e9:.6f} s: no progress within "
                f"{self.system.stall_timeout_s:g} s" + (f"; {waiting}" if waiting else ""))

    def _step_of(self, peer: _Peer, bound_ns: int, node: str, t_ns: int, why: str):
        """(seqs, sent) of ``peer`` as of its last step at or before ``bound_ns``, once it has acknowledged it."""
        step = peer.need(bound_ns)
        if peer.at(step) is None:
            self._wait(lambda: peer.at(step) is not None, lambda: f"{peer.member.name}'s step {format_ns(step)}{why}",
                       node, t_ns)
        return peer.at(step)

    # -- the engine's hooks -------------------------------------------------------------------------
    def before_step(self, host: NodeHost, t_ns: int) -> None:
        self._pump()
        if not self.virtual:
            return
        for port, source, lag in self._remote_inputs.get(host.name, ()):
            peer = self.peers[source.partition("/")[0]]
            want = self._step_of(peer, t_ns - lag, host.name, t_ns, "")[0].get(source.partition("/")[2], 0)
            if self._have.get(source, 0) < want:
                self._wait(lambda: self._have.get(source, 0) >= want,
                           lambda: f"input {port!r} (sample {want} from {source}, has {self._have.get(source, 0)})",
                           host.name, t_ns)

    def remote_sent(self, host: NodeHost, device: str, t_ns: int) -> int:
        return sum(self._step_of(peer, t_ns - 1, host.name, t_ns, f" (traffic on device {device!r})")[1].get(device, 0)
                   for peer in self._by_device.get(device, ()))

    def _emit(self, topic: str, port: Any, header: Header, msg: Any) -> bytes | None:
        payload = super()._emit(topic, port, header, msg)
        box = self._outbox.get(header.source)
        if box is not None:  # goes out in the node's frame after its step
            box.append((port.name, header.t_ns, header.seq, msgspec.Raw(payload if payload is not None else encode(msg))))
        return payload

    def _ack(self, host: NodeHost, t: int, **kw: Any) -> None:
        node = host.node
        samples, self._outbox[host.name] = self._outbox[host.name], []
        self._tick.append(protocol.Ack(node=host.name, t=t, samples=samples,
                                       seqs={p: port.seq for p, port in node.outputs.items()}, sent=host.sent(), **kw))

    def _send(self) -> None:
        """This tick's acknowledgements, in one message."""
        if self._tick:
            acks, self._tick = self._tick, []
            self._frame_pub.put(protocol.encode(protocol.Frame(acks=acks)))

    def started(self, hosts: list[NodeHost]) -> None:
        for h in hosts:
            self._ack(h, protocol.STARTED)
        self._send()

    def after_step(self, host: NodeHost, t_ns: int) -> None:
        self._ack(host, t_ns)

    def after_tick(self, t_ns: int) -> None:
        self._send()
        if not self.leader:
            self._ticks += 1
            if self.virtual and self._ticks % 64 == 0:
                for peer in self.peers.values():
                    peer.prune(t_ns)
            return
        self._wait(lambda: True)  # take what came in; raise for failed or dead nodes
        if not self.virtual:
            if self.recorder is not None:
                self.recorder.flush(t_ns - REALTIME_SLACK_NS)
        elif self._flush(t_ns) < t_ns - LEAD_WINDOW_NS:  # the timeline waits for the rest of the run
            self._wait(lambda: self._flush(t_ns) >= t_ns - LEAD_WINDOW_NS // 2)

    def _flush(self, local_t: int) -> int:
        """Record everything every node has acknowledged and delivered; the time recorded up to."""
        upto = local_t
        for peer in self.peers.values():
            if peer.done is not None:
                seqs = peer.done.seqs
            elif peer.acked is None:
                return self._recorded_upto
            else:
                m, acked = peer.member, peer.acked
                # everything it publishes from now on is stamped at its next step or later
                upto = min(upto, acked + m.period_ns - 1 if acked >= m.offset_ns else m.offset_ns - 1)
                seqs = peer.newest()[0]
            name = peer.member.name
            if any(self._have.get(f"{name}/{port}", 0) < seq for port, seq in seqs.items()):
                return self._recorded_upto
        if upto > self._recorded_upto:
            self._recorded_upto = upto
            if self.recorder is not None:
                self.recorder.flush(upto)
        return self._recorded_upto

    def finish(self, end_ns: int, stats: dict[str, Any]) -> None:
        if not self.leader:  # say so, with final counts and statistics; stop when the runner says
            for h in self._hosts:
                st = stats.get(h.name)
                self._ack(h, end_ns, done=True, stats=st.summary() if st is not None else None)
            self._send()
            self.wait_control("stop")
            return
        self._last_progress = time.monotonic()
        peers = list(self.peers.values())
        self._wait(lambda: all(p.done is not None for p in peers))
        final = {f"{p.member.name}/{port}": seq for p in peers for port, seq in (p.done.seqs or {}).items()}
        if self.virtual:
            self._wait(lambda: all(self._have.get(t, 0) >= s for t, s in final.items()))
        self._pump()
        if self.recorder is not None:
            self.recorder.flush()

    def failed(self, error: str, stall: bool) -> None:
        """A follower's run ended in an error: the leader names it (once, by the first node)."""
        self._tick = [protocol.Ack(node=self._hosts[0].name, done=True, error=error, stall=stall)]
        self._send()

    def wait_control(self, op: str, timeout_s: float | None = None) -> protocol.Control:
        """A follower waits for the leader's ``op`` (``go``, ``stop``); an abort ends the wait too."""
        try:
            self._wait(lambda: self.control is not None and self.control.op == op, timeout_s=timeout_s)
        except RunAborted:
            pass
        return self.control

    def say(self, op: str, t0_wall: int = 0) -> None:
        """The leader's word to every process."""
        self._last_progress = time.monotonic()
        self.session.put(keys.control_key(self.system.run_id, "ctl"),
                         protocol.encode(protocol.Control(op=op, t0_wall=t0_wall)),
                         congestion_control=zenoh.CongestionControl.BLOCK)

    def close(self) -> None:
        for sub in self._subs:
            try:
                sub.undeclare()
            except Exception:
                pass
        self._subs = []
        super().close()
