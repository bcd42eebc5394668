"""Node type ``can.bridge``: DBC-decoded CAN signals become hil ports, and hil ports become CAN frames.

Received messages (``rx``) give one Scalar output per signal, ``<Message>.<Signal>``, in the DBC unit, one
sample per frame, and ``<Message>.stamp``: the frame's timestamp in seconds (the adapter's receive time on
real hardware; the sender's simulated time from an emulated device), for estimators that differentiate. Transmitted messages (``tx``, or the messages the DBC node ``node`` sends) take one
Scalar input per signal, ``<Message>.<Signal>``; at every step each tx message is encoded and sent once all
its signals have a value (the latest input, else the DBC initial value ``GenSigStartValue``).

Bad frames are counted, never fatal (the ``stats`` attribute, and the ``stats`` output every ``stats_period``): ``unknown_id`` (not in the DBC),
``ignored`` (in the DBC but not in ``rx``), ``wrong_length`` (DLC differs from the DBC), ``decode_error``;
error frames are skipped. The ``stats`` record also carries the bus counters of the device
(:data:`hil.drivers.can.port.BUS_COUNTERS`: undecodable datagrams, frames from outside the run, restamped,
FD and error frames; on an emulated bus with a bitrate :data:`~hil.drivers.can.port.MEDIUM_COUNTERS`: bus
errors, error-passive and bus-off entries, recoveries, TEC and REC) and, when the bit rate is known,
``bus_load``: the fraction of the time since the previous ``stats`` the wire was busy (``bounds`` checks it:
``signal: bridge/stats.fields.bus_load``). Every change of the device's error state is published on ``bus_state``
(``state``: ``error_active``, ``error_passive`` or ``bus_off``; ``tec``, ``rec``; ``t``, when it changed). FD
messages (DBC ``VFrameFormat`` ``StandardCAN_FD``/``ExtendedCAN_FD``) go out as FD frames, with BRS as the
DBC's ``CANFD_BRS`` says. The warnings the device raises go to the ``log`` output.

Frames are encoded and decoded by code generated per DBC message (:mod:`hil.drivers.can.codec`: cantools' bytes
and values, cantools itself where it does not cover a message). Encoding is strict: the bridge checks every value against the signal's DBC range itself (then encodes with
``strict=False``, which is cantools' ``strict=True`` less its 4 us range check) and re-encodes with
``strict=True`` on the rare out-of-range path. A value outside a signal's DBC range is **clamped** to the range and
counted in ``encode_clamped``: the bridge plays an ECU, and an ECU saturates a command rather than go
silent (a dropped command frame would trip the receiver's watchdog). A value that cannot be encoded even
clamped (NaN, a signal without a range that overflows its field) skips that frame and counts
``encode_error``.
"""

from __future__ import annotations

from typing import Any

import cantools

from hil.bus.schemas import Record
from hil.drivers.can import dbc as dbcs
from hil.drivers.can.codec import Codec
from hil.drivers.can.frame import Frame, copy_frame
from hil.drivers.can.port import CanPort
from hil.node import Node, Params, nested_params
from hil.time import Duration
from hil.time.duration import to_ns

_EncodeErrors = (cantools.database.EncodeError, ValueError, OverflowError, TypeError)
_KEY_EXT = 1 << 29


class _Tx:
    __slots__ = ("message", "signals", "codec", "frame")

    def __init__(self, message: Any, signals: list[tuple[str, Any, float | None, float | None, float | None]],
                 brs: bool = False):
        self.message = message
        self.codec = Codec(message)  # (cantools' bytes: hil.drivers.can.codec)
        self.signals = signals  # (name, input port, initial, minimum, maximum)
        #: What every frame of this message is but its payload (a step copies it: cheaper than a new frame).
        self.frame = Frame(arbitration_id=message.frame_id, is_extended_id=bool(message.is_extended_frame),
                           is_fd=bool(message.is_fd), bitrate_switch=bool(message.is_fd) and brs,
                           data=bytes(message.length), check=False)


def bit_rate_switch(message: Any, db: Any) -> bool:
    """A CAN FD message's BRS flag: its DBC attribute ``CANFD_BRS`` (Vector's), else the attribute's default,
    else set (Vector's default for an FD message)."""
    attrs = message.dbc.attributes if message.dbc is not None else {}
    if "CANFD_BRS" in attrs:
        return str(attrs["CANFD_BRS"].value) == "1"
    definition = (db.dbc.attribute_definitions if db.dbc is not None else {}).get("CANFD_BRS")
    return definition is None or str(definition.default_value) != "0"


class _Rx:
    __slots__ = ("message", "length", "ports", "codec", "stamp")

    def __init__(self, message: Any, ports: dict[str, Any], stamp: Any):
        self.message = message
        self.length = message.length
        self.ports = ports
        self.codec = Codec(message)  # (cantools' values, choices not decoded)
        self.stamp = stamp


@nested_params("CanBridge.Params")
class CanBridgeParams(Params):
    #: Device name in the scenario's ``devices:``.
    device: str
    #: DBC file (relative to the scenario folder), or a DBC shipped with hil by name (``motor``).
    dbc: str
    #: Messages received and published; default: every DBC message not in ``tx``.
    rx: list[str] = []
    #: Messages sent from the inputs.
    tx: list[str] = []
    #: The DBC node (BU_) this bridge plays: when ``tx`` is empty, tx = the messages it sends.
    node: str | None = None
    #: How often ``stats`` is published (at the first step at or after each period); 0 = never.
    #: Not at stop: a sample published in ``stop`` is not recorded in every layout.
    stats_period: Duration = "100ms"


class CanBridge(Node):
    """DBC signals of one CAN device <-> hil ports (see the module docstring)."""

    Params = CanBridgeParams

    period = "1ms"
    device_kind = "can"

    STAT_KEYS = (
        "received", "sent", "unknown_id", "wrong_length", "decode_error", "ignored",
        "encode_clamped", "encode_error", "send_errors",
    )

    def setup(self) -> None:
        p = self.params
        self.db = dbcs.load(dbcs.resolve(p.dbc, self.ctx))
        by_name = {m.name: m for m in self.db.messages}

        def check(names: list[str], what: str) -> list[Any]:
            unknown = [n for n in names if n not in by_name]
            if unknown:
                raise ValueError(
                    f"{self.name}: {what} names {', '.join(map(repr, unknown))}, not in {p.dbc} "
                    f"(messages: {', '.join(sorted(by_name))})"
                )
            return [by_name[n] for n in names]

        if p.tx:
            tx = check(p.tx, "tx")
        elif p.node is not None:
            nodes = [n.name for n in self.db.nodes]
            if p.node not in nodes:
                raise ValueError(f"{self.name}: node {p.node!r} is not in {p.dbc} (nodes: {', '.join(nodes)})")
            tx = [m for m in self.db.messages if p.node in m.senders]
        else:
            tx = []
        tx_names = {m.name for m in tx}
        rx = check(p.rx, "rx") if p.rx else [m for m in self.db.messages if m.name not in tx_names]

        self.stats: dict[str, int] = dict.fromkeys(self.STAT_KEYS, 0)
        self._rx: dict[int, _Rx] = {}
        for m in rx:
            ports = {s.name: self.output(f"{m.name}.{s.name}", unit=s.unit or "") for s in m.signals}
            stamp = self.output(f"{m.name}.stamp", unit="s")
            self._rx[m.frame_id | (_KEY_EXT if m.is_extended_frame else 0)] = _Rx(m, ports, stamp)
        self._known = {m.frame_id | (_KEY_EXT if m.is_extended_frame else 0) for m in self.db.messages}
        self._tx: list[_Tx] = []
        for m in tx:
            signals = []
            for s in m.signals:
                port = self.input(f"{m.name}.{s.name}", unit=s.unit or "")
                initial = None
                if s.raw_initial is not None:
                    initial = float(s.raw_to_scaled(s.raw_initial, decode_choices=False))
                signals.append((s.name, port, initial, s.minimum, s.maximum))
            self._tx.append(_Tx(m, signals, bit_rate_switch(m, self.db)))
        self.stats_out = self.output("stats", Record)
        #: The device's error state at each change (``state``: error_active / error_passive / bus_off, TEC, REC).
        self.bus_state_out = self.output("bus_state", Record)
        self._stats_period = to_ns(p.stats_period)
        self._next_stats: int | None = None
        self.port: CanPort = self.device(p.device, "can")

    def start(self, t_ns: int) -> None:
        self._next_stats = t_ns + self._stats_period if self._stats_period > 0 else None
        self._load_from = (t_ns, self.port.busy_ns(t_ns) or 0)

    def step(self, t_ns: int) -> None:
        stats = self.stats
        rx_get = self._rx.get
        for frame in self.port.receive():
            if frame.is_error_frame:  # a bus event, counted by the port (error_frames), not data
                continue
            stats["received"] += 1
            key = frame.arbitration_id | (_KEY_EXT if frame.is_extended_id else 0)
            entry = rx_get(key)
            if entry is None:
                stats["ignored" if key in self._known else "unknown_id"] += 1
                continue
            data = frame.data
            if len(data) != entry.length:
                stats["wrong_length"] += 1
                continue
            try:
                values = entry.codec.decode(data)
            except Exception:
                stats["decode_error"] += 1
                continue
            ports = entry.ports
            for name, value in values.items():
                out = ports[name]  # (an OutputPort: compiled, publish_value is a C call)
                out.publish_value(value)
            out = entry.stamp
            out.publish_value(frame.timestamp)
        port = self.port
        if port.state_changes:
            for at, state, tec, rec in port.state_changes:
                self.bus_state_out.publish(fields={"t": at / 1e9, "state": state, "tec": tec, "rec": rec})
            port.state_changes.clear()
        for tx in self._tx:
            self._send(tx, t_ns)
        if self._next_stats is not None and t_ns >= self._next_stats:
            self._publish_stats(t_ns)
            while self._next_stats <= t_ns:
                self._next_stats += self._stats_period

    def _send(self, tx: _Tx, t_ns: int) -> None:
        values: dict[str, float] = {}
        in_range = True
        for name, port, initial, lo, hi in tx.signals:
            msg = port.msg
            if msg is not None:
                v = msg.value
            elif initial is not None:
                v = initial
            else:
                return  # not every signal has a value yet
            # cantools' strict range check, done here (about 4 us a frame cheaper than strict=True)
            if not ((lo is None or v >= lo) and (hi is None or v <= hi)):
                in_range = False
            values[name] = v
        codec = tx.codec
        try:
            if not in_range:
                raise cantools.database.EncodeError("out of range")
            data = codec.encode(values, False)
        except _EncodeErrors:
            clamped = {}
            for name, _, _, lo, hi in tx.signals:
                v = values[name]
                if v != v:  # NaN cannot be clamped
                    self.stats["encode_error"] += 1
                    return
                if lo is not None and v < lo:
                    v = lo
                if hi is not None and v > hi:
                    v = hi
                clamped[name] = v
            try:
                data = codec.encode(clamped, True)
            except _EncodeErrors:
                self.stats["encode_error"] += 1
                return
            self.stats["encode_clamped"] += 1
        frame = copy_frame(tx.frame, 0.0, None, True)
        frame.data = bytearray(data)
        frame.dlc = len(frame.data)
        if self.port.send(frame, t_ns):
            self.stats["sent"] += 1
        else:
            self.stats["send_errors"] += 1

    def _publish_stats(self, t_ns: int) -> None:
        fields = {**self.stats, **self.port.bus_stats()}
        busy = self.port.busy_ns(t_ns)
        if busy is not None:  # the bus load since the last stats: busy time of the wire over elapsed time
            t0, busy0 = self._load_from
            fields["bus_load"] = (busy - busy0) / (t_ns - t0) if t_ns > t0 else 0.0
            self._load_from = (t_ns, busy)
        self.stats_out.publish(fields=fields)

