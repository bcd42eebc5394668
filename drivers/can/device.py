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
from typing import Any

import msgspec

from hil.bus.schemas import Log
from hil.devices import DeviceKind, ResolvedDevice, RunInfo, counters_path

from .port import CanPort, log_path


class CanConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    #: ``emulated``, or the python-can interface of the real bus (``socketcan``, ``pcan``, ``kvaser`` ...).
    can: str
    channel: str | None = None
    bitrate: int | None = None
    fd: bool = False
    #: Extra keyword arguments for ``can.Bus(...)``.
    options: dict[str, Any] = {}
    #: Emulated only: open the bus to processes outside the run on this host (a loopback ``udp_multicast``
    #: group in every layout, where ``hil run`` says at start), e.g. a python-can script playing an ECU.
    outside_peers: bool = False


class CanDevice(DeviceKind):
    name = "can"
    Config = CanConfig

    def resolve(self, device: str, config: CanConfig, run: RunInfo) -> dict[str, Any]:
        options = dict(config.options)
        if config.can != "emulated":
            return {"interface": config.can, "channel": config.channel, "bitrate": config.bitrate, "fd": config.fd,
                    "options": options}
        if run.layout == "inproc" and not config.outside_peers:
            options.setdefault("preserve_timestamps", True)
            return {"interface": "hil_virtual", "channel": f"hil-{run.run_id}-{device}", "bitrate": None,
                    "fd": config.fd, "options": options}
        h = hashlib.sha256(f"{run.run_id}/{device}".encode()).digest()
        options.setdefault("port", 20000 + int.from_bytes(h[3:5], "big") % 20000)
        return {"interface": "hil_udp_multicast", "channel": f"239.{h[0]}.{h[1]}.{h[2] or 1}", "bitrate": None,
                "fd": config.fd, "options": options}

    def handle(self, device: ResolvedDevice, node: Any, *, log: bool = True) -> CanPort:
        if "log" not in node.outputs:  # the port's warnings (outside senders, stale stamps) go to the node's log
            node.output("log", Log)
        return CanPort(device.name, device.settings, clock=node.ctx.clock,
                       log_path=log_path(node, device.name) if log else None, owner=node.name,
                       warn=lambda text: node.log(text, "warning"), now=lambda: node.now_ns,
                       counters_path=counters_path(node, device.name))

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
