"""The Zenoh transports' common part: the nodes of a run spread over processes, kept in lockstep without a
central round. The two roles are :class:`~hil.engine.leader.ZenohLeader` (the runner's process) and
:class:`~hil.engine.follower.ZenohFollower` (a node process); both deliver in their own process through a
:class:`~hil.engine.local.LocalTransport` and speak to the others through a :class:`ProcessLink` (here).

Every process runs the same loop (``hil.engine.loop``) over its own nodes. A sample goes to the inputs it
feeds in this process directly, and to the others and the recorder in its node's acknowledgement: after
every step each node adds one (``protocol.Ack``) with the step's samples and how far it is (cumulative
sequence numbers and out-of-bus counts), and the process sends what it holds in one frame before it waits
on anything, or after ``BATCH_TICKS`` ticks -- once a tick in lockstep, in batches when it runs ahead, or
when nobody but the leader reads it. (The per-port keys
``hil/<run>/<node>/<port>`` carry samples only while someone outside listens, ``hil bus echo``.) Before a
local node steps at ``t`` the transport waits, per input fed from another process, for the producer's
acknowledgement of its last step that ``t`` may see (``t - max(latency, 1)``) and for the samples it
names; per device, for every remote user's acknowledgement of its last step before ``t``. That is
conservative synchronisation with the wire latency as lookahead (Chandy–Misra–Bryant, the
acknowledgements acting as null messages): a node runs as far ahead as its inputs allow.

The leader (the runner's process, hosting the timeline) also records every sample, flushing the recorder
up to the time all nodes have acknowledged -- and no process steps more than ``LEAD_WINDOW_NS`` beyond that
time (the leader says it on ``@ctl`` every half window): a producer that waits on nobody stays within the
window of its slowest consumer --, detects stalls (no acknowledgement from anyone for
``stall_timeout``: the laggard is named with its step and what it waits on) and dead processes, and
says go, stop and abort. In real time there are no acknowledgements: every process paces its nodes from
the start time the leader sends, and reads whatever has arrived.

Nothing from the bus is trusted as it comes: a frame must carry the run's tag (``hil.bus.auth``), decode
into its typed struct, come from the process that hosts the node it speaks for, name that node's declared
outputs and move its sequence numbers and steps forward. Anything else is dropped and counted by reason
(``dropped``), without raising: a stray or hostile publisher can neither steer nor stop a run, nor crash
it. Every check runs on the main thread: the leader takes the frames from a Zenoh queue in batches (its
Zenoh threads route the run: no Python runs on them); a follower's main thread blocks on its ``Inbox``
(``hil.engine.inbox``): a C queue (``queue.SimpleQueue``) its subscriptions' callbacks fill, and with
``HIL_FRAME_RECEIVE=fifo`` a Zenoh FIFO for the frames of the one process it waits on. With
``HIL_NODE_LINKS=unix`` the frames go and come over Unix-domain sockets instead (``hil.engine.sockets``;
``sockets``): the same bytes, the connection showing the run's secret once instead of a tag a frame.
"""

from __future__ import annotations

import bisect
import collections
import os
import threading
import time
from typing import Any, Callable

import msgspec
import zenoh

from hil.bus import keys
from hil.bus.auth import FrameSigner
from hil.bus.header import Header
from hil.engine import protocol
from hil.engine.host import NodeHost
from hil.engine.inbox import Inbox
from hil.engine.links import LinkModel
from hil.engine.system import System
from hil.node import NodeError, StallError
from hil.time.duration import format_ns

#: After this long waiting on another process, tell the leader what we wait on (it decides on a stall).
STATUS_AFTER_S = 1.0
#: Virtual time: no process steps its nodes more than this far (simulated) ahead of what is recorded (the
#: leader's timeline included): a producer nobody else waits on cannot leave its consumers behind unbounded.
LEAD_WINDOW_NS = 200_000_000
#: The leader tells the node processes how far it has recorded (``@ctl``, ``recorded``) each time that moved this far.
RECORDED_EVERY_NS = LEAD_WINDOW_NS // 2
#: (the leader) Its timeline is held by ``after_tick`` instead.
NO_LIMIT = 1 << 62
#: Real time: samples may arrive this late (simulated ns) and still be recorded in order.
REALTIME_SLACK_NS = 50_000_000
#: Virtual time: a process sends its frame at the latest after this many ticks (and always before it waits).
BATCH_TICKS = 16
#: ``1``: a process that waited in a tick sends its frame at the end of that tick, not at its next wait (after
#: the next tick's first steps): in lockstep the processes then step each tick at once (opt-in, measured in
#: docs/PERFORMANCE.md).
EVERY_TICK = os.environ.get("HIL_SEND_EVERY_TICK", "0") == "1"
#: ... or once its oldest unsent acknowledgement is this far behind (simulated): the leader records up to it.
BATCH_NS = LEAD_WINDOW_NS // 4
#: A process no other node process waits on (only the leader reads its frames) sends before it waits only
#: after waiting this long: the leader still learns, within this, where it waits (a stall names the right node).
HOLD_WAIT_S = 0.02
#: A step that runs this long (wall) gets the acknowledgements held before it sent from a thread: a node
#: that hangs inside its step is then named at that step, not at the last batch sent before it.
LONG_STEP_S = 0.1
#: The leader takes the run's frames from a queue this often while it waits (nobody waits on it per frame).
LEADER_POLL_S = 0.002
#: Frames the leader's queue holds before Zenoh waits for it to take them (it takes them every poll).
LEADER_QUEUE = 1 << 16


#: The runner's process in keys (no node or group can be called that).
RUNNER_KEY = "-runner"


def _proc_key(process: str) -> str:
    """A process's key chunk: its name, or ``-runner`` for the runner's."""
    return RUNNER_KEY if process.startswith("@") else process


def crossing(system: System, records: Callable[[str], bool] | None) -> Callable[[str], bool]:
    """Which topics' samples leave their node's process in its frames: those a node of another process reads
    (a wire leaving the process) and those the runner records (``records``; None: the run records nothing).
    The rest stay home -- encoding, sending and decoding them was most of a frame -- and the leader expects
    (waits for, records) exactly these: both sides decide alike from the plan."""
    process = {name: system.member(name).process for name in {w.node for w in system.wires} | {w.source_node for w in system.wires}}
    wired = {w.source for w in system.wires if process[w.node] != process[w.source_node]}
    if records is None:
        return wired.__contains__
    return lambda topic: topic in wired or records(topic)


class RunAborted(NodeError):
    """The leader ended the run (another node failed, or the user interrupted it)."""


class RunLost(NodeError):
    """A follower lost the leader: its liveliness token left the bus (it died, or the link or router went)."""

class _Peer:
    """What this process knows of a node in another process: its acknowledgements, in time order."""

    __slots__ = ("member", "key", "outputs", "devices", "carried", "times", "history", "acked", "done", "error", "lag_ns")

    def __init__(self, member):
        self.member = member
        self.key = _proc_key(member.process)  # the only `@ack/<key>` it may speak on
        self.outputs = frozenset(member.manifest.get("outputs", ()))
        self.devices = frozenset(member.exchanges)
        self.carried: frozenset[str] = frozenset()  # its devices whose traffic its acknowledgements carry to us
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


class ProcessLink:
    """This process's side of the run's conversation, for either role: the other processes' nodes
    (``peers``), the frames that come in (checked, then applied), the acknowledgements that go out, and the
    waits on both. ``local``: the nodes of this process. ``record(topic, header, payload)``: where the
    other processes' samples are recorded (the leader's). ``watch()``: called while waiting, raises to end
    the wait (a failed node, a dead process, an abort; ``patience()``: a stall). ``poll_s``: how long a wait sleeps between looks at
    its queue (None: as a follower, shorter while it holds acknowledgements). ``signer`` (the run's secret)
    tags every frame sent and checks every frame received."""

    #: ``HIL_NODE_LINKS=unix``: the frames go and come over these (``hil.engine.sockets.FrameSockets``) instead.
    sockets: Any = None

    def __init__(self, system: System, session: zenoh.Session, local: list[str], *,
                 record: Callable[[str, Header, bytes], None] | None = None, poll_s: float | None = None,
                 signer: FrameSigner | None = None):
        self.system, self.session, self.local, self.virtual = system, session, set(local), system.virtual
        self.record, self.poll_s, self.signer = record, poll_s, signer
        #: Called while waiting (``watch`` before each look at ``ready``, ``patience`` after): raise to end it.
        self.watch: Callable[[], None] = lambda: None
        self.patience: Callable[[], None] = lambda: None
        #: (Followers) the leader's newest control word; whether its liveliness token went away (check it);
        #: virtual time: what it said it has recorded up to (``@ctl``, ``recorded``).
        self.control: protocol.Control | None = None
        self.runner_gone, self.recorded_said = False, -1
        #: Frames from the bus that were not taken, by reason ("unauthenticated", "malformed", ...).
        self.dropped: collections.Counter = collections.Counter()
        self._drop_lock = threading.Lock()
        #: The Zenoh samples that came in, unchecked: the main thread takes them (``take``). (The leader's
        #: frames come through ``acks``, a Zenoh FIFO it polls, instead.)
        self.inbox = Inbox()
        self.acks: Any = None
        run = system.run_id
        self.ack_prefix = keys.control_key(run, "ack") + "/"
        self.ctl_key = keys.control_key(run, "ctl")
        self.own_key = ""
        self.peers = {m.name: _Peer(m) for m in system.members if m.name not in self.local}
        self.by_device: dict[str, list[_Peer]] = {}
        for peer in self.peers.values():
            for dev in peer.member.exchanges:
                self.by_device.setdefault(dev, []).append(peer)
        self.remote_inputs: dict[str, list[tuple[str, str, int]]] = {}  # local node -> [(port, source, lag)]
        self.feeds: dict[str, list[LinkModel]] = {}  # source topic -> the local inputs it feeds
        self.have: dict[str, int] = {}  # source topic -> newest sequence received
        self.last_progress = time.monotonic()
        #: Whether a node of another node process waits on this one's frames (else they may wait for a batch,
        #: and the leader's are not sent at all: it records its own samples).
        self.waited_on = True
        #: Whether a wait found something missing since this was last cleared (``after_tick``: in lockstep).
        self.blocked = False
        self.discard_unread = False
        self._frame_pub: Any = None
        self._tick: list[protocol.Ack] = []  # the acknowledgements not sent yet, sent together
        self.held, self.held_since = 0, 0  # ticks in ``_tick``, the time of its oldest acknowledgement
        self._send_lock = threading.Lock()  # the main thread and the long-step flusher both send
        self._last_send = time.monotonic()
        self.closed = threading.Event()
        self._outbox: dict[str, list] = {}  # local node -> the samples of its current step
        #: Virtual time: the local handles whose device traffic the acknowledgements carry (device -> handles),
        #: and each local node's (``carrying``).
        self._carriers: dict[str, list[Any]] = {}
        self._carrying: dict[str, list[Any]] = {}
        self._carried_upto: dict[Any, int] = {}  # local handle -> its `sent` when its traffic was last taken

    # -- building -----------------------------------------------------------------------------------
    def wire(self, hosts: list[NodeHost]) -> None:
        """The inputs of these hosts fed from other processes, the devices they share with them, and this
        process's frame publisher."""
        nodes = {h.name: h.node for h in hosts}
        self._wire_inputs(nodes)
        for h in hosts:
            self._outbox[h.name] = []
            # A device shared with another process: its traffic travels in the acknowledgements (every
            # process decides alike: the same drivers see the same settings).
            for ex in h.node.exchanges if self.virtual else ():
                if self.by_device.get(ex.device) and ex.carry():
                    self._carriers.setdefault(ex.device, []).append(ex)
                    self._carrying.setdefault(h.name, []).append(ex)
        for peer in self.peers.values():
            peer.carried = frozenset(self._carriers).intersection(peer.devices)
        self.waited_on = (any(w.source_node in nodes and w.node not in self.local for w in self.system.wires)
                          or any(self.by_device.get(dev) for name in nodes for dev in self.system.member(name).exchanges))
        if hosts:
            self.own_key = keys.control_key(self.system.run_id, "ack", _proc_key(hosts[0].member.process))
            # (to other sessions only: none of this one's subscriptions wants its own frames back; none over sockets)
            if self.sockets is None:
                self._frame_pub = self.session.declare_publisher(
                    self.own_key, congestion_control=zenoh.CongestionControl.BLOCK,
                    allowed_destination=zenoh.Locality.REMOTE)

    def _wire_inputs(self, nodes: dict[str, Any]) -> None:
        for w in self.system.wires:
            if w.node in nodes and w.source_node not in self.local:
                self.feeds.setdefault(w.source, []).append(LinkModel(
                    f"{w.source}->{w.node}/{w.port}", nodes[w.node].inputs[w.port], w.latency_ns, w.faults()))
                self.remote_inputs.setdefault(w.node, []).append((w.port, w.source, w.lag_ns))
                peer = self.peers[w.source_node]
                peer.lag_ns = max(peer.lag_ns, w.lag_ns)

    def flush_long_steps(self) -> None:
        """(A thread) Send what a step that runs long holds back, so that a hang is named at its step."""
        while not self.closed.wait(LONG_STEP_S):
            if self._tick and time.monotonic() - self._last_send > LONG_STEP_S:
                self.send()

    # -- what came from the bus: on the main thread (the leader's status: on zenoh-python's callback thread)
    def drop(self, reason: str) -> None:
        with self._drop_lock:
            self.dropped[reason] += 1

    def frame(self, sample, decode: Callable[[bytes], Any]) -> Any:
        """The typed frame a sample carries; None (dropped, counted) if its tag or its content is wrong."""
        payload = sample.payload.to_bytes()
        if self.signer is not None:
            att = sample.attachment
            if not self.signer.verify(str(sample.key_expr), payload, att.to_bytes() if att is not None else None):
                self.drop("unauthenticated")
                return None
        return self._decoded(payload, decode)

    def _decoded(self, payload: bytes, decode: Callable[[bytes], Any]) -> Any:
        try:
            return decode(payload)
        except msgspec.DecodeError:  # also a ValidationError: JSON that does not fit the struct
            self.drop("malformed")
            return None

    def take(self, sample) -> None:
        """One sample from the bus: an acknowledgement frame, the leader's word, or its liveliness token."""
        key = str(sample.key_expr)
        if key.startswith(self.ack_prefix):
            if key != self.own_key:  # the leader's `@ack/*` hears its own frames too
                frame = self.frame(sample, protocol.decode_frame)
                if frame is not None:
                    self.apply(key[len(self.ack_prefix):], frame.acks)
        elif key == self.ctl_key:
            control = self.frame(sample, protocol.decode_control)
            if control is not None and control.op == "recorded":  # (only forward: an old or replayed one holds nothing)
                self.recorded_said = max(self.recorded_said, control.t)
            elif control is not None:
                self.control = control
        else:  # (followers) the leader's liveliness token
            self.runner_gone = sample.kind == zenoh.SampleKind.DELETE

    def consistent(self, proc: str, ack: protocol.Ack) -> str | None:
        """Why an acknowledgement cannot be genuine (None if it can): it must come from its node's process,
        name that node's outputs, and move its sequence numbers and steps forward."""
        peer = self.peers.get(ack.node)
        if peer is None or peer.key != proc:
            return "unknown source"
        if peer.done is not None:
            return "after its end"
        last: dict[str, int] = {}
        for port, _t, seq, _raw in ack.samples:
            source = f"{ack.node}/{port}"
            if port not in peer.outputs or seq <= last.get(source, self.have.get(source, 0)):
                return "inconsistent"
            last[source] = seq
        if self.virtual and not ack.done and peer.acked is not None and ack.t <= peer.acked:
            return "inconsistent"
        traffic = ack.traffic
        if traffic and (ack.done or not self.virtual or not peer.devices.issuperset(traffic)):
            return "inconsistent"
        if peer.carried and not ack.done:  # frames carried to us exactly when its counts moved
            before = peer.history[-1][1] if peer.history else {}
            for dev in peer.carried:
                if (dev in traffic) != (ack.sent.get(dev, 0) > before.get(dev, 0)):
                    return "inconsistent"
        return None

    def take_frame(self, proc: str, payload: bytes) -> None:
        """A frame of process ``proc`` from its socket (``hil.engine.sockets``: the connection showed the run's secret)."""
        frame = self._decoded(payload, protocol.decode_frame)
        if frame is not None:
            self.apply(proc, frame.acks)

    def pump(self) -> None:
        """Take everything that has come in."""
        if self.sockets is not None:
            for proc, payload in self.sockets.take():
                self.take_frame(proc, payload)
        if self.acks is not None:
            while (sample := self.acks.try_recv()) is not None:
                self.take(sample)
        for sample in self.inbox.drain():
            self.take(sample)

    def apply(self, proc: str, acks: list[protocol.Ack]) -> None:
        """The acknowledgements of a verified frame from process ``proc``: each checked, then acted on."""
        for item in acks:
            why = self.consistent(proc, item)
            if why is not None:
                self.drop(why)
                continue
            peer = self.peers[item.node]
            try:  # (before anything else acts on it: a port takes all of a step's frames or none)
                if item.traffic:
                    self._deliver_traffic(peer, item)
            except ValueError:  # (msgspec's DecodeError is one)
                self.drop("malformed")
                continue
            self._take_samples(item)
            self.last_progress = time.monotonic()
            if item.error:
                peer.error = item
            if item.done:
                peer.done = item
                continue
            if not self.virtual:  # real time: samples only, nobody waits on a step
                continue
            peer.add(item.t, item.seqs, item.sent)
            if self.record is not None:  # the leader only ever reads the newest
                peer.prune(item.t + peer.lag_ns)

    def _deliver_traffic(self, peer: _Peer, item: protocol.Ack) -> None:
        before = peer.history[-1][1] if peer.history else {}
        for dev, raw in item.traffic.items():
            for ex in self._carriers.get(dev, ()):
                ex.deliver(item.node, bytes(raw), item.sent.get(dev, 0) - before.get(dev, 0))

    def _take_samples(self, item: protocol.Ack) -> None:
        have, feeds, record, node = self.have, self.feeds, self.record, item.node
        for port, t, seq, raw in item.samples:
            source, header, payload = f"{node}/{port}", Header(t, seq, node), bytes(raw)
            for link in feeds.get(source, ()):
                link.push(header, payload)
            if seq > have.get(source, 0):
                have[source] = seq
            if record is not None:
                record(source, header, payload)

    # -- waiting ------------------------------------------------------------------------------------
    def wait(self, ready: Callable[[], bool], what: Callable[[], str] | None = None, node: str = "",
             t_ns: int = 0, timeout_s: float | None = None) -> None:
        """Block until ``ready()``, taking what comes in and ``watch``ing meanwhile. After a while waiting on
        ``what``, the leader hears it (it decides on a stall); held acknowledgements go out before a sleep."""
        since = time.monotonic()
        reported = False
        while True:
            self.pump()
            self.watch()
            if ready():
                return
            self.blocked = True
            now = time.monotonic()
            if timeout_s is not None and now - since > timeout_s:
                raise StallError(f"no word from the runner within {timeout_s:g} s")
            self.patience()
            if what is not None and not reported and now - since > STATUS_AFTER_S:
                reported = True
                self.put(keys.control_key(self.system.run_id, "status", node),
                         protocol.encode(protocol.Status(node=node, t=t_ns, waiting=what())))
            holding = bool(self._tick)
            if holding and (self.waited_on or now - since >= HOLD_WAIT_S):  # whoever waits on us gets what
                self.send()                                                  # we have before we sleep
                holding = False
            timeout = self.poll_s if self.poll_s is not None else HOLD_WAIT_S if holding else 0.05
            if self.sockets is not None and self.poll_s is None:  # frames, or a sample in the inbox, wake it
                self.sockets.wait(timeout)
                continue
            # (the leader polls its queue of frames: nothing comes in here)
            sample = self.inbox.get(timeout)
            if sample is not None:
                self.take(sample)

    def step_of(self, peer: _Peer, bound_ns: int, node: str, t_ns: int, why: str):
        """(seqs, sent) of ``peer`` as of its last step at or before ``bound_ns``, once it has acknowledged it."""
        step = peer.need(bound_ns)
        if peer.at(step) is None:
            self.wait(lambda: peer.at(step) is not None,
                      lambda: (f"{peer.member.name}'s step {format_ns(step)}" if step >= 0 else
                               f"{peer.member.name} to start") + why, node, t_ns)
        return peer.at(step)

    def wait_inputs(self, host: NodeHost, t_ns: int) -> None:
        """Virtual time: until every input of ``host`` fed from another process holds what ``t_ns`` may see."""
        for port, source, lag in self.remote_inputs.get(host.name, ()):
            peer = self.peers[source.partition("/")[0]]
            want = self.step_of(peer, t_ns - lag, host.name, t_ns, "")[0].get(source.partition("/")[2], 0)
            if self.have.get(source, 0) < want:
                self.wait(lambda: self.have.get(source, 0) >= want,
                          lambda: f"input {port!r} (sample {want} from {source}, has {self.have.get(source, 0)})",
                          host.name, t_ns)

    def sent_elsewhere(self, host: NodeHost, device: str, t_ns: int) -> int:
        """What the nodes of other processes had sent on ``device`` before ``t_ns`` (once they acknowledged it)."""
        if self._tick and self.by_device.get(device):  # its driver may wait on a peer that waits on us
            self.send()
        return sum(self.step_of(peer, t_ns - 1, host.name, t_ns, f" (traffic on device {device!r})")[1].get(device, 0)
                   for peer in self.by_device.get(device, ()))

    # -- what goes out ------------------------------------------------------------------------------
    def outbox(self, port: Any, header: Header, payload: bytes) -> None:
        """A local sample (``LocalTransport``'s ``forward``): it goes out in its node's frame after its step."""
        box = self._outbox.get(header.source)
        if box is not None:
            box.append((port.name, header.t_ns, header.seq, msgspec.Raw(payload)))

    def ack(self, host: NodeHost, t: int, **kw: Any) -> None:
        """``host``'s acknowledgement of its step at ``t`` (its samples and carried traffic), held to be sent."""
        node = host.node
        samples, self._outbox[host.name] = self._outbox[host.name], []
        ack = protocol.Ack(node=host.name, t=t, samples=samples, seqs={p: port.seq for p, port in node.outputs.items()},
                           sent=host.sent(), traffic=self._traffic(host), **kw)
        with self._send_lock:
            if not self._tick:
                self.held_since = t
            self._tick.append(ack)

    def _traffic(self, host: NodeHost) -> dict[str, msgspec.Raw]:
        """What ``host``'s carried devices sent in its step, delivered to their other users in this process."""
        traffic = {}
        for ex in self._carrying.get(host.name, ()):
            data = ex.carried()
            if data is not None:
                traffic[ex.device] = msgspec.Raw(data)
                count, self._carried_upto[ex] = ex.sent - self._carried_upto.get(ex, 0), ex.sent
                for other in self._carriers[ex.device]:  # the device's users in this process
                    if other is not ex:
                        other.deliver(host.name, data, count)
        return traffic

    def hold(self, ack: protocol.Ack) -> None:
        """Send ``ack`` instead of everything held (a follower's failure)."""
        with self._send_lock:
            self._tick = [ack]

    def send(self) -> None:
        """The acknowledgements not sent yet, in one message."""
        with self._send_lock:
            if not self._tick:
                return
            acks, self._tick, self.held = self._tick, [], 0
            self._last_send = time.monotonic()
            if self.discard_unread and not self.waited_on:  # (the leader records its own samples)
                return
            payload = protocol.encode(protocol.Frame(acks=acks))
            if self.sockets is not None:
                self.sockets.send(payload)
            else:
                self._frame_pub.put(payload, attachment=self.tag(self.own_key, payload))

    def tag(self, key: str, payload: bytes) -> bytes | None:
        return self.signer.tag(key, payload) if self.signer is not None else None

    def put(self, key: str, payload: bytes, **kw: Any) -> None:
        self.session.put(key, payload, attachment=self.tag(key, payload), **kw)
