"""The base of a device handle: a kind writes raw send and receive, the base makes the traffic deterministic.

As python-can's ``BusABC`` owns what every interface shares, :class:`DeviceHandle` owns what every device
kind needs to give the same result in every process layout, so that a kind writes none of it:

* **counting**: every message :meth:`~DeviceHandle.send` put on the medium counts in ``sent``;
* **exact sync**: before each step in virtual time the framework calls :meth:`~DeviceHandle.sync` with how
  many messages the *other* nodes had sent on the device before the step; the base takes exactly that many
  from the medium (waiting, bounded by the stall timeout), so a message sent at step ``t`` is seen strictly
  after ``t``, and :meth:`~DeviceHandle.receive` hands the node exactly that batch;
* **hold-back**: a message stamped at or after the step being synced (sent at this step or later: across
  processes it can overtake a late one of another sender) waits for a later step instead of being counted;
* **echoes**: on a medium that hands a sender its own messages back (``echoes``), those are counted with
  the others' and dropped;
* **the stall**: when the count does not arrive in time, :class:`~hil.node.StallError` says how many
  messages are missing, of how many, on which device;
* **carrying**: across processes in virtual time the framework may carry the traffic in the
  acknowledgements its processes exchange anyway (``carry``/``carried``/``deliver``); the base packs what
  it sent and takes what the others sent, so that ``sync`` never waits on the medium.

In real time ``sync`` is not called: ``receive`` reads, without waiting, whatever has arrived.

A kind implements :meth:`~DeviceHandle._open`, :meth:`~DeviceHandle._close`, :meth:`~DeviceHandle._transmit`
(raw send: put one message on the medium) and :meth:`~DeviceHandle._poll` (raw receive: a non-blocking poll,
one message that has arrived or None), and may give :meth:`~DeviceHandle._wait` (block until one arrives). A kind whose wire carries when and by whom a message was sent says so in
:meth:`~DeviceHandle._classify` (its stamp, or that it is an echo) and gives the batch its order in
:meth:`~DeviceHandle._order`; one with opaque byte payloads uses :class:`Datagrams`, which frames each payload
with its sender and stamp itself. ``hil.testing.check_device_kind`` checks a kind in both layouts.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any, ClassVar

import msgspec

from hil.node import Exchange, NodeError, StallError

#: What :meth:`DeviceHandle._classify` answers for a message that is this handle's own, handed back by the
#: medium (counted with the others', never handed to the node) ...
ECHO = -1
#: ... and for a message that is no part of the run's exchange (from outside the run: neither counted nor
#: handed over in virtual time; the kind counts or reports it). (Stamps are never negative: time starts at 0.)
OUTSIDE = -2
#: Real time: the most messages one ``receive`` reads (a sender that floods the medium faster than it is read
#: must not keep the node from ever finishing its step; the rest waits for the next steps).
DRAIN_MAX = 1000
#: The longest single wait on the medium inside ``sync`` (the stall deadline is checked between waits).
WAIT_SLICE_S = 0.25

_encode = msgspec.json.Encoder().encode
_decoders: dict[Any, msgspec.json.Decoder] = {}


class DeviceHandle(Exchange):
    """One node's handle on one device: raw send/receive by the kind, determinism by the base (see the module).

    ``owner`` is the node's name (error messages name it); ``virtual`` is False in real time."""

    #: How the stall message calls what is missing ("CAN frames", "MAVLink packets").
    noun: ClassVar[str] = "messages"
    #: The medium hands a sender its own messages back (a multicast group): they count, as ECHO.
    echoes: bool = False
    #: The framework may carry this kind's traffic across processes in virtual time (:meth:`carry`).
    carries: bool = False
    #: The type of one packed message (:meth:`_pack`), for decoding what another process carried.
    Packed: ClassVar[Any] = Any
    #: Exceptions of :meth:`_poll` that mean "a packet that is not a message": passed to :meth:`_bad`, skipped.
    BadPacket: ClassVar[tuple[type[Exception], ...]] = ()

    def __init__(self, device: str, *, owner: str = "", virtual: bool = True):
        super().__init__(device)
        self.owner = owner
        self.virtual = virtual
        #: Messages of the exchange taken from the medium, own echoes included: what ``sync`` counts to.
        self.taken = 0
        self.carrying = False  # the framework carries the traffic (virtual time, users in several processes)
        self._batch: list[Any] = []
        self._synced = False
        self._early: list[tuple[int, Any]] = []  # (stamp, message): read early, for a later step
        self._out: list[tuple[int, Any]] = []  # carrying: (t_ns, packed) sent since ``carried`` last took them
        self._delivered: list[tuple[int, Any]] = []  # carrying: the others' (t_ns, message), in delivery order
        if self.Packed not in _decoders:
            _decoders[self.Packed] = msgspec.json.Decoder(list[tuple[int, self.Packed]])
        self._decode = _decoders[self.Packed].decode

    # -- what a kind implements ---------------------------------------------------------------------
    def _open(self) -> None:
        """Acquire the medium (a socket, a python-can bus). Raise anything: the base names node and device."""

    def _close(self) -> None:
        """Release it (may raise: the base swallows it, a close never fails a run)."""

    def _transmit(self, msg: Any, t_ns: int) -> bool:
        """Put ``msg`` (sent at ``t_ns``) on the medium; False when it did not go (not counted as sent)."""
        raise NotImplementedError

    def _poll(self) -> Any | None:
        """One message that has arrived, else None; never waits (a kind may make it an attribute: a bound method
        of its library, such as a bus's ``recv_nowait``)."""
        raise NotImplementedError

    def _wait(self, timeout_s: float) -> Any | None:
        """Wait up to ``timeout_s`` for a message: it, or None (default: a short sleep, then a poll)."""
        time.sleep(min(timeout_s, 0.001))
        return self._poll()

    def _bad(self, exc: Exception) -> None:
        """A packet :meth:`_poll` refused with one of :attr:`BadPacket` (the kind counts it)."""

    def _classify(self, msg: Any) -> int | None:
        """A message read from the medium: the simulated time it was sent at (ns), :data:`ECHO`, :data:`OUTSIDE`,
        or None when the wire does not say (then only a medium with one sender that keeps its order, like a
        point-to-point link, is deterministic)."""
        return None

    def _order(self, batch: list[Any], t_ns: int | None) -> list[Any]:
        """The batch of one sync as the node is handed it (arrival order differs between layouts when several
        nodes send: a kind with several senders sorts, e.g. by stamp and sender)."""
        return batch

    def _stray(self, msg: Any) -> None:
        """A message read from the medium while the framework carries the exchange (from outside the run, or
        the run's own read back): never part of it; the kind may count it."""

    def _more(self) -> bool:
        """False when nothing more can arrive while ``sync`` waits (an in-process medium): a stall at once."""
        return True

    def _stall_detail(self) -> str:
        """More for the stall message (", 3 FD frames dropped")."""
        return ""

    def _pack(self, msg: Any) -> Any:
        """A sent message as a JSON-able value of type :attr:`Packed`, to be carried to another process."""
        return msg

    def _unpack(self, sender: str, t_ns: int, packed: Any) -> Any | None:
        """A carried message of node ``sender`` as the medium would have delivered it; None drops it."""
        return packed

    # -- the node's side ----------------------------------------------------------------------------
    def open(self) -> "DeviceHandle":
        """Open the medium; any failure is a :class:`NodeError` naming the node and the device."""
        try:
            self._open()
        except Exception as exc:
            why = str(exc) if isinstance(exc, NodeError) else f"{type(exc).__name__}: {exc}"
            who = f"node {self.owner!r} " if self.owner else ""
            raise NodeError(f"{who}failed opening device {self.device!r}: {why}") from exc
        return self

    def close(self) -> None:
        """Close the medium; never raises."""
        try:
            self._close()
        except Exception:  # pragma: no cover - best effort at stop
            pass

    def send(self, msg: Any, t_ns: int) -> bool:
        """Send ``msg`` at simulated (or paced) time ``t_ns``; False if it did not go (then it is not counted)."""
        if not self._transmit(msg, t_ns):
            return False
        self.sent += 1
        if self.carrying:
            self._out.append((t_ns, self._pack(msg)))
        return True

    def receive(self) -> list[Any]:
        """This step's messages: in virtual time exactly the batch ``sync`` took, in real time what has arrived."""
        if self._synced:
            batch, self._batch, self._synced = self._batch, [], False
            return batch
        return self._drain()

    # -- virtual time -------------------------------------------------------------------------------
    def sync(self, others_sent: int, timeout_s: float, t_ns: int | None = None) -> None:
        """Hold exactly the messages the others sent before the step at ``t_ns`` (blocking, bounded by
        ``timeout_s``); with ``t_ns``, messages stamped at or after it wait for a later step."""
        needed = others_sent + (self.sent if self.echoes and not self.carrying else 0)
        batch: list[Any] = []
        if self.carrying:
            self._take_carried(needed, t_ns, batch)
        else:
            if self._early:
                self._take_early(needed, t_ns, batch)
            taken = self.taken
            if taken < needed:  # (every message of every step comes through here: one loop, on locals)
                poll, early, bad = self._poll, self._early, self.BadPacket  # (_classify: a C call compiled)
                deadline: float | None = None
                while taken < needed:
                    try:
                        msg = poll()
                        if msg is None:
                            now = time.monotonic()  # a bounded framework wait, not node time
                            if deadline is None:
                                deadline = now + timeout_s
                            if now >= deadline or not self._more():
                                self.taken = taken
                                raise self._stalled(needed)
                            msg = self._wait(min(deadline - now, WAIT_SLICE_S))
                            if msg is None:
                                continue
                    except bad as exc:
                        self._bad(exc)
                        continue
                    stamp = self._classify(msg)
                    if stamp is not None:
                        if stamp < 0:  # ECHO (counted, dropped) or OUTSIDE (neither)
                            taken += stamp == ECHO
                            continue
                        if t_ns is not None and stamp >= t_ns:  # sent at this step or later: held back
                            early.append((stamp, msg))
                            continue
                    taken += 1
                    batch.append(msg)
                self.taken = taken
        batch = self._order(batch, t_ns)
        if self._synced:  # sync twice without receive: keep what was taken
            batch = self._batch + batch
        self._batch, self._synced = batch, True

    def _take_early(self, needed: int, limit: int | None, batch: list[Any]) -> None:
        early, self._early = self._early, []
        for stamp, msg in early:
            if self.taken < needed and (limit is None or stamp < limit):
                self.taken += 1
                batch.append(msg)
            else:
                self._early.append((stamp, msg))

    def _stalled(self, needed: int) -> StallError:
        held = f", {len(self._early)} later ones held back" if self._early else ""
        echoes = ", own echoes included" if self.echoes else ""
        return StallError(f"waiting for {needed - self.taken} more {self.noun} on device {self.device!r} "
                          f"(have {self.taken} of {needed}{echoes}{held}{self._stall_detail()})")

    def _drain(self) -> list[Any]:
        """Real time: what has arrived, at most :data:`DRAIN_MAX` messages a step; own echoes dropped."""
        out = [msg for _, msg in self._early]
        self._early = []
        for msg in self._arrived(DRAIN_MAX):
            stamp = self._classify(msg)
            if stamp == ECHO:
                self.taken += 1
            elif stamp != OUTSIDE:
                out.append(msg)
        return out

    def _arrived(self, most: int = -1) -> Iterator[Any]:
        """What the medium holds now (at most ``most`` packets read), without waiting; bad packets skipped."""
        while most != 0:
            most -= 1
            try:
                msg = self._poll()
            except self.BadPacket as exc:
                self._bad(exc)
                continue
            if msg is None:
                return
            yield msg

    # -- virtual time across processes: the framework carries the traffic ---------------------------
    def carry(self) -> bool:
        """Let the framework carry this device's traffic (virtual time, users in several processes): yes when
        the kind :attr:`carries`. Every handle of a device must answer alike, whichever process it is in."""
        if not (self.carries and self.virtual):
            return False
        self.carrying = True
        return True

    def carried(self) -> bytes | None:
        """What this handle sent since the last call, as JSON: ``[[t_ns, packed], ...]`` (None: nothing)."""
        if not self._out:
            return None
        out, self._out = self._out, []
        return _encode(out)

    def deliver(self, sender: str, data: bytes, count: int) -> None:
        """What node ``sender`` sent (its ``carried`` value, ``count`` messages by its counts), as the medium
        would deliver it. A value that does not decode or holds another number raises ``ValueError`` and
        delivers nothing."""
        items = self._decode(data)
        if len(items) != count:
            raise ValueError(f"{len(items)} messages where {sender!r} counts {count}")
        unpack = self._unpack
        new = [(t, m) for t, m in ((t, unpack(sender, t, packed)) for t, packed in items) if m is not None]
        self._delivered.extend(new)

    def _take_carried(self, needed: int, limit: int | None, batch: list[Any]) -> None:
        """``sync`` of a carried handle: every message is here by now (each came with the acknowledgement that
        counts it); what the medium still brings is not part of the exchange."""
        for msg in self._arrived():
            self._stray(msg)
        later = []
        for t, msg in self._delivered:
            if self.taken < needed and (limit is None or t < limit):
                self.taken += 1
                batch.append(msg)
            else:
                later.append((t, msg))
        self._delivered = later
        if self.taken < needed:  # the transport waited for the acknowledgements that carry them
            raise StallError(f"{needed - self.taken} {self.noun} on device {self.device!r} counted by the other "
                             f"nodes' acknowledgements were not in them (have {self.taken} of {needed})")


class Datagram(msgspec.Struct, frozen=True, array_like=True):
    """One payload a :class:`Datagrams` handle received: when and by whom it was sent, and its bytes."""

    t_ns: int
    sender: str
    payload: bytes


_encode_datagram = msgspec.msgpack.Encoder().encode
_decode_datagram = msgspec.msgpack.Decoder(Datagram).decode


class Datagrams(DeviceHandle):
    """A device of opaque byte payloads (a datagram socket, a pipe, a radio): the kind implements
    :meth:`_write` and :meth:`_read` of whole datagrams; the base frames each payload with its stamp and
    sender, so that hold-back, echoes, the batch's order (stamp, then sender, then each sender's order) and
    carrying need nothing of the kind. ``send(payload, t_ns)`` takes bytes; ``receive()`` gives
    :class:`Datagram` s. A datagram that is not such a frame is counted in ``bad`` and skipped."""

    carries = True
    Packed = bytes

    def __init__(self, device: str, *, owner: str = "", virtual: bool = True):
        super().__init__(device, owner=owner, virtual=virtual)
        self.bad = 0

    def _write(self, data: bytes) -> bool:
        """Send one datagram; False when it did not go."""
        raise NotImplementedError

    def _read(self, timeout_s: float) -> bytes | None:
        """One datagram that has arrived, else None (``timeout_s`` 0: never wait)."""
        raise NotImplementedError

    def _transmit(self, msg: bytes, t_ns: int) -> bool:
        return self._write(_encode_datagram(Datagram(t_ns, self.owner, bytes(msg))))

    def _poll(self) -> Datagram | None:
        data = self._read(0.0)
        return None if data is None else _decode_datagram(data)

    def _wait(self, timeout_s: float) -> Datagram | None:
        data = self._read(timeout_s)
        return None if data is None else _decode_datagram(data)

    BadPacket = (msgspec.DecodeError,)  # (ValidationError is one)

    def _bad(self, exc: Exception) -> None:
        self.bad += 1

    def _classify(self, msg: Datagram) -> int:
        return ECHO if msg.sender == self.owner else msg.t_ns

    def _order(self, batch: list[Datagram], t_ns: int | None) -> list[Datagram]:
        return sorted(batch, key=_stamp_and_sender)  # stable: each sender's own order is kept

    def _pack(self, msg: bytes) -> bytes:
        return bytes(msg)

    def _unpack(self, sender: str, t_ns: int, packed: bytes) -> Datagram:
        return Datagram(t_ns, sender, packed)


def _stamp_and_sender(d: Datagram) -> tuple[int, str]:
    return d.t_ns, d.sender
