"""Device kind ``mavlink``: a MAVLink link to an autopilot.

In a rig::

    x3d: {mavlink: emulated}                   # the emulated X3D (node type mavlink.x3d): loopback UDP, or memory
    x3d: {mavlink: "udpin:0.0.0.0:14540"}      # a real autopilot: udpin:, udpout:, tcp:, tcpin:, serial:
    x3d: {mavlink: "serial:/dev/ttyACM0:921600", options: {signing_key: "..."}}
    sim: {mavlink: emulated, serve: "serial:/dev/pts/3:921600"}   # the emulated X3D on a serial line
    x3d: {mavlink: emulated, serve: "serial:/dev/pts/3:921600", connect: "serial:/dev/pts/4:921600"}  # both ends


An emulated device is a pair of loopback UDP ports (vehicle, driver), from ``options.vehicle_port`` and
``options.driver_port`` or chosen by the operating system when the run is planned (free ports, so that
concurrent runs and whatever else the machine runs do not collide); the plan hands them to every process. A node's handle is a :class:`MavlinkLink`: the driver's end
(``role="driver"``) or the emulated vehicle's (``role="vehicle"``); it is the device's exchange in virtual
time once the node has put a :class:`~hil.drivers.mavlink.endpoint.MavEndpoint` on it.

When both ends of an emulated device are open in one process in virtual time (``hil run`` inproc, a process
group of procs, a test harness with both nodes), the first exchange joins them in memory
(:class:`~hil.drivers.mavlink.link.MemoryTransport`) and closes their sockets: the same MAVLink 2 frames
(packed, signed and parsed by pymavlink, sequence numbers and CRC as on UDP) without a syscall. Everything
else stays on UDP: an end alone in its process (the other in another process, or a test's own socket playing
it), and real time, where a ground station or a mirror may join the vehicle's port.
"""

from __future__ import annotations

import socket
from typing import Any

import msgspec

from hil.devices import DeviceKind, ResolvedDevice, RunInfo
from hil.node import NodeError

from . import instance as px4
from .endpoint import MavExchange
from .link import LinkError, MemoryTransport, Transport, UdpTransport, open_link


class MavlinkConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    #: ``emulated``, or a connection string (``udpin:0.0.0.0:14540``, ``serial:/dev/ttyACM0:921600`` ...).
    mavlink: str
    #: ``signing_key``, ``vehicle_port``/``driver_port`` (emulated), ``baud``, ``source_port`` (udpout).
    options: dict[str, Any] = {}
    #: Emulated only: the link the emulated vehicle listens on instead of its loopback UDP pair, a connection
    #: string like a real autopilot's (``serial:/dev/pts/3:921600``; serial lines are what the tests cover).
    #: Its driver is then a device of its own on the other end (``serial:/dev/pts/4:921600``), as with real
    #: hardware, in real time; or this device's ``connect``.
    serve: str | None = None
    #: With ``serve``: the other end of that link, where a driver on this same device connects
    #: (``serial:/dev/pts/4:921600``). Both ends in one device run in virtual time too: the exchange counts
    #: the frames on the line, deterministically.
    connect: str | None = None
    #: Emulated only: PX4 SITL's instance number (``px4 -i N``, :mod:`~hil.drivers.mavlink.instance`): fixed
    #: ``vehicle_port``/``driver_port`` + N, the vehicle's system id 1 + N and its mirrors' ports offset as PX4's,
    #: so several vehicles run at once.
    instance: int = 0

    def __post_init__(self) -> None:
        if not 0 <= self.instance <= px4.MAX_INSTANCE:
            raise ValueError(f"instance must be 0..{px4.MAX_INSTANCE} (system id 1 + instance), "
                             f"not {self.instance}")
        if self.instance and self.mavlink != "emulated":
            raise ValueError("instance is for an emulated vehicle (mavlink: emulated); a real one has its own ports")
        if self.serve is not None and self.mavlink != "emulated":
            raise ValueError("serve is for an emulated vehicle (mavlink: emulated); a real one is its connection")
        for name in ("serve", "connect"):
            value = getattr(self, name)
            if value is not None and not value.strip():
                raise ValueError(f"{name} needs a connection string, e.g. serial:/dev/pts/3:921600")
        if self.connect is not None and self.serve is None:
            raise ValueError("connect is the other end of serve: give serve too (or make the device that "
                             "connection: mavlink: \"serial:...\")")


def emulated_ports(options: dict[str, Any] | None = None, *, choose: bool = True, n: int = 0) -> tuple[int, int]:
    """The loopback UDP ports (vehicle, driver) of an emulated MAVLink device: the options' if they give both
    (+ instance ``n``), else two the OS has free now (0, 0 with ``choose=False``: validation plans no run)."""
    options = options or {}
    if "vehicle_port" in options and "driver_port" in options:
        return px4.port(int(options["vehicle_port"]), n), px4.port(int(options["driver_port"]), n)
    if not choose:
        return 0, 0
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2)]
    try:  # both bound at once, so the two differ; released for the link to bind right after
        for s in socks:
            s.bind(("127.0.0.1", 0))
        vport, dport = (s.getsockname()[1] for s in socks)
        return vport, dport
    finally:
        for s in socks:
            s.close()


#: The emulated ends open in this process, by (run, device, vehicle port, driver port): {role: link}.
_OPEN_ENDS: dict[tuple[str, str, int, int], dict[str, "MavlinkLink"]] = {}


class MavlinkLink(MavExchange):
    """One node's end of a MAVLink device; ``transport`` once open."""

    def __init__(self, device: ResolvedDevice, *, role: str, baud: int, virtual: bool, run_id: str = "local",
                 owner: str = ""):
        super().__init__(device.name, None, owner=owner, virtual=virtual)
        if role not in ("driver", "vehicle"):
            raise NodeError(f"MAVLink device {device.name!r}: role must be driver or vehicle, not {role!r}")
        self.settings, self.emulated, self.role, self.baud, self.virtual = device.settings, device.emulated, role, baud, virtual
        self.options: dict[str, Any] = dict(device.get("options") or {})
        self.transport: Transport | None = None
        self.run_id = run_id
        self._key: tuple[str, str, int, int] | None = None
        self._joined = False  # the first exchange has looked for the other end in this process

    def _open(self) -> None:
        s = self.settings
        try:
            if self.emulated and s.get("serve"):
                self._open_served(s["serve"])
            elif self.emulated:
                vport, dport = s["vehicle_port"], s["driver_port"]
                mine, peer = (dport, vport) if self.role == "driver" else (vport, dport)
                self.transport = UdpTransport(("127.0.0.1", mine), ("127.0.0.1", peer), learn_peer=False)
                if self.virtual:
                    self._key = (self.run_id, self.device, vport, dport)
                    _OPEN_ENDS.setdefault(self._key, {})[self.role] = self
            elif self.role == "vehicle":
                raise NodeError(f"MAVLink device {self.device!r} is real ({s['connection']}): "
                                "its emulated vehicle does not run")
            elif self.virtual:
                raise NodeError(f"MAVLink device {self.device!r} is real hardware ({s['connection']}); "
                                "run it with --clock realtime")
            else:
                self.transport = open_link(s["connection"], baud=int(self.options.get("baud", self.baud)),
                                           options=self.options)
        except LinkError as exc:
            raise NodeError(f"cannot open MAVLink device {self.device!r}: {exc}") from None

    def _open_served(self, serve: str) -> None:
        """The emulated vehicle on a link of its own (``serve``: a serial line, a TCP port), and the driver on its
        other end (``connect``)."""
        connect = self.settings.get("connect")
        if self.role == "driver" and connect is None:
            raise NodeError(f"MAVLink device {self.device!r} is an emulated vehicle served on {serve}: a driver "
                            "connects to the other end of that link, given as the device's connect (or as a device "
                            "of its own, e.g. mavlink: \"serial:/dev/pts/4:921600\")")
        if self.virtual and connect is None:
            raise NodeError(f"MAVLink device {self.device!r} is served on {serve}, where a client runs on the wall "
                            "clock: run it with --clock realtime (or give the driver's end as connect)")
        link = serve if self.role == "vehicle" else connect
        self.transport = open_link(link, baud=int(self.options.get("baud", self.baud)), options=self.options)

    def sync(self, others_sent: int, timeout_s: float, t_ns: int | None = None) -> None:
        if self.endpoint is None:
            self._bare()
        if not self._joined:
            self._join()
        MavExchange.sync(self, others_sent, timeout_s, t_ns)  # (the base's, without a super object a step)

    def _transmit(self, buf: bytes, t_ns: int) -> bool:
        """One packed MAVLink frame out (``send``: a node normally sends through its endpoint, which calls it)."""
        if self.endpoint is None:
            self._bare()
        return self.endpoint.transport.send(buf)

    def _bare(self) -> None:
        """A node that puts no endpoint on its end (``hil.testing.check_device_kind``'s sender and receiver) gets
        a plain one: MAVLink 2 framing and statistics, no signing, no tlog; ``receive`` gives each datagram's
        messages."""
        from .endpoint import MavEndpoint

        system, component = (1, 1) if self.role == "vehicle" else (255, 190)
        MavEndpoint(self.transport, device=self.device, system_id=system, component_id=component,
                    virtual=self.virtual, exchange=self)

    def _join(self) -> None:
        """Before the first exchange (every end is open by then): join the other end in memory if it is open in
        this process, with its endpoint on it and nothing sent yet; else stay on UDP."""
        self._joined = True
        ends = _OPEN_ENDS.get(self._key) if self._key is not None else None
        other = (ends or {}).get("vehicle" if self.role == "driver" else "driver")
        if other is None or other._joined or self.endpoint is None or other.endpoint is None or self.sent or other.sent:
            return
        other._joined = True
        mine, theirs = MemoryTransport.pair(f"in-process link of device {self.device!r} ({self.role} end)",
                                            f"in-process link of device {self.device!r} ({other.role} end)")
        for link, t in ((self, mine), (other, theirs)):
            link.transport.close()  # its UDP socket: nothing was sent on it, nothing else listens in virtual time
            link.transport = link.endpoint.transport = t

    def _close(self) -> None:
        if self._key is not None and _OPEN_ENDS.get(self._key, {}).get(self.role) is self:
            del _OPEN_ENDS[self._key][self.role]
            if not _OPEN_ENDS[self._key]:
                del _OPEN_ENDS[self._key]
        if self.endpoint is not None:
            self.endpoint.close()  # its transport, mirrors and tlog
        elif self.transport is not None:
            self.transport.close()
        self.transport = None


class MavlinkDevice(DeviceKind):
    name = "mavlink"
    Config = MavlinkConfig

    def resolve(self, device: str, config: MavlinkConfig, run: RunInfo) -> dict[str, Any]:
        options = dict(config.options)
        if config.mavlink != "emulated":
            return {"connection": config.mavlink, "options": options}
        if config.serve is not None:
            return {"connection": None, "serve": config.serve, "connect": config.connect, "options": options,
                    "instance": config.instance}
        vport, dport = emulated_ports(options, choose=not run.validating, n=config.instance)
        return {"connection": None, "vehicle_port": vport, "driver_port": dport, "options": options,
                "instance": config.instance}

    def handle(self, device: ResolvedDevice, node: Any, *, role: str = "driver", baud: int = 57600) -> MavlinkLink:
        return MavlinkLink(device, role=role, baud=baud, virtual=node.ctx.clock == "virtual", run_id=node.ctx.run_id,
                           owner=node.name)
