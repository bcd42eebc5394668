"""Device kind ``mavlink``: a MAVLink link to an autopilot.

In a rig::

    x3d: {mavlink: emulated}                   # the emulated X3D (node type mavlink.x3d) on loopback UDP
    x3d: {mavlink: "udpin:0.0.0.0:14540"}      # a real autopilot: udpin:, udpout:, tcp:, tcpin:, serial:
    x3d: {mavlink: "serial:/dev/ttyACM0:921600", options: {signing_key: "..."}}

An emulated device is a pair of loopback UDP ports (vehicle, driver), from ``options.vehicle_port`` and
``options.driver_port`` or chosen by the operating system when the run is planned (free ports, so that
concurrent runs and whatever else the machine runs do not collide); the plan hands them to every process. A node's handle is a :class:`MavlinkLink`: the driver's end
(``role="driver"``) or the emulated vehicle's (``role="vehicle"``); it is the device's exchange in virtual
time once the node has put a :class:`~hil.drivers.mavlink.endpoint.MavEndpoint` on it.
"""

from __future__ import annotations

import socket
from typing import Any

import msgspec

from hil.devices import DeviceKind, ResolvedDevice, RunInfo
from hil.node import NodeError

from .endpoint import MavExchange
from .link import LinkError, Transport, UdpTransport, open_link


class MavlinkConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    #: ``emulated``, or a connection string (``udpin:0.0.0.0:14540``, ``serial:/dev/ttyACM0:921600`` ...).
    mavlink: str
    #: ``signing_key``, ``vehicle_port``/``driver_port`` (emulated), ``baud``, ``source_port`` (udpout).
    options: dict[str, Any] = {}


def emulated_ports(options: dict[str, Any] | None = None, *, choose: bool = True) -> tuple[int, int]:
    """The loopback UDP ports (vehicle, driver) of an emulated MAVLink device: the options' if they give both,
    else two the OS has free now (0, 0 with ``choose=False``: validation plans no run)."""
    options = options or {}
    if "vehicle_port" in options and "driver_port" in options:
        return int(options["vehicle_port"]), int(options["driver_port"])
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


class MavlinkLink(MavExchange):
    """One node's end of a MAVLink device; ``transport`` once open."""

    def __init__(self, device: ResolvedDevice, *, role: str, baud: int, virtual: bool):
        super().__init__(device.name, None)
        if role not in ("driver", "vehicle"):
            raise NodeError(f"MAVLink device {device.name!r}: role must be driver or vehicle, not {role!r}")
        self.settings, self.emulated, self.role, self.baud, self.virtual = device.settings, device.emulated, role, baud, virtual
        self.options: dict[str, Any] = dict(device.get("options") or {})
        self.transport: Transport | None = None

    def open(self) -> None:
        s = self.settings
        try:
            if self.emulated:
                vport, dport = s["vehicle_port"], s["driver_port"]
                mine, peer = (dport, vport) if self.role == "driver" else (vport, dport)
                self.transport = UdpTransport(("127.0.0.1", mine), ("127.0.0.1", peer), learn_peer=False)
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

    def close(self) -> None:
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
        vport, dport = emulated_ports(options, choose=not run.validating)
        return {"connection": None, "vehicle_port": vport, "driver_port": dport, "options": options}

    def handle(self, device: ResolvedDevice, node: Any, *, role: str = "driver", baud: int = 57600) -> MavlinkLink:
        return MavlinkLink(device, role=role, baud=baud, virtual=node.ctx.clock == "virtual")
