"""The Zenoh transport: the nodes of a run spread over processes, kept in lockstep without a central round.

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
Zenoh threads route the run: no Python runs on them); a follower's Zenoh thread only puts each sample in a
C queue (``queue.SimpleQueue``) its main thread blocks on -- no Python thread in between, one wake-up.
"""

from __future__ import annotations

import bisect
import collections
import queue
import threading
import time
from typing import Any, Callable

import msgspec
import zenoh

from hil.bus import keys
from hil.bus.auth import FrameSigner
from hil.bus.codec import encode
from hil.bus.header import Header
from hil.bus.session import token_alive
from hil.engine import protocol
from hil.engine.host import NodeHost
from hil.engine.links import LinkModel
from hil.engine.local import LocalTransport
from hil.engine.system import System
from hil.node import NodeError, RealTimeLost, StallError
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


class ZenohTransport(LocalTransport):
    """``local``: the nodes of this process. The ``leader`` (the runner) also records every sample, judges
    stalls (``alive()`` raises for a dead process) and speaks on ``@ctl``; followers hear it. ``signer`` (the
    run's secret) tags every frame sent and checks every frame received."""

    remote = True

    def __init__(self, system: System, session: zenoh.Session, local: list[str], *, leader: bool = False,
                 recorder: Any = None, records: Callable[[str], bool] | None = None,
                 alive: Callable[[], None] | None = None, schemas: dict[str, str] | None = None,
                 signer: FrameSigner | None = None):
        super().__init__(system, recorder=recorder, records=records, session=session, mirror=True)
        self.local, self.leader, self.virtual = set(local), leader, system.virtual
        self._alive, self._schemas = alive or (lambda: None), schemas or {}
        self.signer = signer
        #: Frames from the bus that were not taken, by reason ("unauthenticated", "malformed", ...).
        self.dropped: collections.Counter = collections.Counter()
        self._drop_lock = threading.Lock()
        self._own_key = ""
        self._token: Any = None
        self._runner_gone = False  # (followers) the leader's liveliness token went away: check it
        #: (Followers) the Zenoh samples that came in, unchecked: the main thread takes them (``_take``).
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        run = system.run_id
        self._ack_prefix = keys.control_key(run, "ack") + "/"
        self._ctl_key = keys.control_key(run, "ctl")
        self.control: protocol.Control | None = None  # the leader's last word (followers)
        self._status: dict[str, protocol.Status] = {}  # node -> what it said it waits on (leader)
        self.peers = {m.name: _Peer(m) for m in system.members if m.name not in self.local}
        self._by_device: dict[str, list[_Peer]] = {}
        for peer in self.peers.values():
            for dev in peer.member.exchanges:
                self._by_device.setdefault(dev, []).append(peer)
        self._remote_inputs: dict[str, list[tuple[str, str, int]]] = {}  # local node -> [(port, source, lag)]
        self._have: dict[str, int] = {}  # source topic -> newest sequence received
        self._subs: list[Any] = []
        self._frame_pub: Any = None
        self._acks: Any = None  # (leader) the queue of every process's frames
        self._tick: list[protocol.Ack] = []  # the acknowledgements not sent yet, sent together
        self._held = 0  # ticks in ``_tick``
        self._held_since = 0  # the time of the oldest acknowledgement in ``_tick``
        self._send_lock = threading.Lock()  # the main thread and the long-step flusher both send
        self._last_send = time.monotonic()
        self._closed = threading.Event()
        self._waited_on = True  # (set in wire) a node of another node process waits on this one's frames
        self._hosts: list[NodeHost] = []
        self._outbox: dict[str, list] = {}  # local node -> the samples of its current step
        #: Virtual time: the local handles whose device traffic the acknowledgements carry (device -> handles),
        #: and each local node's (``carrying``).
        self._carriers: dict[str, list[Any]] = {}
        self._carrying: dict[str, list[Any]] = {}
        self._carried_upto: dict[Any, int] = {}  # local handle -> its `sent` when its traffic was last taken
        self._last_progress = time.monotonic()
        self._recorded_upto = -1
        self._said_recorded = -1  # (leader) the time ``@recorded`` said last
        #: (followers) a local node steps at ``t`` only if ``t`` is at most this: what the leader said it has
        #: recorded up to, plus the window.
        self._lead_limit = NO_LIMIT if leader else -1 + LEAD_WINDOW_NS
        #: (leader, virtual) The furthest a node process's acknowledged step was ahead of what was recorded.
        self.lead_ns = 0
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
            # A device shared with another process: its traffic travels in the acknowledgements (every
            # process decides alike: the same drivers see the same settings).
            for ex in h.node.exchanges if self.virtual else ():
                if self._by_device.get(ex.device) and ex.carry():
                    self._carriers.setdefault(ex.device, []).append(ex)
                    self._carrying.setdefault(h.name, []).append(ex)
        for peer in self.peers.values():
            peer.carried = frozenset(self._carriers).intersection(peer.devices)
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
            # Zenoh's thread only queues the sample (a C call: no Python thread to wake, no Python run there).
            take = zenoh.handlers.Callback(self._inbox.put, indirect=False)
            self._subs.append(s.declare_subscriber(self._ctl_key, take))
            self._subs.append(s.liveliness().declare_subscriber(keys.control_key(run, "alive", RUNNER_KEY), take,
                                                                history=True))
        if self.leader:  # a queue, taken in batches: no Python on a Zenoh thread, no wake-up a frame
            self._acks = s.declare_subscriber(keys.control_key(run, "ack", "*"), zenoh.handlers.FifoChannel(LEADER_QUEUE))
            self._subs.append(self._acks)
            # Followers watch it: a partition or a router restart ends their run too, never a hang.
            self._token = s.liveliness().declare_token(keys.control_key(run, "alive", RUNNER_KEY))
        else:
            for proc in sorted({self.system.member(name).process for name in wanted}):
                self._subs.append(s.declare_subscriber(keys.control_key(run, "ack", _proc_key(proc)), take))
        # Nobody in another node process waits on us: our frames may wait for a batch (the leader reads them).
        self._waited_on = (any(w.source_node in nodes and w.node not in self.local for w in self.system.wires)
                           or any(self._by_device.get(dev) for name in nodes for dev in self.system.member(name).exchanges))
        if hosts:
            self._own_key = keys.control_key(run, "ack", _proc_key(hosts[0].member.process))
            self._frame_pub = s.declare_publisher(self._own_key, congestion_control=zenoh.CongestionControl.BLOCK)
            if self.virtual and not self.leader:
                threading.Thread(target=self._flush_long_steps, name="hil-long-step", daemon=True).start()

    def _flush_long_steps(self) -> None:
        while not self._closed.wait(LONG_STEP_S):
            if self._tick and time.monotonic() - self._last_send > LONG_STEP_S:
                self._send()

    # -- what came from the bus: on the main thread (the leader's status: on zenoh-python's callback thread)
    def _drop(self, reason: str) -> None:
        with self._drop_lock:
            self.dropped[reason] += 1

    def _frame(self, sample, decode: Callable[[bytes], Any]) -> Any:
        """The typed frame a sample carries; None (dropped, counted) if its tag or its content is wrong."""
        payload = sample.payload.to_bytes()
        if self.signer is not None:
            att = sample.attachment
            if not self.signer.verify(str(sample.key_expr), payload, att.to_bytes() if att is not None else None):
                self._drop("unauthenticated")
                return None
        try:
            return decode(payload)
        except msgspec.DecodeError:  # also a ValidationError: JSON that does not fit the struct
            self._drop("malformed")
            return None

    def _take(self, sample) -> None:
        """One sample from the bus: an acknowledgement frame, the leader's word, or its liveliness token."""
        key = str(sample.key_expr)
        if key.startswith(self._ack_prefix):
            if key != self._own_key:  # the leader's `@ack/*` hears its own frames too
                frame = self._frame(sample, protocol.decode_frame)
                if frame is not None:
                    self._apply(key[len(self._ack_prefix):], frame.acks)
        elif key == self._ctl_key:
            control = self._frame(sample, protocol.decode_control)
            if control is not None and control.op == "recorded":  # (only forward: an old or replayed one holds nothing)
                self._lead_limit = max(self._lead_limit, control.t + LEAD_WINDOW_NS)
            elif control is not None:
                self.control = control
        else:  # (followers) the leader's liveliness token
            self._runner_gone = sample.kind == zenoh.SampleKind.DELETE

    def _check_runner(self) -> None:
        """Raise ``RunLost`` if the leader's token went away and does not answer any more."""
        if self._runner_gone:
            if not token_alive(self.session, keys.control_key(self.system.run_id, "alive", RUNNER_KEY)):
                raise RunLost(self._lost())
            self._runner_gone = False

    def _on_status(self, sample) -> None:
        st = self._frame(sample, protocol.decode_status)
        if st is None:
            return
        if st.node not in self.peers:
            self._drop("unknown source")
            return
        self._status[st.node] = st

    def _consistent(self, proc: str, ack: protocol.Ack) -> str | None:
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
            if port not in peer.outputs or seq <= last.get(source, self._have.get(source, 0)):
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

    # -- the main thread's side ---------------------------------------------------------------------
    def _pump(self) -> None:
        """Take everything that has come in."""
        if self._acks is not None:
            while (sample := self._acks.try_recv()) is not None:
                self._take(sample)
        inbox = self._inbox
        while not inbox.empty():
            self._take(inbox.get_nowait())

    def _apply(self, proc: str, acks: list[protocol.Ack]) -> None:
        """The acknowledgements of a verified frame from process ``proc``: each checked, then acted on."""
        have, feeds = self._have, self._feeds
        record = self.leader and self.recorder is not None
        for item in acks:
            why = self._consistent(proc, item)
            if why is not None:
                self._drop(why)
                continue
            peer, node = self.peers[item.node], item.node
            try:  # (before anything else acts on it: a port takes all of a step's frames or none)
                if item.traffic:
                    before = peer.history[-1][1] if peer.history else {}
                    for dev, raw in item.traffic.items():
                        for ex in self._carriers.get(dev, ()):
                            ex.deliver(node, bytes(raw), item.sent.get(dev, 0) - before.get(dev, 0))
            except ValueError:  # (msgspec's DecodeError is one)
                self._drop("malformed")
                continue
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

    def _wait(self, ready: Callable[[], bool], what: Callable[[], str] | None = None, node: str = "",
              t_ns: int = 0, timeout_s: float | None = None) -> None:
        """Block until ``ready()``. A follower tells the leader what it waits on and ends on its abort; the
        leader judges stalls (no acknowledgement from anyone for ``stall_timeout``) and dead processes."""
        since = time.monotonic()
        reported = False
        while True:
            self._pump()
            if self.leader:  # a node's own report of its failure first; then dead or lost processes
                for peer in self.peers.values():
                    if peer.error is not None:
                        text = peer.error.error
                        raise (RealTimeLost if text.startswith(RealTimeLost.PREFIX) else StallError if peer.error.stall
                               else NodeError)(text)
                self._alive()
            elif self.control is not None and self.control.op == "abort":
                raise RunAborted("the run was stopped by the runner")
            elif self._runner_gone:
                self._check_runner()
            if ready():
                return
            now = time.monotonic()
            if timeout_s is not None and now - since > timeout_s:
                raise StallError(f"no word from the runner within {timeout_s:g} s")
            if self.leader and now - self._last_progress > self.system.stall_timeout_s:
                raise StallError(self._describe_stall())
            if what is not None and not reported and now - since > STATUS_AFTER_S:
                reported = True
                self._put(keys.control_key(self.system.run_id, "status", node),
                          protocol.encode(protocol.Status(node=node, t=t_ns, waiting=what())))
            holding = bool(self._tick)
            if holding and (self._waited_on or now - since >= HOLD_WAIT_S):  # whoever waits on us gets what
                self._send()                                                    # we have before we sleep
                holding = False
            try:  # (the leader polls its queue of frames: nothing comes in here)
                self._take(self._inbox.get(timeout=LEADER_POLL_S if self.leader else HOLD_WAIT_S if holding else 0.05))
            except queue.Empty:
                pass

    def _lost(self) -> str:
        return (f"lost the runner of run {self.system.run_id!r}: its session left the bus (it died, or the "
                f"link to it or the router went down)")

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

    def _step_of(self, peer: _Peer, bound_ns: int, node: str, t_ns: int, why: str):
        """(seqs, sent) of ``peer`` as of its last step at or before ``bound_ns``, once it has acknowledged it."""
        step = peer.need(bound_ns)
        if peer.at(step) is None:
            self._wait(lambda: peer.at(step) is not None,
                       lambda: (f"{peer.member.name}'s step {format_ns(step)}" if step >= 0 else
                                f"{peer.member.name} to start") + why, node, t_ns)
        return peer.at(step)

    # -- the engine's hooks -------------------------------------------------------------------------
    def before_step(self, host: NodeHost, t_ns: int) -> None:
        self._pump()
        if not self.virtual:  # nobody waits in real time: hear the leader's abort here
            if not self.leader and self.control is not None and self.control.op == "abort":
                raise RunAborted("the run was stopped by the runner")
            return
        if t_ns > self._lead_limit:  # the window ahead of what the run has recorded: let the others catch up
            self._wait(lambda: t_ns <= self._lead_limit,
                       lambda: f"the recording to reach {format_ns(t_ns - LEAD_WINDOW_NS)} (it holds what is before "
                               f"{format_ns(self._lead_limit - LEAD_WINDOW_NS + 1)}; a node process runs at most "
                               f"{format_ns(LEAD_WINDOW_NS)} ahead of it)",
                       host.name, t_ns)
        for port, source, lag in self._remote_inputs.get(host.name, ()):
            peer = self.peers[source.partition("/")[0]]
            want = self._step_of(peer, t_ns - lag, host.name, t_ns, "")[0].get(source.partition("/")[2], 0)
            if self._have.get(source, 0) < want:
                self._wait(lambda: self._have.get(source, 0) >= want,
                           lambda: f"input {port!r} (sample {want} from {source}, has {self._have.get(source, 0)})",
                           host.name, t_ns)

    def remote_sent(self, host: NodeHost, device: str, t_ns: int) -> int:
        if self._tick and self._by_device.get(device):  # its driver may wait on a peer that waits on us
            self._send()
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
        traffic = {}
        for ex in self._carrying.get(host.name, ()):
            data = ex.carried()
            if data is not None:
                traffic[ex.device] = msgspec.Raw(data)
                count, self._carried_upto[ex] = ex.sent - self._carried_upto.get(ex, 0), ex.sent
                for other in self._carriers[ex.device]:  # the device's users in this process
                    if other is not ex:
                        other.deliver(host.name, data, count)
        ack = protocol.Ack(node=host.name, t=t, samples=samples, seqs={p: port.seq for p, port in node.outputs.items()},
                           sent=host.sent(), traffic=traffic, **kw)
        with self._send_lock:
            if not self._tick:
                self._held_since = t
            self._tick.append(ack)

    def _send(self) -> None:
        """The acknowledgements not sent yet, in one message."""
        with self._send_lock:
            if not self._tick:
                return
            acks, self._tick, self._held = self._tick, [], 0
            self._last_send = time.monotonic()
            if self.leader and not self._waited_on:  # it records its own samples; nobody else reads them
                return
            payload = protocol.encode(protocol.Frame(acks=acks))
            self._frame_pub.put(payload, attachment=self._tag(self._own_key, payload))

    def started(self, hosts: list[NodeHost]) -> None:
        for h in hosts:
            self._ack(h, protocol.STARTED)
        self._send()

    def after_step(self, host: NodeHost, t_ns: int) -> None:
        self._ack(host, t_ns)

    def after_tick(self, t_ns: int) -> None:
        # Virtual time: a process that runs ahead sends every BATCH_TICKS ticks; one that is waited on
        # sends when it waits itself (``_wait``), i.e. every tick in lockstep.
        self._held += 1
        if not self.virtual or self._held >= BATCH_TICKS or t_ns - self._held_since >= BATCH_NS:
            self._send()
        if not self.leader:
            if self._runner_gone:  # real time waits on nothing: look every tick
                self._check_runner()
            self._ticks += 1
            if self.virtual and self._ticks % 64 == 0:
                for peer in self.peers.values():
                    peer.prune(t_ns)
            return
        self.check()
        if not self.virtual:
            if self.recorder is not None:
                self.recorder.flush(t_ns - REALTIME_SLACK_NS)
        elif self._flush(t_ns) < t_ns - LEAD_WINDOW_NS:  # the timeline waits for the rest of the run
            self._wait(lambda: self._flush(t_ns) >= t_ns - LEAD_WINDOW_NS // 2)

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
            name = peer.member.name
            if any(self._have.get(f"{name}/{port}", 0) < seq for port, seq in seqs.items()):
                return self._recorded_upto
        if upto > self._recorded_upto:
            self._recorded_upto = upto
            if self.recorder is not None:
                self.recorder.flush(upto)
            if upto - self._said_recorded >= RECORDED_EVERY_NS:
                self._said_recorded = upto
                self._put(self._ctl_key, protocol.encode(protocol.Control(op="recorded", t=upto)),
                          congestion_control=zenoh.CongestionControl.BLOCK)  # (never dropped: a follower may wait on it)
        if newest - self._recorded_upto > self.lead_ns:
            self.lead_ns = newest - self._recorded_upto
        return self._recorded_upto

    def finish(self, end_ns: int, stats: dict[str, Any], realtime: dict[str, list[str]] | None = None) -> None:
        if not self.leader:  # say so, with final counts and statistics; stop when the runner says
            for h in self._hosts:
                st = stats.get(h.name)
                first = h is self._hosts[0]  # (once a process)
                self._ack(h, end_ns, done=True, stats=st.summary() if st is not None else None,
                          dropped=dict(self.dropped) if first else {}, realtime=(realtime or {}) if first else {})
            self._send()
            self.wait_control("stop")
            return
        self._last_progress = time.monotonic()
        peers = list(self.peers.values())

        def finished() -> bool:
            if self.virtual:  # recording on meanwhile: a node process may wait for that to step its last steps
                self._flush(end_ns)
            return all(p.done is not None for p in peers)

        self._wait(finished)
        final = {f"{p.member.name}/{port}": seq for p in peers for port, seq in (p.done.seqs or {}).items()}
        if self.virtual:
            self._wait(lambda: all(self._have.get(t, 0) >= s for t, s in final.items()))
        self._pump()
        if self.recorder is not None:
            self.recorder.flush()

    def failed(self, error: str, stall: bool) -> None:
        """A follower's run ended in an error: the leader names it (once, by the first node)."""
        with self._send_lock:
            self._tick = [protocol.Ack(node=self._hosts[0].name, done=True, error=error, stall=stall,
                                       dropped=dict(self.dropped))]
        self._send()

    def wait_control(self, op: str, timeout_s: float | None = None) -> protocol.Control:
        """A follower waits for the leader's ``op`` (``go``, ``stop``); an abort ends the wait too."""
        try:
            self._wait(lambda: self.control is not None and self.control.op == op, timeout_s=timeout_s)
        except RunAborted:
            pass
        return self.control

    def check(self) -> None:
        """Take what came in; raise for a failed or dead node (the leader), or an abort (a follower)."""
        self._wait(lambda: True)

    def say(self, op: str, t0_wall: int = 0) -> None:
        """The leader's word to every process."""
        self._last_progress = time.monotonic()
        self._put(self._ctl_key, protocol.encode(protocol.Control(op=op, t0_wall=t0_wall)),
                  congestion_control=zenoh.CongestionControl.BLOCK)

    def _tag(self, key: str, payload: bytes) -> bytes | None:
        return self.signer.tag(key, payload) if self.signer is not None else None

    def _put(self, key: str, payload: bytes, **kw: Any) -> None:
        self.session.put(key, payload, attachment=self._tag(key, payload), **kw)

    def all_dropped(self) -> dict[str, int]:
        """The leader's view at the end: frames dropped here and in every node process (reason -> count)."""
        total = collections.Counter(self.dropped)
        for peer in self.peers.values():
            if peer.done is not None:
                total.update(peer.done.dropped)
        return dict(total)

    def close(self) -> None:
        self._closed.set()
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
        super().close()
