"""Device kind ``can``: a CAN bus through python-can.

In a rig::

    can0: {can: emulated}                                   # hil's emulated bus (see below)
    can0: {can: socketcan, channel: can0, bitrate: 500000}   # any python-can interface
    can0: {can: pcan, channel: PCAN_USBBUS1, fd: true, options: {data_bitrate: 2000000}}

An emulated bus is python-can's ``virtual`` bus in one process (interface ``hil_virtual``, one channel per
run and device) and a loopback ``udp_multicast`` group across processes (``hil_udp_multicast``, a group
and port per run and device, so concurrent runs never hear each other). A node's handle is a
:class:`~hil.drivers.can.port.CanPort` (``self.device(name, "can", log=True)``): its frames, synchronised
in virtual time, and a candump log in the run folder unless ``log=False``.

An outside process joins an emulated bus where ``hil run`` says at start (:meth:`CanDevice.joins`): a
``udp_multicast`` bus (any layout with ``outside_peers: true``; procs when nodes of two processes share it)
with ``can.Bus(interface="hil_udp_multicast", channel=GROUP, port=PORT)`` -- python-can's own wire format;
hil's interface only keeps it on loopback (stock ``udp_multicast`` sends through the default route, where
a loopback-only bus does not hear it). Its frames are counted as ``outside`` and, in virtual time, kept out
of the run (see :mod:`.port`).
"""

from __future__ import annotations

import hashlib
import secrets
from typing import Any

import msgspec

from hil.bus.schemas import Log
from hil.devices import DeviceKind, ResolvedDevice, RunInfo, counters_path
from hil.time import Duration
from hil.time.duration import to_ns

from .logs import FORMATS
from .port import MARK, CanPort, log_path

FAULT_KINDS = ("bit_errors", "babbling")


class CanFault(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """A fault of an emulated bus with a bitrate, over ``[at, until)`` of simulated time (see :mod:`.medium`)."""

    #: ``bit_errors``: each bit of a transmission is flipped with probability ``rate`` (seeded), of every
    #: sender or only ``node``'s; ``babbling``: a node outside the run sends frame ``id`` back to back.
    kind: str
    at: Duration = 0
    until: Duration | None = None
    rate: float = 0.0
    node: str | None = None
    id: int = 0
    extended: bool = False
    data: list[int] = msgspec.field(default_factory=lambda: [0] * 8)

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"CAN fault kind {self.kind!r} is not one of {', '.join(FAULT_KINDS)}")
        if not 0.0 <= self.rate <= 1.0:
            raise ValueError(f"bit error rate must be in [0, 1], got {self.rate}")
        if self.kind == "bit_errors" and self.rate == 0:
            raise ValueError("bit_errors needs a rate above 0 (a probability per bit, e.g. 1e-4)")
        if not 0 <= self.id < (1 << 29 if self.extended else 1 << 11):
            raise ValueError(f"id 0x{self.id:X} does not fit in {'29 bits (extended' if self.extended else '11 bits (standard'}"
                             " identifier)")
        if len(self.data) > 8 or any(not 0 <= b < 256 for b in self.data):
            raise ValueError("data: at most 8 bytes, each 0..255")
        if self.until is not None and to_ns(self.until) <= to_ns(self.at):
            raise ValueError("until must be after at")


class CanConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    #: ``emulated``, or the python-can interface of the real bus (``socketcan``, ``pcan``, ``kvaser`` ...).
    can: str
    channel: str | None = None
    #: Nominal bit rate. On an emulated bus it turns on the medium (virtual time): wire time, arbitration,
    #: bus load, errors; without it the emulated bus is ideal (every frame arrives at the next step).
    bitrate: int | None = None
    #: CAN FD data-phase bit rate (frames with BRS); default: the nominal rate.
    data_bitrate: int | None = None
    fd: bool = False
    #: Faults of an emulated bus (needs ``bitrate``).
    faults: list[CanFault] = []
    #: Log formats each node's handle writes (``log`` candump, ``asc`` Vector ASCII, ``blf`` Vector binary);
    #: ``[]`` writes none (a large sweep need not keep every point's bus traffic).
    logs: list[str] = msgspec.field(default_factory=lambda: ["log"])
    #: Extra keyword arguments for ``can.Bus(...)``.
    options: dict[str, Any] = {}
    #: Emulated only: open the bus to processes outside the run on this host (a loopback ``udp_multicast``
    #: group in every layout, where ``hil run`` says at start), e.g. a python-can script playing an ECU.
    outside_peers: bool = False

    def __post_init__(self) -> None:
        for b in (self.bitrate, self.data_bitrate):
            if b is not None and not 0 < b <= 20_000_000:
                raise ValueError(f"bit rate {b} is not in (0, 20000000] bit/s")
        if self.faults and (self.can != "emulated" or self.bitrate is None):
            raise ValueError("faults need an emulated bus with a bitrate")
        for f in self.logs:
            if f not in FORMATS:
                raise ValueError(f"log format {f!r} is not one of {', '.join(FORMATS)}")


def medium_settings(config: CanConfig) -> dict[str, Any] | None:
    """What :class:`~hil.drivers.can.medium.Medium` needs of an emulated bus, times in ns (None: no bitrate)."""
    if config.bitrate is None:
        return None
    faults = []
    for f in config.faults:
        faults.append({"kind": f.kind, "at": to_ns(f.at), "until": to_ns(f.until) if f.until is not None else 1 << 62,
                       "rate": f.rate, "node": None if f.node is None else MARK + f.node, "id": f.id,
                       "extended": f.extended, "data": list(f.data)})
    return {"bitrate": config.bitrate, "data_bitrate": config.data_bitrate, "faults": faults}

def _logs(config: CanConfig) -> dict[str, Any]:
    """The log formats, in the settings only when they are not the default (candump alone)."""
    return {"logs": list(config.logs)} if config.logs != ["log"] else {}


class CanDevice(DeviceKind):
    name = "can"
    Config = CanConfig

    def resolve(self, device: str, config: CanConfig, run: RunInfo) -> dict[str, Any]:
        options = dict(config.options)
        if config.can != "emulated":
            if config.can == "slcan":  # hil reads the bus without waiting: python-can's default 1 ms read timeout
                options.setdefault("timeout", 0)  # would hold every empty read of a real-time step that long
            if config.data_bitrate is not None:
                options.setdefault("data_bitrate", config.data_bitrate)
            return {"interface": config.can, "channel": config.channel, "bitrate": config.bitrate, "fd": config.fd,
                    "options": options, **_logs(config)}
        medium = medium_settings(config)
        # the run's mark (see .port): a random token per run, so a capture of one run played back into another
        # (can.logger, can.player) is not taken for the run's own frames
        common = {"bitrate": None, "fd": config.fd, **({"medium": medium} if medium else {}), **_logs(config),
                  "mark": f"{MARK}{secrets.token_hex(4)}:"}
        if run.layout == "inproc" and not config.outside_peers:
            options.setdefault("preserve_timestamps", True)
            return {"interface": "hil_virtual", "channel": f"hil-{run.run_id}-{device}", **common, "options": options}
        h = hashlib.sha256(f"{run.run_id}/{device}".encode()).digest()
        options.setdefault("port", 20000 + int.from_bytes(h[3:5], "big") % 20000)
        return {"interface": "hil_udp_multicast", "channel": f"239.{h[0]}.{h[1]}.{h[2] or 1}", **common,
                "options": options}

    def handle(self, device: ResolvedDevice, node: Any, *, log: bool = True) -> CanPort:
        if "log" not in node.outputs:  # the port's warnings (outside senders, stale stamps) go to the node's log
            node.output("log", Log)
        formats = tuple(device.settings.get("logs", ("log",)))
        return CanPort(device.name, device.settings, clock=node.ctx.clock,
                       log_path=log_path(node, device.name) if log and formats else None, owner=node.name,
                       warn=node.log, now=lambda: node.now_ns,
                       counters_path=counters_path(node, device.name), seed=node.ctx.seed,
                       log_formats=formats)

    def joins(self, device: ResolvedDevice) -> str | None:
        s = device.settings
        if s.get("interface") == "hil_udp_multicast":
            port = s["options"]["port"]
            return (f"python-can interface 'hil_udp_multicast' (python-can's udp_multicast kept on loopback), "
                    f"group '{s['channel']}', port {port}: can.Bus(interface='hil_udp_multicast', "
                    f"channel='{s['channel']}', port={port}{', fd=True' if s.get('fd') else ''})")
        if s.get("interface") == "hil_virtual":
            return (f"python-can interface 'virtual', channel '{s['channel']}', in this process only "
                    "(outside_peers: true on the device opens it to other processes)")
        return None
