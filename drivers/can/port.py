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
(:class:`hil.drivers.can.udp.UdpMulticastBus`: loopback only and keeping the sender's simulated timestamps). A lost datagram in virtual time is a stall (:class:`hil.node.StallError`), never a silent
divergence.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import can

from hil.node import Exchange, NodeError, StallError

#: Interfaces that deliver every frame back to its sender (own echoes are filtered by ID).
ECHOING_INTERFACES = frozenset({"udp_multicast", "hil_udp_multicast"})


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

    ``stats`` counts ``sent``, ``received`` (frames handed to the node), ``echoes`` (own frames dropped),
    ``send_errors`` and ``bad_packets`` (datagrams that are not CAN frames).
    """

    def __init__(
        self,
        device: str,
        config: Mapping[str, Any],
        *,
        clock: str = "virtual",
        log_path: str | None = None,
        owner: str = "",
    ):
        super().__init__(device)
        self.config = dict(config)
        self.interface = str(self.config.get("interface"))
        self.owner = owner
        self.realtime = clock == "realtime"
        self.echoes = self.interface in ECHOING_INTERFACES
        self.bus: can.BusABC | None = None  # opened by open() (the framework calls it after setup)
        self._log_path = log_path
        self.raw_received = 0  # frames taken from the bus, own echoes included
        self._recv_nowait = self._bus_recv_nowait
        self.stats: dict[str, int] = {"sent": 0, "received": 0, "echoes": 0, "send_errors": 0, "bad_packets": 0}
        self._own_ids: set[int] = set()  # arbitration id | (extended << 29)
        self._batch: list[can.Message] = []
        self._early: list[can.Message] = []  # read from the bus, stamped at or after the step being synced
        self._synced = False
        self._writer: can.CanutilsLogWriter | None = None

    def open(self) -> "CanPort":
        """Open the bus (and the candump log); :class:`NodeError` when the hardware is missing."""
        self.bus = open_bus(self.config)
        nowait = getattr(self.bus, "recv_nowait", None)
        self._recv_nowait = nowait if nowait is not None else self._bus_recv_nowait
        if self._log_path is not None:
            self._writer = can.CanutilsLogWriter(self._log_path, channel=self.device)
        return self

    # -- virtual time ------------------------------------------------------------------------------
    def sync(self, others_sent: int, timeout_s: float, t_ns: int | None = None) -> None:
        """Hold exactly the frames sent by others before this step (blocking, bounded by ``timeout_s``).

        ``t_ns`` (the step about to run; optional, beyond the :class:`Exchange` contract) makes the split
        robust to arrival order: a frame stamped at or after ``t_ns`` was sent at this step or later, so it
        is held back for a later step instead of being counted now. Across processes ``udp_multicast`` can
        deliver frames of two senders out of order (each one's frames go through the CPU it ran on); a
        count alone then takes a current-step frame in place of a late earlier one.
        """
        needed = others_sent + (self.sent if self.echoes else 0)
        batch = self._batch if self._synced else []  # sync twice without receive: keep what was taken
        limit = None if t_ns is None else t_ns / 1e9
        if self._early:
            early, self._early = self._early, []
            for msg in early:
                if self.raw_received < needed and (limit is None or msg.timestamp < limit):
                    self._take(msg, batch)
                else:
                    self._early.append(msg)
        recv, nowait = self.bus.recv, self._recv_nowait
        echoes, own_ids = self.echoes, self._own_ids
        deadline: float | None = None
        while self.raw_received < needed:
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
                            + ")"
                        )
                    msg = recv(min(deadline - now, 0.25))
                    if msg is None:
                        continue
            except can.CanOperationError:
                self.stats["bad_packets"] += 1
                continue
            if limit is not None and msg.timestamp >= limit:
                self._early.append(msg)
                continue
            self.raw_received += 1  # (_take, inlined: this is the per-frame hot path)
            if echoes and (msg.arbitration_id | (msg.is_extended_id << 29)) in own_ids:
                self.stats["echoes"] += 1
            else:
                batch.append(msg)
        batch.sort(key=_arbitration_id)  # stable: one sender per ID keeps each ID's own order
        self._batch = batch
        self._synced = True

    def _take(self, msg: can.Message, batch: list[can.Message]) -> None:
        self.raw_received += 1
        if self.echoes and (msg.arbitration_id | (msg.is_extended_id << 29)) in self._own_ids:
            self.stats["echoes"] += 1
        else:
            batch.append(msg)

    # -- node side ---------------------------------------------------------------------------------
    def receive(self) -> list[can.Message]:
        """This step's frames (virtual time: the batch ``sync`` took; real time: whatever has arrived)."""
        if self._synced:
            batch, self._batch, self._synced = self._batch, [], False
        else:
            batch = self._drain()
        self.stats["received"] += len(batch)
        writer = self._writer
        if writer is not None:
            for msg in batch:
                msg.channel = self.device
                msg.is_rx = True
            # the log goes in time order (the batch is in ID order; candump readers expect rising time)
            for msg in sorted(batch, key=_timestamp) if len(batch) > 1 else batch:
                writer.on_message_received(msg)
        return batch

    def send(self, msg: can.Message, t_ns: int) -> bool:
        """Send ``msg`` stamped with simulated time ``t_ns`` (seconds in ``msg.timestamp``); False if it failed.

        A failed send (adapter buffer full, bus off) is counted in ``stats["send_errors"]``, not raised:
        the frame did not reach the bus, so it is not counted as sent either.
        """
        msg.timestamp = t_ns / 1e9
        msg.is_rx = False
        msg.channel = self.device
        try:
            self.bus.send(msg)
        except can.CanError:
            self.stats["send_errors"] += 1
            return False
        self.sent += 1
        self.stats["sent"] += 1
        self._own_ids.add(msg.arbitration_id | (msg.is_extended_id << 29))
        if self._writer is not None:
            self._writer.on_message_received(msg)
        return True

    def close(self) -> None:
        """Shut the bus and flush the log; never raises."""
        bus, self.bus = self.bus, None
        if bus is not None:
            try:
                bus.shutdown()
            except Exception:  # pragma: no cover - best effort at stop
                pass
        if self._writer is not None:
            try:
                self._writer.stop()
            except Exception:  # pragma: no cover
                pass
            self._writer = None

    def _bus_recv_nowait(self) -> can.Message | None:
        return self.bus.recv(0.0)

    def _drain(self) -> list[can.Message]:
        out: list[can.Message] = []
        early, self._early = self._early, []
        for msg in early:
            self._take(msg, out)
        nowait = self._recv_nowait
        while True:
            try:
                msg = nowait()
            except can.CanOperationError:
                self.stats["bad_packets"] += 1
                continue
            if msg is None:
                return out
            self._take(msg, out)


def _arbitration_id(msg: can.Message) -> int:
    return msg.arbitration_id


def _timestamp(msg: can.Message) -> float:
    return msg.timestamp


def log_path(node: Any, device: str) -> str | None:
    """Where a node's candump log of ``device`` goes: ``can/<device>.<node>.log`` in the run folder.

    One file per node and device: several nodes share a device (the bridge and the emulated ECU), and in
    the ``procs`` layout they live in different processes, so one shared file per device cannot work.
    Each file has the node's sent (``T``) and received (``R``) frames with simulated timestamps.
    """
    return node.ctx.output_path("can", f"{device}.{node.name}.log")
