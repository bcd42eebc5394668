"""The emulated CAN bus as a medium in virtual time: arbitration, wire time, bus load, errors, bus-off.

Every :class:`~hil.drivers.can.port.CanPort` on an emulated bus with a ``bitrate`` keeps a replica of the
medium: it sees every frame of the run with the simulated time it was sent at (its own and, after
``sync``, every other node's), so each replica plays the same bus and reaches the same result in every
process layout. The bus is one wire:

* When it is idle, every pending frame contends and the lowest arbitration ID wins (a standard frame
  before an extended one with the same base ID); ties between senders of one ID go by sender name. The
  winner holds the wire for its bits (:mod:`.wire`: stuff bits, FD data phase at ``data_bitrate``), the
  others wait: a saturated bus queues frames and delays them. A frame is delivered, stamped with the time
  its last bit left the wire, at the first step at or after it.
* Arbitration at time ``a`` needs every frame sent at or before ``a``; at a step ``T`` a replica holds the
  frames sent before ``T``, so it decides every transmission that starts before ``T`` and no other.
* Faults (``faults`` of the device): ``bit_errors`` (a bit-error rate, optionally of one sender's
  frames) corrupts a transmission at a seeded random bit: an error frame follows, the sender's TEC rises
  by 8 and every receiver's REC by 1 (:mod:`.errors`), and the controller retransmits. ``babbling``: a
  node outside the run (a "babbling idiot") sends one frame back to back during its window, winning every
  arbitration it has the priority for. A sender whose TEC passes 255 goes bus-off: its pending frames are
  dropped, it sends nothing, and after 128 x 11 bit times it is error-active again with both counters 0.
* Arbitration lost, discard on loss (FMI-LS-BUS's ``DISCARD_AND_NOTIFY``, a CAN controller's one-shot
  mode): a frame sent with ``discard=True`` that loses an arbitration to another sender's frame is dropped:
  it never reaches the wire, nobody receives it, and its sender's replica lists it in ``lost``, stamped with
  the end of the arbitration bit it lost at (stuff bits not counted). Each sender contends with its first
  pending frame (its others wait, as in a controller's transmit queue); an error-passive sender still
  suspended does not contend. Every other frame that loses waits for the next arbitration, as before.
* Load: the wire's busy time (frames, error frames, intermission) up to any time before the last step.

Random draws come from the run's seed and the device name, one per attempt when a bit-error rate
applies, in wire order: the same in every replica and layout.
"""

from __future__ import annotations

import heapq
import math
import random
from collections.abc import Iterable, Mapping
from typing import Any

import can

from .frame import Frame, as_frame
from .errors import BUS_OFF, ERROR_ACTIVE, ERROR_PASSIVE, FaultConfinement, bus_error_frame, state_frame
from .wire import (BUS_OFF_RECOVERY_BITS, ERROR_FRAME_BITS, SUSPEND_BITS, TRAILER_BITS, bits_ns, classic_stuff,
                   message_bits, wire_ns)

#: The sender name of a babbler's frames and the channel of the frames the bus itself makes (error frames).
BABBLER = "hil:babbler"
BUS = "hil:"
_NEVER = 1 << 62
_push, _pop = heapq.heappush, heapq.heappop


def priority(msg: Frame | can.Message) -> int:
    """Arbitration order as an integer (lower wins): base ID, then RTR/SRR, IDE, the extended ID, RTR."""
    rtr = 1 if (msg.is_remote_frame and not msg.is_fd) else 0
    aid = msg.arbitration_id
    if msg.is_extended_id:
        return ((aid >> 18) << 21) | (1 << 20) | (1 << 19) | ((aid & 0x3FFFF) << 1) | rtr
    return (aid << 21) | (rtr << 20)


class Pending:
    """A frame on the bus not yet on the wire: sent at ``t_send`` by ``sender``, the ``seq``-th frame this replica
    took (each sender's own order), its arbitration ``prio``, its wire time ``ns`` and ``bits`` (its FrameBits;
    None for a classic frame on a bus without faults, which needs only ``ns``)."""

    __slots__ = ("t_send", "seq", "prio", "ns", "sender", "msg", "bits")


def _pending(t_send: int, seq: int, sender: str, prio: int, msg: Frame, bits: Any, ns: int) -> Pending:
    e = Pending.__new__(Pending)
    e.t_send, e.seq, e.sender, e.prio, e.msg, e.bits, e.ns = t_send, seq, sender, prio, msg, bits, ns
    return e


def _wins(x: Pending, y: Pending) -> bool:
    """Whether ``x`` wins the bus over ``y``: the lower priority, then sender name, then the replica's order."""
    if x.prio != y.prio:
        return x.prio < y.prio
    if x.sender != y.sender:
        return x.sender < y.sender
    return x.seq < y.seq


def _contend(ready: list[Pending], e: Pending) -> None:
    """``e`` into ``ready``, which is kept in arbitration order from the end (the next winner last: ``pop()``)."""
    i = len(ready)
    while i and _wins(ready[i - 1], e):
        i -= 1
    ready.insert(i, e)


def _contend_arrived(incoming: list[Pending], ready: list[Pending], a: int) -> None:
    """The frames sent by ``a`` leave ``incoming`` (in send order) and contend in ``ready`` (a bus without faults)."""
    n = 0
    while n < len(incoming):
        e = incoming[n]
        if e.t_send > a:
            break
        _contend(ready, e)
        n += 1
    del incoming[:n]


def _arrive(incoming: list[Pending], e: Pending) -> None:
    """``e`` into ``incoming``, which is kept in (send time, order) from the start (a frame comes last, mostly)."""
    i = len(incoming)
    while i:
        last = incoming[i - 1]  # (a typed local compiled: its time a C struct slot)
        if last.t_send <= e.t_send:
            break
        i -= 1
    incoming.insert(i, e)


class Medium:
    """One replica of an emulated bus, seen from node ``me`` (see the module docstring).

    ``add(msg, sender, t_ns)`` a frame sent on the bus; ``advance(T)`` decides the wire up to ``T`` and
    returns what ``me`` receives up to ``T`` (frames of others, error frames, its state changes);
    ``bus_off(T)`` whether ``me`` may not send at ``T``; ``busy_ns(T)`` the wire's busy time before ``T``.
    """

    def __init__(self, me: str, *, bitrate: int, data_bitrate: int | None = None,
                 faults: Iterable[Mapping[str, Any]] = (), seed: int = 0, device: str = "") -> None:
        if bitrate <= 0:
            raise ValueError(f"bitrate must be positive, not {bitrate}")
        self.me = me
        self.bitrate = int(bitrate)
        self.data_bitrate = int(data_bitrate) if data_bitrate else None
        self.faults = [dict(f) for f in faults]
        self.rng = random.Random(f"{seed}/{device}")  # str seeds are hashed the same in every process
        self.nodes: dict[str, FaultConfinement] = {me: FaultConfinement()}
        # frames not yet on the wire (Pending): in send order until sent (``_arrive``), then in arbitration
        # order while they contend (``_contend``)
        self._incoming: list[Pending] = []
        self._ready: list[Pending] = []
        self._seq = 0
        self._free_at = 0  # the wire is idle from then on
        self._not_before: dict[str, int] = {}  # error-passive senders wait 8 bits after their frame or error
        self._bus_off: dict[str, tuple[int, int]] = {}  # sender -> (since, recovers at)
        self._discard_before: dict[str, int] = {}  # frames a sender had pending when it went bus-off
        self._discarding: set[int] = set()  # seq of the pending frames their senders drop on losing arbitration
        self._deliver: list[tuple[int, int, Frame]] = []  # a heap: (t_ns, n, frame) for me
        self._delivered = 0
        self._busy = 0  # busy ns of every transmission decided so far
        self._wire: dict[Any, int] = {}  # frame bits -> ns on this bus (a few hundred distinct lengths)
        self._last_end = 0
        self._queued_max = 0  # (stats["queued_max"], read without the dict)
        self.changes: list[tuple[int, str, int, int]] = []  # me: (t_ns, state, tec, rec)
        #: me: (t_ns the last bit left the wire, frame) of each frame of its own transmitted without error, when
        #: ``confirms`` (a sender that wants confirmations, as FMI-LS-BUS's Confirm operation).
        self.done: list[tuple[int, Frame]] = []
        self.confirms = False
        #: me: (t_ns it lost, frame) of each frame of its own sent with ``discard`` and dropped on losing arbitration.
        self.lost: list[tuple[int, Frame]] = []
        self.stats = {"bus_errors": 0, "error_passive": 0, "bus_off": 0, "recovered": 0, "bus_off_dropped": 0,
                      "queued_max": 0}
        self._babblers = [f for f in self.faults if f["kind"] == "babbling"]
        self._bit_errors = [f for f in self.faults if f["kind"] == "bit_errors"]
        self._babble_msgs = {id(f): Frame(arbitration_id=int(f.get("id", 0)),
                                          is_extended_id=bool(f.get("extended", False)),
                                          data=bytes(f.get("data", bytes(8))), channel=BABBLER)
                             for f in self._babblers}
        #: Whether anything can fail on this bus (faults given); else nobody is ever bus-off.
        self.can_fail = bool(self.faults)
        #: ``advance(T)``: on a bus without faults no errors can happen (every node stays error-active with both
        #: counters at 0), so the short path decides it; else the general one.
        self.advance = self._advance_plain if not self.faults else self._advance_faults

    # -- input ---------------------------------------------------------------------------------------
    def add(self, msg: Frame | can.Message, sender: str, t_ns: int, discard: bool = False) -> None:
        """A frame ``sender`` sent at ``t_ns`` (the sender's own replica adds it at send, the others after sync);
        ``discard``: its sender drops it if it loses arbitration (see the module docstring). The medium keeps
        (and delivers, stamped) a hil Frame: ``msg`` itself if it is one, else a Frame of its fields."""
        off = self._discard_before
        if off and t_ns < off.get(sender, -1):
            return  # it was pending when its sender went bus-off
        if sender not in self.nodes:
            self.nodes[sender] = FaultConfinement()
        self._seq += 1
        if discard:
            self._discarding.add(self._seq)
        frame = as_frame(msg)
        aid, data = frame.arbitration_id, frame.data
        if (self.can_fail or frame.is_extended_id or frame.is_remote_frame or frame.is_fd or aid >> 11
                or len(data) > 8):
            prio, bits = priority(frame), message_bits(frame)
            ns = self._ns(bits)
        else:  # a classic standard data frame on a bus without faults, the commonest: every frame, twice. Its
            # priority and the wire time of its bits (message_bits, wire_ns) inlined: the same integers, in C
            prio, bits = aid << 21, None
            total = 19 + 8 * len(data) + 15 + classic_stuff(aid, False, False, len(data), data) + TRAILER_BITS
            ns = -(-total * 1_000_000_000 // self.bitrate)
        _arrive(self._incoming, _pending(t_ns, self._seq, sender, prio, frame, bits, ns))

    def bus_off(self, t_ns: int) -> bool:
        """Whether ``me`` is off the bus at ``t_ns`` (after ``advance(t_ns)``)."""
        off = self._bus_off.get(self.me)
        return off is not None and off[0] <= t_ns < off[1]

    @property
    def state(self) -> str:
        return self.nodes[self.me].state

    def counters(self) -> FaultConfinement:
        return self.nodes[self.me]

    def unknown_fault_nodes(self) -> list[str]:
        """Nodes a fault names that never sent a frame this replica saw (their name without the mark)."""
        named = {f["node"] for f in self._bit_errors if f.get("node")}
        return sorted(n.rpartition(":")[2] for n in named - set(self.nodes))

    def busy_ns(self, t_ns: int) -> int:
        """Busy time of the wire before ``t_ns`` (every transmission starting before it is decided)."""
        return self._busy - max(0, self._last_end - t_ns)

    # -- the wire --------------------------------------------------------------------------------------
    def _advance_plain(self, t_ns: int) -> list[Frame]:
        """``advance`` of a bus without faults (the common case, every step of every port): nothing can fail,
        so nobody is suspended, bus-off or counting errors, and a transmission is the winner's wire time.
        The same decisions as ``_advance_faults``, without the checks that cannot apply."""
        incoming, ready, deliver, stats = self._incoming, self._ready, self._deliver, self.stats
        me = self.me
        out = []
        while True:
            a = self._free_at
            if not ready:
                if not incoming:
                    break
                e = incoming[0]
                if e.t_send > a:
                    a = e.t_send
            if a >= t_ns:
                break
            _contend_arrived(incoming, ready, a)
            if len(ready) > self._queued_max:
                self._queued_max = stats["queued_max"] = len(ready)
            e = ready.pop()
            sender, msg, ns = e.sender, e.msg, e.ns
            if self._discarding:  # (nothing fails here: the winner is on the wire for good)
                self._discarding.discard(e.seq)
                if ready:
                    self._lose(a, sender, msg)
            if msg.error_state_indicator:  # (an error-active node sends ESI clear; the bit is stuffed too)
                ns = self._ns(message_bits(_with_esi(msg, False)))
            end = a + ns
            if sender != me:
                msg.timestamp = end / 1e9  # (the transport's copy is this replica's own)
                msg.error_state_indicator = False
                msg.is_rx = True
                self._delivered += 1
                if end <= t_ns and not deliver:  # (ends only grow here: what is due now goes out in wire order)
                    out.append(msg)
                else:
                    _push(deliver, (end, self._delivered, msg))
            elif self.confirms:
                self.done.append((end, msg))
            self._busy += ns
            self._last_end = self._free_at = end
        while deliver and deliver[0][0] <= t_ns:
            out.append(_pop(deliver)[2])
        return out

    def _ns(self, bits: Any) -> int:
        """The wire time of ``bits`` on this bus (a few hundred distinct lengths: cached)."""
        ns = self._wire.get(bits)
        if ns is None:
            ns = self._wire[bits] = wire_ns(bits, self.bitrate, self.data_bitrate)
        return ns

    def _advance_faults(self, t_ns: int) -> list[Frame]:
        """``advance``: decide every transmission that starts before ``t_ns``; what ``me`` receives up to ``t_ns``."""
        incoming, ready = self._incoming, self._ready
        babblers, discard, stats = self._babblers, self._discard_before, self.stats
        while True:
            a = self._free_at
            if not ready:
                nxt = incoming[0].t_send if incoming else _NEVER
                if babblers:
                    nxt = min(nxt, self._next_babble(a))
                if nxt > a:
                    a = nxt
            if a >= t_ns:
                break
            if self._bus_off:
                self._recoveries(a)
            n = 0
            while n < len(incoming) and incoming[n].t_send <= a:
                e = incoming[n]
                n += 1
                if discard and e.t_send < discard.get(e.sender, -1):
                    self._discarding.discard(e.seq)
                else:
                    _contend(ready, e)
            del incoming[:n]
            if len(ready) > self._queued_max:
                self._queued_max = stats["queued_max"] = len(ready)
            winner = self._arbitrate(a)
            if winner is None:  # only suspended (error-passive) senders are ready: the bus idles until...
                wait = min([t for t in self._not_before.values() if t > a] + [self._next_babble(a + 1)])
                if incoming:
                    wait = min(wait, incoming[0].t_send)
                if wait >= t_ns:  # ... a time a later step decides, when every frame sent before it is known
                    break
                self._free_at = wait
                continue
            if self._discarding and ready:
                self._lose(a, winner[0], winner[1])
            self._transmit(a, *winner)
        if self._bus_off:
            self._recoveries(t_ns)
        out = []
        deliver = self._deliver
        while deliver and deliver[0][0] <= t_ns:
            out.append(heapq.heappop(deliver)[2])
        return out

    def _put(self, t_ns: int, msg: Frame | can.Message) -> None:
        """``msg`` reaches me at ``t_ns`` (a recovery may be decided after a frame that ends later), as a Frame."""
        self._delivered += 1
        heapq.heappush(self._deliver, (t_ns, self._delivered, as_frame(msg)))

    def _next_babble(self, a: int) -> int:
        """When a babbler next wants the bus, from ``a`` on."""
        best = _NEVER
        for f in self._babblers:
            start = max(a, f["at"], self._not_before.get(BABBLER, 0))
            off = self._bus_off.get(BABBLER)
            if off is not None and off[0] <= start < off[1]:
                start = off[1]
            if start < f["until"]:
                best = min(best, start)
        return best

    def _arbitrate(self, a: int) -> tuple[str, Frame, Any, Pending | None] | None:
        """The frame that wins the bus at ``a``: (sender, frame, its bits, its entry taken off ``ready``; None
        for a babbler's)."""
        ready = self._ready
        found = None
        for i in range(len(ready) - 1, -1, -1):  # (in arbitration order)
            if self._not_before.get(ready[i].sender, 0) <= a:  # (not an error-passive sender still suspended)
                found = ready.pop(i)
                break
        if self._babblers and self._next_babble(a) == a:
            for f in self._babblers:
                if f["at"] <= a < f["until"]:
                    msg = self._babble_msgs[id(f)]
                    if found is None or priority(msg) < found.prio:
                        if found is not None:
                            _contend(ready, found)
                        copy = Frame(arbitration_id=msg.arbitration_id, is_extended_id=msg.is_extended_id,
                                     data=msg.data, channel=BABBLER)
                        return BABBLER, copy, message_bits(copy), None
        if found is None:
            return None
        return found.sender, found.msg, found.bits, found

    def _transmit(self, a: int, sender: str, msg: Frame, bits: Any, entry: Pending | None) -> None:
        """One transmission attempt starting at ``a``: a frame on the wire, or an error frame and a retry."""
        node = self.nodes.get(sender) or self.nodes.setdefault(sender, FaultConfinement())
        if bits is None:  # (a classic frame taken on a bus without faults: only its wire time was needed)
            bits = message_bits(msg)
        esi = msg.is_fd and node.state != ERROR_ACTIVE
        if esi != msg.error_state_indicator:  # the ESI bit is stuffed too
            bits = message_bits(_with_esi(msg, esi))
        rate = 0.0
        if self._bit_errors:
            rate = sum(f["rate"] for f in self._bit_errors
                       if f["at"] <= a < f["until"] and f.get("node") in (None, sender))
        error_at = None
        if rate > 0:
            u = self.rng.random()
            pos = 0 if rate >= 1 else int(math.log1p(-u) / math.log1p(-rate))
            if pos < bits.total - 10:  # up to the ACK delimiter (an error in EOF is not modelled)
                error_at = pos
        me = self.nodes[self.me]
        listening = sender != self.me and (not self._bus_off or not self.bus_off(a))
        if error_at is None:
            end = a + self._ns(bits)
            if node.tec:
                self._change(sender, node.transmitted(), end)
            if sender == self.me and self.confirms:
                self.done.append((end, msg))
            if entry is not None and self._discarding:
                self._discarding.discard(entry.seq)  # on the wire: nothing can discard it any more
            if listening:
                msg.timestamp = end / 1e9  # (the transport's copy is this replica's own)
                msg.error_state_indicator = esi
                msg.is_rx = True
                self._put(end, msg)
                if me.rec:
                    self._change(self.me, me.received(), end)
        else:
            self.stats["bus_errors"] += 1
            head = bits.arbitration - TRAILER_BITS  # the bits before the data phase (all of them without BRS)
            if bits.data and error_at >= head:
                sent_ns = bits_ns(head, self.bitrate) + bits_ns(error_at + 1 - head, self.data_bitrate or self.bitrate)
            else:
                sent_ns = bits_ns(error_at + 1, self.bitrate)
            end = a + sent_ns + bits_ns(ERROR_FRAME_BITS, self.bitrate)
            if entry is not None:
                _contend(self._ready, entry)  # retransmitted (unless its sender goes bus-off now)
            new = node.transmit_error()
            if sender == self.me:
                self._put(end, bus_error_frame(end, me, transmitting=True, channel=BUS))
            self._change(sender, new, end)
            if listening:
                new = me.receive_error()
                self._put(end, bus_error_frame(end, me, transmitting=False, channel=BUS))
                self._change(self.me, new, end)
        if node.state == ERROR_PASSIVE:
            self._not_before[sender] = end + bits_ns(SUSPEND_BITS, self.bitrate)
        else:
            self._not_before.pop(sender, None)
        self._busy += end - a
        self._last_end = end
        self._free_at = end

    def _change(self, who: str, new: str | None, t_ns: int) -> None:
        """``who``'s counters changed at ``t_ns``; ``new`` is its state if that changed."""
        if new is None:
            return
        node = self.nodes[who]
        if new == BUS_OFF:
            self._bus_off[who] = (t_ns, t_ns + bits_ns(BUS_OFF_RECOVERY_BITS, self.bitrate))
            self._discard_before[who] = t_ns
            kept = [e for e in self._ready if e.sender != who]
            self._discarding.difference_update(e.seq for e in self._ready if e.sender == who)
            if who == self.me:
                self.stats["bus_off_dropped"] += len(self._ready) - len(kept)
            self._ready[:] = kept  # in place: advance() holds the list (in arbitration order still)
        if who == self.me:
            if new in (BUS_OFF, ERROR_PASSIVE):
                self.stats[new] += 1
            self.changes.append((t_ns, new, node.tec, node.rec))
            self._put(t_ns, state_frame(t_ns, new, node, channel=BUS))

    def _lose(self, a: int, winner: str, msg: Frame) -> None:
        """``winner``'s ``msg`` won the arbitration at ``a``: the frames that contended with it and lost, and whose
        senders discard them on a loss, are dropped (in every replica alike: the same frames, the same order)."""
        ready, discarding, not_before = self._ready, self._discarding, self._not_before
        first: dict[str, Pending] = {}  # each other sender's frame on the bus: its first pending one
        for e in reversed(ready):  # (in arbitration order)
            who = e.sender
            if who != winner and who not in first and not_before.get(who, 0) <= a:
                first[who] = e
        gone = {e.seq for e in first.values() if e.seq in discarding}
        if not gone:
            return
        discarding -= gone
        own = [e for e in reversed(ready) if e.seq in gone and e.sender == self.me]
        ready[:] = [e for e in ready if e.seq not in gone]  # in place: advance() holds the list
        top = priority(msg)
        for e in own:
            self.lost.append((a + bits_ns(1 + _lost_at(top, e.prio, msg.is_extended_id), self.bitrate), e.msg))

    def _recoveries(self, t_ns: int) -> None:
        """Bus-off senders whose 128 x 11 recessive bits are over by ``t_ns`` are error-active again."""
        for who, (since, until) in list(self._bus_off.items()):
            if until <= t_ns:
                del self._bus_off[who]
                node = self.nodes[who]
                node.recover()
                if who == self.me:
                    self.stats["recovered"] += 1
                    self.changes.append((until, node.state, 0, 0))
                    self._put(until, state_frame(until, node.state, node, recovered=True, channel=BUS))


def _lost_at(winner: int, loser: int, extended: bool) -> int:
    """How many bits after SOF a frame of priority ``loser`` sends before it loses to ``winner`` (stuff bits not
    counted): up to its first recessive bit where the winner's is dominant (the priority's bits are the
    arbitration field's, in wire order); a tie (one ID, two senders: decided by name) at the field's end."""
    diff = winner ^ loser
    if diff:
        return 33 - diff.bit_length()
    return 32 if extended else 12


def _with_esi(msg: can.Message, esi: bool) -> can.Message:
    return can.Message(arbitration_id=msg.arbitration_id, is_extended_id=msg.is_extended_id, data=msg.data,
                       is_fd=msg.is_fd, bitrate_switch=msg.bitrate_switch, error_state_indicator=esi, check=False)
