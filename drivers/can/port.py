"""A CAN device as a node sees it: a python-can bus, deterministic in virtual time, with a candump log.

:class:`CanPort` is the handle a node gets from ``self.device(name, "can")`` (see :mod:`.device`); the
framework opens it (``can.Bus(interface=...)`` with the device's resolved settings)::

    {"interface": "hil_virtual" | "hil_udp_multicast" | "socketcan" | "pcan" | ...,
     "channel": "...", "bitrate": 500000 | None, "fd": False, "options": {...}}

and is the node's exchange for that device, on :class:`hil.exchange.DeviceHandle`: the base counts what the
port sends, takes in ``sync`` exactly the frames the others sent before the step (frames stamped at or after
it wait for a later step), drops the port's own echoes and carries frames across processes; ``receive``
returns that batch. This class is the CAN policy: how a frame says who sent it and when (``udp_multicast``
delivers every frame to its sender too: a frame with this port's mark, or on an unmarked bus an ID this port
sent, is an echo), the batch's order (stably sorted by arbitration ID, which makes it identical whatever the
process layout; on a medium, wire order), outside peers, error states and logs. In real time ``sync`` is not
called and ``receive`` reads, without blocking, whatever has arrived.

Emulated devices open hil's python-can interfaces: ``hil_virtual`` in one process
(:class:`hil.drivers.can.virtual.VirtualBus`) and ``hil_udp_multicast`` across processes
(:class:`hil.drivers.can.udp.UdpMulticastBus`: loopback only and keeping the sender's simulated timestamps). A lost
datagram on the group (a port that does not carry) is a stall (:class:`hil.node.StallError`), never a silent
divergence.

Across processes in virtual time the framework carries the frames itself (``carry``, the base's): a port
hands what it sent to the engine (``carried``), which puts it in the node's acknowledgement of the step --
the message the others wait for anyway -- and hands every other user of the device the frames in it
(``deliver``); ``sync`` then has them all by the time the counts say so, and never waits on a socket.
The frames still go onto the ``udp_multicast`` group (``UdpMulticastBus.mirror_only``: from a source
address the run's own sockets block), so an outside listener hears the run as before, and what the port
still reads from the group comes from outside the run (counted and kept out, as below). Real time stays
on the group.

An emulated bus with a ``bitrate`` (the device's ``medium`` settings) is a medium in virtual time
(:class:`hil.drivers.can.medium.Medium`, one replica in every port): ``sync`` feeds it the frames the
others sent before the step and hands the node what left the wire by then, in wire order and stamped
with the end of each frame, error frames and the node's state changes included (``state_changes``);
``send`` refuses a frame while the node is bus-off. Without a bitrate a batch is sorted by arbitration ID.
``send_discarding`` sends a frame its controller drops if it loses arbitration (FMI-LS-BUS's
``DISCARD_AND_NOTIFY``): every replica must drop it alike, so the frame says so itself -- its mark ends in
:data:`DISCARD_TAG` on the wire, a flag when carried -- and ``losses`` lists the node's own frames dropped.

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
from collections.abc import Callable, Mapping
from typing import Any

import can

from hil.devices import write_counters
from hil.drivers.can.errors import reported_state
from hil.drivers.can.frame import Frame, as_frame, as_message, frame_of
from hil.drivers.can.logs import log_at, open_logs
from hil.drivers.can.medium import BABBLER, BUS, Medium
from hil.drivers.can.outside import OutsideTraffic, frame_key
from hil.drivers.can.virtual import VirtualBus
from hil.drivers.can.wire import message_bits, wire_ns
from hil.exchange import ECHO, OUTSIDE, DeviceHandle
from hil.node import NodeError


#: Interfaces that deliver every frame back to its sender (own echoes are filtered by ID, or by mark).
ECHOING_INTERFACES = frozenset({"udp_multicast", "hil_udp_multicast"})
#: hil's emulated buses: they carry the sender's mark (``channel``), so frames from outside the run are known.
MARKING_INTERFACES = frozenset({"hil_virtual", "hil_udp_multicast"})
MARK = "hil:"
#: The end of the mark of a frame its sender drops if it loses arbitration (``send_discarding``; no node name
#: has a ``!``): each port's medium reads it and takes it off the mark.
DISCARD_TAG = "!discard"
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
_unnamed = itertools.count(1)
#: Flags of a carried frame (``CanPort._pack``): extended ID, remote, error frame, FD, BRS, ESI, discard on loss.
_EXT, _RTR, _ERR, _FD, _BRS, _ESI, _DISCARD = 1, 2, 4, 8, 16, 32, 64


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



class CanPort(DeviceHandle):
    """One node's access to one CAN device: ``send``, ``receive``, ``close``, on :class:`hil.exchange.DeviceHandle`
    (which makes it deterministic); this class is the CAN policy: marks, the medium, outside peers, error
    states and logs.

    ``stats`` counts ``sent``, ``received`` (frames handed to the node), ``send_errors`` and the bus
    counters (:data:`BUS_COUNTERS`): ``echoes`` (own frames dropped), ``bad_packets`` (datagrams that are
    not CAN frames), ``outside`` (frames from a sender outside the run), ``restamped`` (frames given their
    arrival time), ``fd_frames`` and ``error_frames`` received, ``fd_dropped`` (FD frames a classic
    emulated bus dropped). ``warn(text, level)`` reports what a user must know (the node's log); ``now()`` is
    the node's time in ns (a restamped frame's arrival time).
    """

    noun = "CAN frames"
    Packed = tuple[int, int, int, str]  # arbitration ID, flags, DLC, data in hex

    def __init__(self, device: str, config: Mapping[str, Any], *, clock: str = "virtual", log_path: str | None = None,
                 owner: str = "", warn: Callable[[str, str], None] | None = None, now: Callable[[], int] | None = None,
                 counters_path: str | None = None, seed: int = 0, log_formats: tuple[str, ...] = ("log",)):
        super().__init__(device, owner=owner, virtual=clock != "realtime")
        self.config = dict(config)
        self.interface = str(self.config.get("interface"))
        self.realtime = clock == "realtime"
        self.echoes = self.interface in ECHOING_INTERFACES
        self.marked = self.interface in MARKING_INTERFACES
        self.carries = self.interface == "hil_udp_multicast"  # (the framework carries; the group mirrors)
        #: The prefix of every mark of this run: ``hil:<run token>:`` (the device's ``mark``; ``hil:`` without one)
        self.run_mark = str(self.config.get("mark") or MARK)
        self.mark = self.run_mark + (owner or f"{os.getpid()}.{next(_unnamed)}")
        self._discard_mark = self.mark + DISCARD_TAG
        self._discarding = False  # the frame being sent is dropped if it loses arbitration (send_discarding)
        self.bus: can.BusABC | None = None  # opened by open() (the framework calls it after setup)
        self._log_path, self._log_formats, self._writers = log_path, tuple(log_formats), []
        self._counters_path = counters_path
        self._warn = warn
        self._now = now
        self.warnings: list[str] = []
        self._warned = 0  # warnings handed to warn()
        self._poll = self._poll_frame  # (open: hil's virtual bus's recv_nowait, which gives Frames)
        self._recv_nowait = self._bus_recv_nowait  # (open: the bus's recv_nowait when it has one)
        self._framed = False  # (open) the bus is hil's in-process one, which carries hil's Frames
        self.stats: dict[str, int] = {"sent": 0, "received": 0, "send_errors": 0, "echoes": 0,
                                      **dict.fromkeys(BUS_COUNTERS, 0)}
        self._own_ids: set[int] = set()  # arbitration id | (extended << 29)
        self.outside = OutsideTraffic(device, owner, self.stats, self._own_ids, now)
        self._mirrored = False  # carrying, and the group no longer brings the run's own frames back
        self._classic = False  # (open) the bus is classic CAN: a carried FD frame is dropped
        self._carried_fd_dropped = 0
        self._init_medium(seed)
        self._seen_ns = 0  # real time / real bus: wire time of the frames this port saw
        #: Error-state changes (t_ns, state, TEC, REC; -1 when unknown), from the medium or from a real adapter's
        #: error frames; the node takes them (``can.bridge`` publishes them on ``bus_state``).
        self.state_changes: list[tuple[int, str, int, int]] = []
        self._confirming: list[tuple[int, can.Message]] | None = None  # see confirmations()
        self._last_state = "error_active"
        self._state_notes = 0

    def _init_medium(self, seed: int) -> None:
        medium = self.config.get("medium")
        #: The emulated bus as this node sees it (virtual time, a bitrate given); None otherwise.
        self.medium: Medium | None = None
        if medium and not self.realtime:
            faults = [dict(f, node=self.run_mark + f["node"][len(MARK):]) if f.get("node") else f
                      for f in medium.get("faults", ())]  # (a fault names the node: "hil:<node>")
            self.medium = Medium(self.mark, bitrate=medium["bitrate"], data_bitrate=medium.get("data_bitrate"),
                                 faults=faults, seed=seed, device=self.device)
            self.stats.update(dict.fromkeys(MEDIUM_COUNTERS, 0))
        #: Nominal and data bit rates for the bus load (from the device's ``bitrate``), if known.
        self.bitrate = int((medium or {}).get("bitrate") or self.config.get("bitrate") or 0) or None
        self.data_bitrate = (medium or {}).get("data_bitrate") or (self.config.get("options") or {}).get("data_bitrate")

    def _open(self) -> None:
        """Open the bus (and the candump log); :class:`NodeError` when the hardware is missing."""
        self.bus = open_bus(self.config)
        nowait = getattr(self.bus, "recv_nowait", None)
        self._recv_nowait = nowait if nowait is not None else self._bus_recv_nowait
        self._framed = isinstance(self.bus, VirtualBus)
        self._poll = nowait if self._framed else self._poll_frame
        self._classic = self.bus.protocol is can.CanProtocol.CAN_20
        if self.carrying:
            self._mirror_only()
        if self.realtime and hasattr(self.bus, "kernel_times"):
            self.bus.kernel_times = True  # (hil_udp_multicast) a restamped frame gets its kernel receive time
        if self._log_path is not None:
            self._writers = open_logs(self._log_path, self._log_formats, self.device)

    # -- the exchange: raw send and receive, and what the wire says of a frame -----------------------
    def _transmit(self, msg: Frame | can.Message, t_ns: int) -> bool:
        """``send(msg, t_ns)``: ``msg`` stamped with simulated time ``t_ns`` (seconds in ``msg.timestamp``) and
        this port's mark. A failed send (adapter buffer full, bus off) is counted in ``stats["send_errors"]``,
        not raised: the frame did not reach the bus, so it is not counted as sent either."""
        medium = self.medium
        if medium is not None and medium.can_fail and medium.bus_off(t_ns):  # a controller that is bus-off sends nothing
            self.stats["send_errors"] += 1
            return False
        stamp = msg.timestamp = t_ns / 1e9
        msg.is_rx = False
        discard = self._discarding and medium is not None
        mark = self._discard_mark if discard else self.mark  # on the wire: who sent it (see the module)
        # hil's in-process bus is handed a Frame of it (a node's own as it is), any other bus python-can's message
        out = (msg if type(msg) is Frame else frame_of(msg, stamp, mark, False)) if self._framed else as_message(msg)
        out.channel = mark
        try:
            self.bus.send(out)
        except can.CanError:
            self.stats["send_errors"] += 1
            return False
        finally:
            msg.channel = out.channel = self.device
        self.stats["sent"] += 1
        self._own_ids.add(msg.arbitration_id | (msg.is_extended_id << 29))  # (frame_key, inlined: every frame)
        if self._confirming is not None and medium is None:
            self._confirming.append((t_ns, msg))
        if medium is not None:  # its bits are taken now, of a Frame (an FD one a copy: its ESI is the medium's)
            own = type(out) is Frame and not (out is msg and out.is_fd)
            frame = out if own else frame_of(msg, stamp, self.device, False)
            frame.error_state_indicator = frame.error_state_indicator and not frame.is_fd
            medium.add(frame, self.mark, t_ns, discard)
        elif self.bitrate is not None:
            self._seen_ns += wire_ns(message_bits(msg), self.bitrate, self.data_bitrate)
        if self._writers:
            log_at(self._writers, msg, LOG_EPOCH + stamp)
        return True

    BadPacket = (can.CanOperationError,)  # a datagram that is not a CAN frame

    def _bad(self, exc: Exception) -> None:
        self.stats["bad_packets"] += 1

    def _wait(self, timeout_s: float) -> Frame | None:
        msg = self.bus.recv(timeout_s)
        return None if msg is None else as_frame(msg)

    def _bus_recv_nowait(self) -> can.Message | None:
        return self.bus.recv(0.0)

    def _poll_frame(self) -> Frame | None:  # (a bus other than hil's in-process one)
        msg = self._recv_nowait()
        return None if msg is None else as_frame(msg)

    def _classify(self, msg: Frame) -> int | None:
        """A run's frame is marked with its sender (echo: this port's mark); an unmarked bus echoes by ID (on a
        CAN bus each ID has one sender). An outside frame is kept out in virtual time, delivered in real time."""
        frame = msg  # (always a Frame: a typed local compiled)
        if self.marked:
            channel = frame.channel
            if channel == self.mark or channel == self._discard_mark:
                self.stats["echoes"] += 1
                return ECHO
            if not _of_run(channel, self.run_mark):
                self.outside.frame(frame, kept_out=not self.realtime)
                if not self.realtime:
                    return OUTSIDE  # it has no place in simulated time
                rx = getattr(self.bus, "rx_time", None)
                if rx is not None:
                    self.outside.rx_times[id(frame)] = rx
                return None
        elif self.echoes and frame_key(frame) in self._own_ids:
            self.stats["echoes"] += 1
            return ECHO
        return round(frame.timestamp * 1e9)

    def _order(self, batch: list[Frame], t_ns: int | None) -> list[Frame]:
        """On a medium: what left the wire by ``t_ns``, in wire order; else stably sorted by ID (one sender per
        ID keeps each ID's own order), which makes the batch the same whatever the layout."""
        medium = self.medium
        if medium is None or t_ns is None:
            batch.sort(key=_arbitration_id)
            return batch
        for msg in batch:
            sender = msg.channel
            if sender.endswith(DISCARD_TAG):  # (a frame of the run: its channel is its mark)
                msg.channel = sender = sender[:-len(DISCARD_TAG)]
                medium.add(msg, sender, round(msg.timestamp * 1e9), True)
            else:
                medium.add(msg, sender, round(msg.timestamp * 1e9))
        out = medium.advance(t_ns) if medium.can_fail else medium._advance_plain(t_ns)  # (stamped as they left the wire)
        if medium.changes:
            self._state_warnings(medium.changes)
            self.state_changes.extend(medium.changes)
            medium.changes.clear()
        return out

    def _stall_detail(self) -> str:
        n = self._fd_dropped()
        return f", {n} CAN FD frames dropped: the device is not fd" if n else ""

    # -- virtual time across processes: the framework carries the frames -------------------------------
    def carry(self) -> bool:
        """hil's ``udp_multicast`` bus in virtual time: yes (see the module docstring)."""
        if not super().carry():
            return False
        if self.bus is not None:
            self._mirror_only()
        return True

    def _mirror_only(self) -> None:
        mirror_only = getattr(self.bus, "mirror_only", None)
        if mirror_only is not None:  # (else the run's frames read back are dropped by their mark)
            self._mirrored = bool(mirror_only())

    def _pack(self, msg: can.Message) -> tuple[int, int, int, str]:
        discard = self._discarding and self.medium is not None  # (called by send, right after _transmit)
        return (msg.arbitration_id, msg.is_extended_id | msg.is_remote_frame << 1 | msg.is_error_frame << 2
                | msg.is_fd << 3 | msg.bitrate_switch << 4 | msg.error_state_indicator << 5 | discard << 6, msg.dlc,
                bytes(msg.data).hex())

    def _unpack(self, sender: str, t_ns: int, packed: tuple[int, int, int, str]) -> Frame | None:
        """A carried frame as the bus would have delivered it: marked with its sender, stamped with its simulated
        time; an FD frame on a classic bus dropped and counted."""
        arbitration_id, flags, dlc, hexdata = packed
        if self._classic and flags & _FD:
            self._carried_fd_dropped += 1
            return None
        return Frame(timestamp=t_ns / 1e9, arbitration_id=arbitration_id, is_extended_id=bool(flags & _EXT),
                     is_remote_frame=bool(flags & _RTR), is_error_frame=bool(flags & _ERR),
                     channel=self.run_mark + sender + (DISCARD_TAG if flags & _DISCARD else ""), dlc=dlc,
                     data=bytes.fromhex(hexdata), is_fd=bool(flags & _FD), bitrate_switch=bool(flags & _BRS),
                     error_state_indicator=bool(flags & _ESI))

    def _stray(self, msg: Frame) -> None:
        channel = msg.channel  # (mirrored: the run's own never come back; a run's frame now was replayed)
        if self._mirrored or not _of_run(channel, self.run_mark):
            self.outside.frame(msg, kept_out=True)
        # (else a frame of the run read back -- mirror_only unavailable -- came in its acknowledgement too)

    # -- error states --------------------------------------------------------------------------------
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
    def receive(self) -> list[Frame]:
        """This step's frames (virtual time: the batch ``sync`` took; real time: whatever has arrived), as hil's
        :class:`~hil.drivers.can.frame.Frame` (python-can's field names; ``message()`` gives a ``can.Message``)."""
        batch = super().receive()
        self.stats["received"] += len(batch)
        logged = self._account(batch)
        if logged:
            for _, msg in logged:
                msg.channel = self.device
                msg.is_rx = True
            logged.sort(key=_first)  # the log goes in time order (a batch without a medium is in ID order)
            for at, msg in logged:
                log_at(self._writers, msg, LOG_EPOCH + at)
        self.outside.rx_times.clear()
        if self._warned < len(self.warnings) or self.outside.notes:
            self._report()
        return batch

    def _account(self, batch: list[Frame]) -> list[tuple[float, Frame]] | None:
        """Count a batch's frames (FD, error frames, wire time; an adapter's state report) and stamp outside
        ones: ``(log time, frame)`` for the logs (None without logs)."""
        stats = self.stats
        logged: list[tuple[float, Frame]] | None = [] if self._writers else None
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
            if self.marked and type(channel) is str and (_of_run(channel, self.run_mark) or channel in BUS_CHANNELS):
                at = msg.timestamp  # a frame of the run (or of its medium): stamped with the simulated time it was sent at
            else:  # from outside the run or a real adapter: logged at its arrival, as candump does
                self.outside.stamp(msg)
                if arrival is None:
                    arrival = self._now() / 1e9 if self._now is not None else msg.timestamp
                at = arrival
            if logged is not None:
                logged.append((at, msg))
        return logged

    def _report(self) -> None:
        """Hand new warnings and per-ID notes to the node's log (inside its step, where it may publish)."""
        notes = self.outside.notes
        if self._warn is not None:
            for text in self.warnings[self._warned:]:
                self._warn(text, "warning")
            for text in notes:  # per-ID details: the recording's, not the report's (one line per kind there)
                self._warn(text, "debug")
        self._warned = len(self.warnings)
        notes.clear()

    def send_discarding(self, msg: can.Message, t_ns: int) -> bool:
        """``send``, of a frame the node's controller drops if it loses arbitration to another node's frame (a
        one-shot transmission: FMI-LS-BUS's ``DISCARD_AND_NOTIFY``), on an emulated bus with a bitrate; ``losses``
        then names it. Elsewhere (no medium: an ideal bus, a real adapter) the same as ``send``."""
        self._discarding = True
        try:
            return self.send(msg, t_ns)
        finally:
            self._discarding = False

    def losses(self, t_ns: int) -> list[tuple[int, can.Message]]:
        """The node's frames sent with ``send_discarding`` that lost arbitration by ``t_ns`` and were dropped, once
        each, as ``(t_ns it lost, frame)`` (empty without a medium)."""
        lost = self.medium.lost if self.medium is not None else None
        if not lost:
            return []
        out = [e for e in lost if e[0] <= t_ns]
        if out:
            lost[:] = [e for e in lost if e[0] > t_ns]
        return out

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

    def _close(self) -> None:
        """Shut the bus, flush the log, write the counters file."""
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
            write_counters(path, counters, self.warnings + self.outside.summaries())


def _of_run(channel: Any, run_mark: str) -> bool:
    """Whether a frame's ``channel`` is a mark of this run's (a str that starts with ``run_mark``)."""
    if type(channel) is not str:
        return False
    text = channel  # (a str-typed local compiled: its startswith a C call)
    return text.startswith(run_mark)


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
