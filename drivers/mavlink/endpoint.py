"""One MAVLink endpoint: a link, pymavlink's MAVLink 2 codec (common dialect), signing, the tlog, link
statistics, and the deterministic virtual-time exchange.

Received datagrams are parsed at once and their messages wait in an inbox until the node's step takes
them (``take``). Bad packets (a bad CRC, garbage bytes, a bad length, an unknown message id, a truncated
frame, a bad or missing signature) are counted in :attr:`stats`, never raised.

In virtual time the :class:`MavExchange` (on :class:`hil.exchange.DeviceHandle`, which does the counting, the
exact sync and the stall) makes the exchange deterministic: every datagram an endpoint sends counts in
``sent``; before each step the framework tells it how many the other side had sent, and it takes exactly
that many (in arrival order; one sender per link, and loopback UDP keeps a sender's order, as the in-process
``MemoryTransport`` does), leaving anything sent at the current step for the next. On a byte stream (a serial
line) it counts whole frames instead of reads: each send is one frame, and the bytes of frames beyond the
count wait in pymavlink's buffer for the next step.
"""

from __future__ import annotations

import hashlib
import struct
import time
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from hil.exchange import DeviceHandle

from . import codec
from .link import Addr, LinkError, Transport
from .schemas import MavlinkStats

#: Signing timestamp both ends start from in virtual time (10 µs units since 2015; a fixed value keeps
#: signed runs deterministic).
VIRTUAL_SIGNING_EPOCH = 28_399_680_000_000  # 2024-01-01 (48-bit field)

_STAT_FIELDS = MavlinkStats.__struct_fields__
_STAMP = struct.Struct(">Q").pack  # a tlog record's time
_MAGIC_V2, _SIGNED = mavlink.PROTOCOL_MARKER_V2, mavlink.MAVLINK_IFLAG_SIGNED
_BAD_DATA, _UNKNOWN = mavlink.MAVLINK_MSG_ID_BAD_DATA, mavlink.MAVLINK_MSG_ID_UNKNOWN


def signing_key(value: str | bytes | None) -> bytes | None:
    """A 32-byte key from 64 hex digits, or the SHA-256 of a passphrase (MAVProxy's ``signing setup``)."""
    if value is None or value == "":
        return None
    if isinstance(value, bytes):
        return value if len(value) == 32 else hashlib.sha256(value).digest()
    try:
        raw = bytes.fromhex(value)
        if len(raw) == 32:
            return raw
    except ValueError:
        pass
    return hashlib.sha256(value.encode()).digest()


class MavExchange(DeviceHandle):
    """An endpoint's exchange, on :class:`hil.exchange.DeviceHandle` (which counts, syncs exactly and stalls):
    raw send is one datagram (or one frame on a byte stream) to the peer, raw receive the messages of the next
    datagram or whole frame from it. A link has one sender each way and keeps its order, so the count alone
    splits the steps (no stamps on the wire, no echoes)."""

    noun = "MAVLink packets"

    def __init__(self, device: str, endpoint: "MavEndpoint | None", *, owner: str = "", virtual: bool = True):
        super().__init__(device, owner=owner, virtual=virtual)
        self.endpoint = endpoint

    def _transmit(self, buf: bytes, t_ns: int) -> bool:
        return self.endpoint.transport.send(buf)

    def _poll(self) -> list[Any] | None:
        return self.endpoint.next_unit(0.0)

    def _wait(self, timeout_s: float) -> list[Any] | None:
        return self.endpoint.next_unit(timeout_s)

    def _more(self) -> bool:
        return self.endpoint.transport.live

    def _stall_detail(self) -> str:
        return f", on {self.endpoint.transport.description}"


class MavEndpoint:
    def __init__(self, transport: Transport, *, device: str, system_id: int, component_id: int,
                 key: bytes | None = None, accept_unsigned: bool = True, virtual: bool = True,
                 tlog_path: str | None = None, extra: list[Transport] | None = None,
                 exchange: MavExchange | None = None):
        self.transport = transport
        self.extra = list(extra or [])  # real-time mirrors (a GCS port): get every message, may send to us
        self.mav = mavlink.MAVLink(None, system_id, component_id)
        self.mav.robust_parsing = True
        self.virtual = virtual
        self.device = device
        self.ex = exchange if exchange is not None else MavExchange(device, self, virtual=virtual)
        self.ex.endpoint = self
        self.counts: dict[str, int] = dict.fromkeys(_STAT_FIELDS, 0)
        self.inbox: list[Any] = []
        #: Message ids whose good frames (on the codec's path) the node takes as ``(id, system id, values)``
        #: instead of pymavlink's objects (:func:`codec.decode`'s ``unpack``); None: objects only.
        self.unpacked: frozenset[int] | None = None
        self._seq: dict[tuple[int, int], int] = {}
        self._tlog = open(tlog_path, "wb") if tlog_path else None
        self._tlog_pending: list[bytes] = []
        self.key = key
        if key is not None:
            s = self.mav.signing
            s.secret_key = key
            s.sign_outgoing = True
            s.link_id = 0
            s.timestamp = VIRTUAL_SIGNING_EPOCH if virtual else _wall_timestamp()
            s.allow_unsigned_callback = (lambda mav, msg_id: True) if accept_unsigned else (lambda mav, msg_id: False)

    # -- sending -----------------------------------------------------------------------------------
    def send(self, msg: Any, t_ns: int) -> bool:
        return self._send_frame(codec.pack(msg, self.mav), t_ns)  # (pymavlink's frame, by a plan per message)

    def send_fields(self, cls: type, fields: tuple, t_ns: int) -> bool:
        """``send(cls(*fields), t_ns)``, the same frame, without making the message object when the codec can
        frame it from the fields alone (what the telemetry streams send: the object was made for nobody)."""
        buf = codec.pack_fields(cls, fields, self.mav)
        return self._send_frame(buf, t_ns) if buf is not None else self.send(cls(*fields), t_ns)

    def _send_frame(self, buf: bytes, t_ns: int) -> bool:
        """A packed frame out: the sequence number advanced, to the peer and the mirrors, counted, logged."""
        mav, c = self.mav, self.counts
        mav.seq = (mav.seq + 1) % 256
        ok = self.ex.send(buf, t_ns)  # (counted there; a LinkError is the node's)
        if self.extra:
            for link in self.extra:
                try:
                    link.send(buf)
                except LinkError:
                    pass  # a mirror (a GCS that went away) never stops the run
        if not ok:
            c["tx_no_peer"] += 1
            return False
        c["packets_tx"] += 1
        c["bytes_tx"] += len(buf)
        if self._tlog is not None:
            self._tlog.write(self._tlog_stamp(t_ns) + buf)
        return True

    # -- receiving ---------------------------------------------------------------------------------
    def _feed(self, data: bytes, datagram: bool) -> None:
        self.inbox.extend(self._parse(data, datagram))

    def _parse(self, data: bytes, datagram: bool) -> list[Any]:
        """The good messages of a datagram (or a chunk of a stream), the bad ones counted."""
        mav, c = self.mav, self.counts
        if datagram and self.key is None and not mav.buf:
            m = codec.decode(mav, data, self.unpacked)  # one good unsigned frame of a known message: the short way
            if m is not None:  # counted as pymavlink's decode and _account count a good message (no signing here)
                n = len(data)
                c["bytes_rx"] += n
                mav.total_bytes_received += n
                mav.total_packets_received += 1
                key, seq, last_seq = (data[5], data[6]), data[4], self._seq  # (_count_seq's, inline: every frame)
                last = last_seq.get(key)
                if last is not None and seq != (last + 1) & 255:
                    c["seq_lost"] += (seq - last - 1) % 256
                last_seq[key] = seq
                c["packets_rx"] += 1
                if self._tlog is not None:
                    self._tlog_pending.append(data if type(data) is bytes else bytes(data))  # (bytes(m._msgbuf))
                return [m]
        c["bytes_rx"] += len(data)
        sig = mav.signing
        bad0, rej0 = sig.badsig_count, sig.reject_count
        m = self._one_frame(data) if datagram else None
        if m is not None:
            msgs: Any = (m,)  # (nothing went into pymavlink's framing buffer)
        else:
            try:
                msgs = mav.parse_buffer(data) or []
            except Exception:  # robust parsing should never raise; a broken frame is counted, never fatal
                msgs = []
                c["bad_length"] += 1
        good = self._account(msgs, bad0, rej0)
        if datagram and m is None and mav.buf_len() > 0:
            # a datagram ended inside a frame: it was truncated; never let it eat the next one
            c["truncated"] += 1
            mav.buf = bytearray()
            mav.buf_index = 0
            mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        return good

    def _stream_frame(self, data: bytes) -> list[Any] | None:
        """Virtual time on a byte stream (a serial line): ``data`` joins what pymavlink holds, and one whole
        frame is taken from it (a frame with a bad CRC counts, bytes between frames do not): its good messages,
        or None while no whole frame is in; the rest waits there, as the datagrams of a later step wait on UDP."""
        mav, c = self.mav, self.counts
        c["bytes_rx"] += len(data)
        sig = mav.signing
        bad0, rej0 = sig.badsig_count, sig.reject_count
        if data:
            mav.buf.extend(data)
            mav.total_bytes_received += len(data)
        msgs, framed = [], False
        while not framed:
            try:
                m = mav.parse_char(b"")
            except Exception:  # (robust parsing should never raise)
                c["bad_length"] += 1
                break
            if m is None:
                break
            msgs.append(m)
            framed = m.get_msgId() != _BAD_DATA or "CRC" in getattr(m, "reason", "") or "signature" in getattr(m, "reason", "")
        good = self._account(msgs, bad0, rej0)
        return good if framed else None

    def _account(self, msgs: Any, bad0: int, rej0: int) -> list[Any]:
        """Count parsed messages (bad ones by kind); the good ones. ``bad0``/``rej0``: the signing counters
        before they were parsed."""
        c = self.counts
        good = []
        sig = self.mav.signing
        for m in msgs:
            h = m.get_header()  # (msgId, srcSystem, srcComponent, seq: what get_msgId() ... read)
            mid = h.msgId
            if mid == _BAD_DATA:
                reason = getattr(m, "reason", "")
                if "signature" in reason:
                    pass  # counted from the signing counters below
                elif "CRC" in reason:
                    c["bad_crc"] += 1
                elif "prefix" in reason:
                    c["bad_prefix"] += 1
                else:
                    c["bad_length"] += 1
                continue
            if mid == _UNKNOWN or isinstance(m, mavlink.MAVLink_unknown):
                c["unknown_id"] += 1
                continue
            self._count_seq((h.srcSystem, h.srcComponent), h.seq)
            good.append(m)
            if self._tlog is not None:
                self._tlog_pending.append(bytes(m.get_msgbuf()))
        badsig = sig.badsig_count - bad0
        if badsig or sig.reject_count != rej0:
            c["bad_signature"] += badsig
            c["unsigned_rejected"] += max(0, sig.reject_count - rej0 - badsig)
        return good

    def _count_seq(self, key: tuple[int, int], seq: int) -> None:
        """A good message from ``key`` (system, component) numbered ``seq``: counted, and the sequence numbers it
        skipped since its sender's last."""
        c = self.counts
        last = self._seq.get(key)
        if last is not None and seq != (last + 1) & 255:
            c["seq_lost"] += (seq - last - 1) % 256
        self._seq[key] = seq
        c["packets_rx"] += 1

    def _one_frame(self, data: bytes) -> Any:
        """A datagram that is exactly one MAVLink 2 frame by its header (what pymavlink sends: one frame a
        datagram) goes to pymavlink's ``decode`` at once, which checks the length, the CRC and the signature as
        its framing would: the message, or BAD_DATA with pymavlink's reason. None for anything else (MAVLink 1,
        garbage, several or partial frames): pymavlink's byte-by-byte framing takes it."""
        mav = self.mav
        n = len(data)
        if n < 12 or data[0] != _MAGIC_V2 or mav.buf or data[2] & ~_SIGNED:
            return None
        if n != data[1] + (25 if data[2] else 12):  # header 10 + CRC 2 (+ signature 13)
            return None
        mav.total_bytes_received += n
        mav.total_packets_received += 1
        try:
            return mav.decode(bytearray(data))
        except mavlink.MAVError as reason:
            mav.total_receive_errors += 1
            return mavlink.MAVLink_bad_data(bytearray(data), reason.message)

    def _from_peer(self, addr: Addr | None) -> bool:
        peer = self.transport.peer
        return peer is None or addr is None or (addr[1] == peer[1] and (addr[0] == peer[0] or peer[0] in ("0.0.0.0", "")))

    def poll(self) -> int:
        """Real time: drain whatever has arrived on the link (and on the mirrors), never blocking."""
        n = 0
        for link in [self.transport, *self.extra]:
            while True:
                got = link.recv()
                if got is None:
                    break
                self._feed(got[0], link.datagram)
                n += 1
        return n

    def next_unit(self, timeout_s: float) -> list[Any] | None:
        """Virtual time: the good messages of the next datagram from the peer (or whole frame, on a byte
        stream), waiting up to ``timeout_s``; None when none has arrived. A datagram from elsewhere is counted
        (``foreign``), never part of the exchange."""
        t = self.transport
        stream = not t.datagram  # a serial line: count frames, not reads
        while True:
            if stream and (unit := self._stream_frame(b"")) is not None:  # whole frames read at an earlier step
                return unit
            got = t.recv()
            if got is None:
                if timeout_s <= 0 or not t.live or not t.wait_readable(timeout_s):
                    return None
                timeout_s = 0.0
                continue
            data, addr = got
            if addr is not None and self.virtual and not self._from_peer(addr):  # (None: an in-process link)
                self.counts["foreign"] += 1  # not part of the deterministic exchange
                continue
            if not stream:
                return self._parse(data, True)
            if (unit := self._stream_frame(data)) is not None:
                return unit

    def receive_exact(self, total: int, timeout_s: float) -> None:
        """Virtual time: block until ``total`` datagrams (frames) from the peer have been received, no more."""
        self.ex.sync(total, timeout_s)

    @property
    def received(self) -> int:
        """Datagrams (or stream frames) from the peer taken for the exchange."""
        return self.ex.taken

    def _tlog_stamp(self, t_ns: int) -> bytes:
        """A tlog record's time (µs since 1970, big-endian): the simulated time in virtual time (the same log
        every run), the wall clock in real time (what MAVProxy writes, so a log shows when it was flown)."""
        return _STAMP(max(0, t_ns) // 1000 if self.virtual else time.time_ns() // 1000)

    def take(self, t_ns: int) -> list[Any]:
        """The messages received since the last call (and log them in the tlog at ``t_ns``): in virtual time the
        ones of the datagrams the exchange synced. A message of an id in :attr:`unpacked` may come as
        ``(id, system id, values)`` (:func:`codec.values`), the others are pymavlink's objects."""
        msgs, self.inbox = self.inbox, []
        if self.virtual:
            for unit in self.ex.receive():
                msgs += unit
        if self._tlog is not None and self._tlog_pending:
            stamp = self._tlog_stamp(t_ns)
            for raw in self._tlog_pending:
                self._tlog.write(stamp + raw)
            self._tlog_pending = []
        return msgs

    def stats(self) -> MavlinkStats:
        self.counts["tx_retries"] = getattr(self.transport, "retries", 0)
        return MavlinkStats(**self.counts)

    def close(self) -> None:
        if self._tlog is not None:
            try:
                self._tlog.close()
            except OSError:
                pass
            self._tlog = None
        for link in [self.transport, *self.extra]:
            try:
                link.close()
            except Exception:
                pass


def _wall_timestamp() -> int:
    from .link import wall_signing_timestamp

    return wall_signing_timestamp()
