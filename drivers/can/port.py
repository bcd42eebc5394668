"""A CAN device as a node sees it: a python-can bus, deterministic in virtual time, with a candump log.

:class:`CanPort` is the handle a node gets from ``self.device(name, "can")`` (see :mod:`.device`); the
framework opens it (``can.Bus(interface=...)`` with the device's resolved settings)::

    {"interface": "hil_virtual" | "hil_udp_multicast" | "socketcan" | "pcan" | ...,
     "channel": "...", "bitrate": 500000 | None, "fd": False, "options": {...}}

and is the node's :class:`hil.node.Exchange` for that device. In virtual time the framework calls
:meth:`CanPort.sync` before each step with the number of frames the *other* nodes had sent on the device
before the step; the port then takes exactly the frames it must see, in arrival order, and no more
(frames other nodes send at the current step may already be queued: they belong to the next step), drops
its own echoes (``udp_multicast`` delivers every frame to its sender too; on a CAN bus each arbitration
ID has one sender, so an ID this port sent is an echo) and stable-sorts the batch by arbitration ID, which
makes the batch identical whatever the process layout. :meth:`CanPort.receive` returns that batch. In real
time ``sync`` is not called and ``receive`` reads, without blocking, whatever has arrived.

Emulated devices open hil's python-can interfaces: ``hil_virtual`` in one process
(:class:`hil.drivers.can.virtual.VirtualBus`) and ``hil_udp_multicast`` across processes
(:class:`hil.drivers.can.udp.UdpMulticastBus`: loopback only and keeping the sender's simulated timestamps). A lost
datagram on the group (a port that does not carry) is a stall (:class:`hil.node.StallError`), never a silent
divergence.

Across processes in virtual time the framework carries the frames itself (:meth:`CanPort.carry`): a
port hands what it sent to the engine (``carried``), which puts it in the node's acknowledgement of the
step -- the message the others wait for anyway -- and hands every other user of the device the frames in
it (``deliver``); ``sync`` then has them all by the time the counts say so, and never waits on a socket.
The frames still go onto the ``udp_multicast`` group (``UdpMulticastBus.mirror_only``: from a source
address the run's own sockets block), so an outside listener hears the run as before, and what the port
still reads from the group comes from outside the run (counted and kept out, as below). Real time stays
on the group.

An emulated bus with a ``bitrate`` (the device's ``medium`` settings) is a medium in virtual time
(:class:`hil.drivers.can.medium.Medium`, one replica in every port): ``sync`` feeds it the frames the
others sent before the step and hands the node what left the wire by then, in wire order and stamped
with the end of each frame, error frames and the node's state changes included (``state_changes``);
``send`` refuses a frame while the node is bus-off. Without a bitrate a batch is sorted by arbitration ID.

Outside peers. On an emulated bus every port marks the frames it sends (``channel`` = ``hil:<run token>:<node>``,
which python-can's ``udp_multicast`` carries on the wire; the token is drawn when the run is planned, the
device's ``mark``), so a frame without the run's mark comes from a process outside the run (a python-can script,
``cangen``, a capture of another run played back by ``can.player``, which keeps the channel it recorded). It is counted (``outside``) and, in virtual time, kept out of
the exchange with a warning: it cannot be placed in simulated time, and counting it would shift every
frame of the run by one step. In real time it is delivered like any frame. A frame from outside (or from
a real adapter) whose timestamp does not advance past the previous one of its ID (python-can leaves
``timestamp`` at 0 unless told) gets its arrival time, for that ID from then on, with a warning
(``restamped``): on ``hil_udp_multicast`` the datagram's kernel receive time (``SO_TIMESTAMPNS``, as stock
``udp_multicast`` stamps every frame), on the node's clock (the offset fixed at the first batch that needs it), so frames
that queue behind a late step keep their spacing; elsewhere the time of the step that received it.

Counters (``stats``) go into the node's ``stats`` record while it runs and, when it closes, into
``devices/<device>.<node>.json`` in the run folder (the report's device table). Logs: candump ``.log``,
and ``.asc``/``.blf`` when the device's ``logs`` asks for them (:mod:`hil.drivers.can.logs`).
"""

from __future__ import annotations

import itertools
import os
import time
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import can
import msgspec

from hil.devices import write_counters
from hil.drivers.can.errors import reported_state
from hil.drivers.can.logs import open_logs
from hil.drivers.can.medium import BABBLER, BUS, Medium
from hil.drivers.can.wire import message_bits, wire_ns
from hil.node import Exchange, NodeError, StallError


#: Interfaces that deliver every frame back to its sender (own echoes are filtered by ID, or by mark).
ECHOING_INTERFACES = frozenset({"udp_multicast", "hil_udp_multicast"})
#: hil's emulated buses: they carry the sender's mark (``channel``), so frames from outside the run are known.
MARKING_INTERFACES = frozenset({"hil_virtual", "hil_udp_multicast"})
MARK = "hil:"
#: The channels of the frames a medium makes itself (error frames, a babbler's): the run's, in simulated time.
BUS_CHANNELS = frozenset({BUS, BABBLER})
#: The candump logs count hil time from this Unix time (2000-01-01 00:00:00 UTC): candump's timestamps are
#: Unix times, and can-utils' log2asc mistakes every line of a log's first second (t < 1 s) for its start.
LOG_EPOCH = 946_684_800

#: Counters of the bus itself (the node's own, such as decode errors, are the node's); not ``echoes``, which
#: depend on the layout (udp_multicast echoes, the virtual bus does not), so that recordings stay identical.
BUS_COUNTERS = ("bad_packets", "outside", "restamped", "fd_frames", "fd_dropped", "error_frames")
#: Counters of an emulated bus with a bitrate (:mod:`.medium`): bus errors, state changes, frames dropped at
#: bus-off, the longest arbitration queue, and the node's error counters at the last step.
MEDIUM_COUNTERS = ("bus_errors", "error_passive", "bus_off", "recovered", "bus_off_dropped", "queued_max",
                   "tec", "rec")
#: How many error-state changes a port reports as warnings (the counters have them all).
STATE_NOTES = 10
#: The kinds of outside traffic a port warns about once each (at close, with the number of IDs; every ID has
#: its own line in the node's log): the text after the device, ``{ids}`` the IDs, ``{node}`` the port's node.
NOTES = {
    "kept_out": "frames with {ids} come from a sender outside the run -- kept out of the virtual-time exchange "
                "(they have no place in simulated time; run in real time to talk to an outside peer)",
    "two_senders": "{ids} sent by node {node!r} and by a sender outside the run (two senders of one ID)",
    "restamped": "timestamps of {ids} do not advance (python-can leaves them at 0 unless the sender sets them) "
                 "-- using the arrival time instead",
}
#: How many IDs a summary names.
NAMED_IDS = 5
#: Real time: the most datagrams one ``receive`` reads (about 2.5 ms of a saturated 1 Mbit/s bus per 1 ms step
#: would be ~20; a flood beyond this is read over the next steps).
DRAIN_MAX = 1000
_unnamed = itertools.count(1)
#: Flags of a carried frame (``CanPort.carried``): extended ID, remote, error frame, FD, BRS, ESI.
_EXT, _RTR, _ERR, _FD, _BRS, _ESI = 1, 2, 4, 8, 16, 32
_encode_carried = msgspec.json.Encoder().encode
_decode_carried = msgspec.json.Decoder(list[tuple[int, int, int, int, str]]).decode


def open_bus(config: Mapping[str, Any]) -> can.BusABC:
    """``can.Bus(interface=...)`` for a device's settings; raises :class:`NodeError` when the hardware is missing.

    hil's own emulated buses are python-can interfaces too (``hil_virtual``, ``hil_udp_multicast``, through
    python-can's ``can.interface`` entry points), so every bus opens the same way."""
    interface = config.get("interface")
    if not interface:
        raise NodeError(f"CAN device configuration has no interface: {dict(config)!r}")
    channel = config.get("channel")
    kwargs = dict(config.get("options") or {})
    if config.get("fd"):
        kwargs.setdefault("fd", True)
    if config.get("bitrate") is not None:
        kwargs["bitrate"] = int(config["bitrate"])
    try:
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except (can.CanError, NotImplementedError, OSError, ValueError, ImportError) as exc:
        raise NodeError(f"cannot open CAN interface {interface!r} channel {channel!r}: {exc}") from exc


class CanPort(Exchange):
    """One node's access to one CAN device: ``send``, ``receive``, ``close``; the device's Exchange.

    ``stats`` counts ``sent``, ``received`` (frames handed to the node), ``send_errors`` and the bus
    counters (:data:`BUS_COUNTERS`): ``echoes`` (own frames dropped), ``bad_packets`` (datagrams that are
    not CAN frames), ``outside`` (frames from a sender outside the run), ``restamped`` (frames given their
    arrival time), ``fd_frames`` and ``error_frames`` received, ``fd_dropped`` (FD frames a classic
    emulated bus dropped). ``warn(text)`` reports what a user must know (the node's log); ``now()`` is the
    node's time in ns (a restamped frame's arrival time).
    """

    def __init__(
        self,
        device: str,
        config: Mapping[str, Any],
        *,
        clock: str = "virtual",
        log_path: str | None = None,
        owner: str = "",
        warn: Callable[[str, str], None] | None = None,  # (text, level): a node's log
        now: Callable[[], int] | None = None,
        counters_path: str | None = None,
        seed: int = 0,
        log_formats: tuple[str, ...] = ("log",),
    ):
        super().__init__(device)
        self.config = dict(config)
        self.interface = str(self.config.get("interface"))
        self.owner = owner
        self.realtime = clock == "realtime"
        self.echoes = self.interface in ECHOING_INTERFACES
        self.marked = self.interface in MARKING_INTERFACES
        #: The prefix of every mark of this run: ``hil:<run token>:`` (the device's ``mark``; ``hil:`` without one)
        self.run_mark = str(self.config.get("mark") or MARK)
        self.mark = self.run_mark + (owner or f"{os.getpid()}.{next(_unnamed)}")
        self.bus: can.BusABC | None = None  # opened by open() (the framework calls it after setup)
        self._log_path = log_path
        self._counters_path = counters_path
        self._warn = warn
        self._now = now
        self.warnings: list[str] = []
        self._warned = 0  # warnings handed to warn()
        self.raw_received = 0  # frames taken from the bus, own echoes included
        self._recv_nowait = self._bus_recv_nowait
        self.stats: dict[str, int] = {"sent": 0, "received": 0, "send_errors": 0, "echoes": 0,
                                      **dict.fromkeys(BUS_COUNTERS, 0)}
        self._own_ids: set[int] = set()  # arbitration id | (extended << 29)
        self._stamps: dict[int, float] = {}  # key -> last timestamp of an unmarked frame
        self._restamp: set[int] = set()  # keys whose stamps did not advance: arrival time from then on
        self._outside_ids: set[int] = set()
        self._notes: list[str] = []  # per-ID lines for the node's log only (the recording)
        self._noted: dict[str, list[int]] = {}  # kind -> the IDs noted, for one summary line each at close
        self._rx_times: dict[int, float] = {}  # id(frame) -> its kernel receive time (real time, outside frames)
        self._rx_offset: float | None = None  # kernel time - node time, fixed at the first restamped batch
        self._batch: list[can.Message] = []
        self._early: list[can.Message] = []  # read from the bus, stamped at or after the step being synced
        self._synced = False
        self.carrying = False  # (virtual time across processes) the framework carries the frames
        self._mirrored = False  # carrying, and the group no longer brings the run's own frames back
        self._out: list[tuple[int, int, int, int, str]] = []  # carried: sent since the engine last took them
        self._delivered: list[can.Message] = []  # carried: the others' frames, in the order they came
        self._carried_fd_dropped = 0
        self._writers: list[can.io.generic.MessageWriter] = []
        self._log_formats = tuple(log_formats)
        self._seed = seed
        medium = self.config.get("medium")
        #: The emulated bus as this node sees it (virtual time, a bitrate given); None otherwise.
        self.medium: Medium | None = None
        if medium and not self.realtime:
            faults = [dict(f, node=self.run_mark + f["node"][len(MARK):]) if f.get("node") else f
                      for f in medium.get("faults", ())]  # (a fault names the node: "hil:<node>")
            self.medium = Medium(self.mark, bitrate=medium["bitrate"], data_bitrate=medium.get("data_bitrate"),
                                 faults=faults, seed=seed, device=device)
            self.stats.update(dict.fromkeys(MEDIUM_COUNTERS, 0))
        #: Nominal and data bit rates for the bus load (from the device's ``bitrate``), if known.
        self.bitrate = int((medium or {}).get("bitrate") or self.config.get("bitrate") or 0) or None
        self.data_bitrate = (medium or {}).get("data_bitrate") or (self.config.get("options") or {}).get("data_bitrate")
        self._seen_ns = 0  # real time / real bus: wire time of the frames this port saw
        #: Error-state changes (t_ns, state, TEC, REC; -1 when unknown), from the medium or from a real adapter's
        #: error frames; the node takes them (``can.bridge`` publishes them on ``bus_state``).
        self.state_changes: list[tuple[int, str, int, int]] = []
        self._confirming: list[tuple[int, can.Message]] | None = None  # see confirmations()
        self._last_state = "error_active"
        self._state_notes = 0

    def open(self) -> "CanPort":
        """Open the bus (and the candump log); :class:`NodeError` when the hardware is missing."""
        self.bus = open_bus(self.config)
        nowait = getattr(self.bus, "recv_nowait", None)
        self._recv_nowait = nowait if nowait is not None else self._bus_recv_nowait
        if self.carrying:
            self._mirror_only()
        if self.realtime and hasattr(self.bus, "kernel_times"):
            self.bus.kernel_times = True  # (hil_udp_multicast) a restamped frame gets its kernel receive time
        if self._log_path is not None:
            self._writers = open_logs(self._log_path, self._log_formats, self.device)
        return self

    # -- virtual time across processes: the framework carries the frames -------------------------
    def carry(self) -> bool:
        """hil's ``udp_multicast`` bus in virtual time: yes (see the module docstring). Every handle of a
        device answers the same, whichever process it is in."""
        if self.realtime or self.interface != "hil_udp_multicast":
            return False
        self.carrying = True
        if self.bus is not None:
            self._mirror_only()
        return True

    def _mirror_only(self) -> None:
        mirror_only = getattr(self.bus, "mirror_only", None)
        if mirror_only is not None:  # (else the run's frames read back are dropped by their mark)
            self._mirrored = bool(mirror_only())

    def carried(self) -> bytes | None:
        """The frames sent since the last call, as JSON: [[t ns, arbitration ID, flags, DLC, data in hex], ...]."""
        if not self._out:
            return None
        out, self._out = self._out, []
        return _encode_carried(out)

    def deliver(self, sender: str, data: bytes, count: int) -> None:
        """Frames node ``sender`` sent (its ``carried`` items), as the bus would have delivered them: marked
        with the sender, stamped with its simulated time; an FD frame on a classic bus dropped and counted.
        JSON that is not such a list (``msgspec.DecodeError``) or holds other than ``count`` frames raises
        ``ValueError`` and delivers nothing."""
        channel, classic = self.run_mark + sender, self.bus is not None and self.bus.protocol is can.CanProtocol.CAN_20
        new, frames = [], _decode_carried(data)
        if len(frames) != count:
            raise ValueError(f"{len(frames)} frames where {sender!r} counts {count}")
        for t_ns, arbitration_id, flags, dlc, hexdata in frames:
            if classic and flags & _FD:
                self._carried_fd_dropped += 1
                continue
            new.append(can.Message(timestamp=t_ns / 1e9, arbitration_id=arbitration_id, is_extended_id=bool(flags & _EXT),
                                   is_remote_frame=bool(flags & _RTR), is_error_frame=bool(flags & _ERR), channel=channel,
                                   dlc=dlc, data=bytes.fromhex(hexdata), is_fd=bool(flags & _FD),
                                   bitrate_switch=bool(flags & _BRS), error_state_indicator=bool(flags & _ESI)))
        self._delivered.extend(new)

    def _sync_carried(self, needed: int, limit: float | None, batch: list[can.Message]) -> None:
        """``sync`` of a carried port: the frames are all here by now (each came with the acknowledgement that
        counts it); what the group still brings is from outside the run."""
        run_mark, mirrored = self.run_mark, self._mirrored
        for msg in self._arrived():
            channel = msg.channel
            if mirrored or type(channel) is not str or not channel.startswith(run_mark):
                self._outside(msg, kept_out=True)  # (mirrored: the run's own never come back; this one was replayed)
            # (else a frame of the run read back -- mirror_only unavailable -- came in its acknowledgement too)
        delivered, later = self._delivered, []
        for msg in delivered:
            if self.raw_received < needed and (limit is None or msg.timestamp < limit):
                self.raw_received += 1
                batch.append(msg)
            else:
                later.append(msg)
        self._delivered = later
        if self.raw_received < needed:  # the transport waited for the acknowledgements that carry them
            raise StallError(f"{needed - self.raw_received} CAN frames on device {self.device!r} counted by the "
                             f"other nodes' acknowledgements were not in them (have {self.raw_received} of {needed})")

    # -- virtual time ------------------------------------------------------------------------------
    def sync(self, others_sent: int, timeout_s: float, t_ns: int | None = None) -> None:
        """Hold exactly the frames sent by others before this step (blocking, bounded by ``timeout_s``).

        ``t_ns`` (the step about to run; optional, beyond the :class:`Exchange` contract) makes the split
        robust to arrival order: a frame stamped at or after ``t_ns`` was sent at this step or later, so it
        is held back for a later step instead of being counted now. Across processes ``udp_multicast`` can
        deliver frames of two senders out of order (each one's frames go through the CPU it ran on); a
        count alone then takes a current-step frame in place of a late earlier one.
        """
        carrying = self.carrying
        needed = others_sent + (self.sent if self.echoes and not carrying else 0)
        kept = self._batch if self._synced else []  # sync twice without receive: keep what was taken
        medium = self.medium if t_ns is not None else None
        batch = [] if medium is not None else kept
        limit = None if t_ns is None else t_ns / 1e9
        if carrying:
            self._sync_carried(needed, limit, batch)
        elif self._early:
            early, self._early = self._early, []
            for msg in early:
                if self.raw_received < needed and (limit is None or msg.timestamp < limit):
                    self._take(msg, batch)
                else:
                    self._early.append(msg)
        recv, nowait = self.bus.recv, self._recv_nowait
        echoes, own_ids, marked, mark, run_mark = self.echoes, self._own_ids, self.marked, self.mark, self.run_mark
        deadline: float | None = None
        while not carrying and self.raw_received < needed:
            try:
                msg = nowait()
                if msg is None:
                    now = time.monotonic()
                    if deadline is None:
                        deadline = now + timeout_s
                    elif now >= deadline:
                        raise StallError(
                            f"waiting for {needed - self.raw_received} more CAN frames on device {self.device!r}"
                            f" (have {self.raw_received} of {needed}"
                            + (", own echoes included" if self.echoes else "")
                            + (f", {len(self._early)} later ones held back" if self._early else "")
                            + (f", {self._fd_dropped()} CAN FD frames dropped: the device is not fd"
                               if self._fd_dropped() else "")
                            + ")"
                        )
                    msg = recv(min(deadline - now, 0.25))
                    if msg is None:
                        continue
            except can.CanOperationError:
                self.stats["bad_packets"] += 1
                continue
            if marked:  # (the per-frame hot path: _take, inlined)
                channel = msg.channel
                if channel == mark:
                    self.raw_received += 1
                    self.stats["echoes"] += 1
                    continue
                if type(channel) is not str or not channel.startswith(run_mark):
                    self._outside(msg, kept_out=True)  # not part of the exchange: it has no place in simulated time
                    continue
            if limit is not None and msg.timestamp >= limit:
                self._early.append(msg)
                continue
            self.raw_received += 1
            if not marked and echoes and (msg.arbitration_id | (msg.is_extended_id << 29)) in own_ids:
                self.stats["echoes"] += 1
            else:
                batch.append(msg)
        if medium is not None:
            add = medium.add
            for msg in batch:
                add(msg, msg.channel, round(msg.timestamp * 1e9))
            batch = kept + medium.advance(t_ns)  # in wire order, stamped when they left the wire
            if medium.changes:
                self._state_warnings(medium.changes)
                self.state_changes.extend(medium.changes)
                medium.changes.clear()
        else:
            batch.sort(key=_arbitration_id)  # stable: one sender per ID keeps each ID's own order
        self._batch = batch
        self._synced = True

    def _take(self, msg: can.Message, batch: list[can.Message]) -> None:
        """A frame read from the bus (real time, or held back early): count it, drop own echoes."""
        if self.marked:
            channel = msg.channel
            if channel == self.mark:
                self.raw_received += 1
                self.stats["echoes"] += 1
                return
            if type(channel) is not str or not channel.startswith(self.run_mark):
                self._outside(msg, kept_out=not self.realtime)
                if self.realtime:
                    rx = getattr(self.bus, "rx_time", None)
                    if rx is not None:
                        self._rx_times[id(msg)] = rx
                    batch.append(msg)
                return
        self.raw_received += 1
        if self.echoes and (msg.arbitration_id | (msg.is_extended_id << 29)) in self._own_ids:
            self.stats["echoes"] += 1
        else:
            batch.append(msg)

    def _outside(self, msg: can.Message, *, kept_out: bool) -> None:
        """A frame from outside the run: counted; a warning once per ID when it is kept out (virtual time)
        or when this node sends that ID too (two senders of one ID, which a CAN bus forbids)."""
        self.stats["outside"] += 1
        key = msg.arbitration_id | (msg.is_extended_id << 29)
        if key in self._outside_ids:
            return
        if kept_out:
            self._outside_ids.add(key)
            self._note("kept_out", msg.arbitration_id,
                       f"CAN device {self.device!r}: frames with ID 0x{msg.arbitration_id:X} come from a sender outside "
                       "the run -- kept out of the virtual-time exchange")
        elif key in self._own_ids:
            self._outside_ids.add(key)
            self._note("two_senders", msg.arbitration_id,
                       f"CAN device {self.device!r}: ID 0x{msg.arbitration_id:X} is sent by node {self.owner or '?'!r} "
                       "and by a sender outside the run (two senders of one ID)")

    def _state_warnings(self, changes: list[tuple[int, str, int, int]]) -> None:
        """Error-passive and bus-off (and the way back from bus-off) are worth a line in the run's output:
        the first few of them; the counters keep the rest."""
        for t_ns, state, tec, rec in changes:
            if state == "error_active" and self._last_state != "bus_off":
                self._last_state = state
                continue
            self._last_state = state
            self._state_notes += 1
            if self._state_notes <= STATE_NOTES:
                what = {"bus_off": "went bus-off", "error_passive": "became error-passive"}.get(state, "recovered from bus-off")
                counters = f" (TEC {tec}, REC {rec})" if tec >= 0 else ""
                self.warning(f"CAN device {self.device!r}: node {self.owner or '?'!r} {what} at t={t_ns / 1e9:.6f} s"
                             + counters + (
                                 "; further state changes are only counted" if self._state_notes == STATE_NOTES else ""))

    def _adapter_state(self, msg: can.Message) -> None:
        """A SocketCAN-style error frame that reports a state change: into ``state_changes`` (and a warning)."""
        reported = reported_state(msg)
        if reported is None or reported[0] == self._last_state:
            return
        state, tec, rec = reported
        change = (round(msg.timestamp * 1e9), state, -1 if tec is None else tec, -1 if rec is None else rec)
        self._state_warnings([change])
        self.state_changes.append(change)

    def _note(self, kind: str, arbitration_id: int, detail: str) -> None:
        """An ID of a kind of outside traffic (:data:`NOTES`): its line goes to the node's log, the kind gets one
        warning at close, with the count (a bus full of foreign IDs must not flood the console and report)."""
        self._noted.setdefault(kind, []).append(arbitration_id)
        self._notes.append(detail)

    def _summaries(self) -> list[str]:
        """One warning per kind of outside traffic noted: how many IDs, the first few by name."""
        out = []
        for kind, ids in self._noted.items():
            named = ", ".join(f"0x{i:X}" for i in ids[:NAMED_IDS]) + (", ..." if len(ids) > NAMED_IDS else "")
            what = f"ID {named}" if len(ids) == 1 else f"{len(ids)} IDs ({named})"
            out.append(f"CAN device {self.device!r}: " + NOTES[kind].format(ids=what, node=self.owner or "?")
                       + (f"; each ID is in the log of node {self.owner!r}" if len(ids) > 1 and self.owner else ""))
        return out

    def warning(self, text: str) -> None:
        """Report ``text`` (once per cause; the callers see to that): the counters file, and the node's log
        at the next ``receive`` -- within the node's step, where a node may publish (``sync`` runs before it)."""
        self.warnings.append(text)

    def _fd_dropped(self) -> int:
        return getattr(self.bus, "fd_dropped", 0) + self._carried_fd_dropped

    def bus_stats(self) -> dict[str, int]:
        """The bus counters (:data:`BUS_COUNTERS`, and :data:`MEDIUM_COUNTERS` on a medium), for a node's
        ``stats`` record."""
        stats = self.stats
        stats["fd_dropped"] = self._fd_dropped()
        medium = self.medium
        if medium is None:
            return {k: stats[k] for k in BUS_COUNTERS}
        stats.update(medium.stats)
        me = medium.counters()
        stats["tec"], stats["rec"] = me.tec, me.rec
        return {k: stats[k] for k in BUS_COUNTERS + MEDIUM_COUNTERS}

    def busy_ns(self, t_ns: int) -> int | None:
        """How long the bus was busy before ``t_ns`` (the medium's wire), or the wire time of the frames this
        port saw (real time, a real bus with a known ``bitrate``); None without a bitrate."""
        if self.medium is not None:
            return self.medium.busy_ns(t_ns)
        return self._seen_ns if self.bitrate is not None else None

    # -- node side ---------------------------------------------------------------------------------
    def receive(self) -> list[can.Message]:
        """This step's frames (virtual time: the batch ``sync`` took; real time: whatever has arrived)."""
        if self._synced:
            batch, self._batch, self._synced = self._batch, [], False
        else:
            batch = self._drain()
        stats = self.stats
        stats["received"] += len(batch)
        logged = [] if self._writers else None
        arrival = None
        count_wire = self.medium is None and self.bitrate is not None
        for msg in batch:
            if msg.is_fd:
                stats["fd_frames"] += 1
            if msg.is_error_frame:
                stats["error_frames"] += 1
                if self.medium is None:  # a real adapter's (or an outside) report of its controller's state
                    self._adapter_state(msg)
            elif count_wire:
                self._seen_ns += wire_ns(message_bits(msg), self.bitrate, self.data_bitrate)
            channel = msg.channel
            if self.marked and type(channel) is str and (channel.startswith(self.run_mark) or channel in BUS_CHANNELS):
                at = msg.timestamp  # a frame of the run (or of its medium): stamped with the simulated time it was sent at
            else:  # from outside the run or a real adapter: logged at its arrival, as candump does
                self._check_stamp(msg)
                if arrival is None:
                    arrival = self._now() / 1e9 if self._now is not None else msg.timestamp
                at = arrival
            if logged is not None:
                logged.append((at, msg))
        if logged:
            for _, msg in logged:
                msg.channel = self.device
                msg.is_rx = True
            logged.sort(key=_first)  # the log goes in time order (a batch without a medium is in ID order)
            for at, msg in logged:
                self._log(msg, at)
        self._rx_times.clear()
        if self._warned < len(self.warnings) or self._notes:
            if self._warn is not None:
                for text in self.warnings[self._warned:]:
                    self._warn(text, "warning")
                for text in self._notes:  # per-ID details: the recording's, not the report's (one line per kind there)
                    self._warn(text, "debug")
            self._warned = len(self.warnings)
            self._notes = []
        return batch

    def _log(self, msg: can.Message, at_s: float) -> None:
        """One entry in each log, at ``LOG_EPOCH + at_s`` (the frame itself keeps its timestamp)."""
        stamp, msg.timestamp = msg.timestamp, LOG_EPOCH + at_s
        try:
            for writer in self._writers:
                writer.on_message_received(msg)
        finally:
            msg.timestamp = stamp

    def _check_stamp(self, msg: can.Message) -> None:
        """An unmarked frame's timestamp must advance per ID; if it does not, that ID gets arrival times."""
        key = msg.arbitration_id | (msg.is_extended_id << 29)
        if key not in self._restamp:
            last = self._stamps.get(key)
            self._stamps[key] = msg.timestamp
            if last is None or msg.timestamp > last:
                return
            self._restamp.add(key)
            self._note("restamped", msg.arbitration_id,
                       f"CAN device {self.device!r}: timestamps of ID 0x{msg.arbitration_id:X} do not advance "
                       f"({last:g} s, then {msg.timestamp:g} s) -- using the arrival time instead")
        rx = self._rx_times.get(id(msg))
        if rx is not None and self._now is not None:  # the kernel's receive time, on the node's clock
            if self._rx_offset is None:  # fixed once: the newest frame of the first such batch is "now"
                self._rx_offset = max(self._rx_times.values()) - self._now() / 1e9
            msg.timestamp = rx - self._rx_offset
        elif self._now is not None:
            msg.timestamp = self._now() / 1e9
        self.stats["restamped"] += 1

    def send(self, msg: can.Message, t_ns: int) -> bool:
        """Send ``msg`` stamped with simulated time ``t_ns`` (seconds in ``msg.timestamp``); False if it failed.

        A failed send (adapter buffer full, bus off) is counted in ``stats["send_errors"]``, not raised:
        the frame did not reach the bus, so it is not counted as sent either.
        """
        medium = self.medium
        if medium is not None and medium.bus_off(t_ns):  # a controller that is bus-off sends nothing
            self.stats["send_errors"] += 1
            return False
        msg.timestamp = t_ns / 1e9
        msg.is_rx = False
        msg.channel = self.mark  # on the wire: who sent it (see the module docstring)
        try:
            self.bus.send(msg)
        except can.CanError:
            self.stats["send_errors"] += 1
            return False
        finally:
            msg.channel = self.device
        self.sent += 1
        self.stats["sent"] += 1
        if self.carrying:
            self._out.append((t_ns, msg.arbitration_id, msg.is_extended_id | msg.is_remote_frame << 1
                              | msg.is_error_frame << 2 | msg.is_fd << 3 | msg.bitrate_switch << 4
                              | msg.error_state_indicator << 5, msg.dlc, bytes(msg.data).hex()))
        self._own_ids.add(msg.arbitration_id | (msg.is_extended_id << 29))
        if self._confirming is not None and medium is None:
            self._confirming.append((t_ns, msg))
        if medium is not None:  # its bits are taken now; an FD frame is copied (its ESI may change its bits later)
            medium.add(msg if not msg.is_fd else can.Message(
                arbitration_id=msg.arbitration_id, is_extended_id=msg.is_extended_id, channel=self.mark,
                dlc=msg.dlc, data=bytes(msg.data), is_fd=True, bitrate_switch=msg.bitrate_switch, check=False),
                self.mark, t_ns)
        elif self.bitrate is not None:
            self._seen_ns += wire_ns(message_bits(msg), self.bitrate, self.data_bitrate)
        if self._writers:
            self._log(msg, msg.timestamp)
        return True

    def confirmations(self, t_ns: int) -> list[tuple[int, can.Message]]:
        """The node's own frames that have been transmitted by ``t_ns``, once each, as ``(t_ns, frame)`` (the
        first call turns the tracking on). On an emulated bus with a bitrate: when the medium put the frame's
        last bit on the wire without an error; otherwise (an ideal bus, a real adapter): a frame the bus
        accepted before ``t_ns``, which an ideal bus delivers by then."""
        if self._confirming is None:
            self._confirming = []
            if self.medium is not None:
                self.medium.confirms = True
        pending = self.medium.done if self.medium is not None else self._confirming
        out = [(t, m) for t, m in pending if t <= t_ns and (self.medium is not None or t < t_ns)]
        if out:
            pending[:] = [e for e in pending if e[0] > t_ns or (self.medium is None and e[0] == t_ns)]
        return out

    def close(self) -> None:
        """Shut the bus, flush the log, write the counters file; never raises."""
        counters = None
        if self._counters_path is not None and self.bus is not None:
            self.bus_stats()
            counters = dict(self.stats)
            if self.medium is not None:
                for name in self.medium.unknown_fault_nodes():
                    self.warning(f"CAN device {self.device!r}: a fault names node {name!r}, which sent nothing "
                                 "on this bus (a typo?)")
        bus, self.bus = self.bus, None
        if bus is not None:
            try:
                bus.shutdown()
            except Exception:  # pragma: no cover - best effort at stop
                pass
        writers, self._writers = self._writers, []
        for writer in writers:
            try:
                writer.stop()
            except Exception:  # pragma: no cover
                pass
        if counters is not None:
            path, self._counters_path = self._counters_path, None
            write_counters(path, counters, self.warnings + self._summaries())

    def _bus_recv_nowait(self) -> can.Message | None:
        return self.bus.recv(0.0)

    def _arrived(self) -> Iterator[can.Message]:
        """What the bus holds now, without waiting; a packet that does not decode is counted and skipped."""
        nowait = self._recv_nowait
        while True:
            try:
                msg = nowait()
            except can.CanOperationError:
                self.stats["bad_packets"] += 1
                continue
            if msg is None:
                return
            yield msg

    def _drain(self) -> list[can.Message]:
        """Real time: what has arrived, at most :data:`DRAIN_MAX` datagrams a step (a sender that floods the
        bus faster than they are read must not keep the node from ever finishing its step; the rest waits)."""
        out: list[can.Message] = []
        early, self._early = self._early, []
        for msg in early:
            self._take(msg, out)
        for n, msg in enumerate(self._arrived(), 1):
            self._take(msg, out)
            if n >= DRAIN_MAX:
                break
        return out


def _arbitration_id(msg: can.Message) -> int:
    return msg.arbitration_id


def _first(item: tuple) -> float:
    return item[0]


def log_path(node: Any, device: str) -> str | None:
    """Where a node's candump log of ``device`` goes: ``can/<device>.<node>.log`` in the run folder.

    One file per node and device: several nodes share a device (the bridge and the emulated ECU), and in
    the ``procs`` layout they live in different processes, so one shared file per device cannot work.
    Each file has the node's sent (``T``) and received (``R``) frames at :data:`LOG_EPOCH` + hil time: a
    frame sent by a node of the run at the simulated time it was sent, any other at its arrival.
    """
    return node.ctx.output_path("can", f"{device}.{node.name}.log")
