"""A device kind in full (docs/guide.md, "A device kind of your own"): datagrams between a run's nodes on a loopback
UDP multicast group. No determinism code: hil.exchange.Datagrams frames, counts, syncs, holds back, drops echoes."""

import select
import socket
from typing import Literal

import msgspec

from hil.devices import DeviceKind, ResolvedDevice, RunInfo
from hil.exchange import Datagrams

GROUP = "239.255.22.1"  # one group; each device of each run gets a port of its own
LOOPBACK = socket.inet_aton("127.0.0.1")


class UdpDatagramConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    udp_datagram: Literal["emulated"]  # the only kind of this device


class UdpDatagramHandle(Datagrams):
    echoes = True  # a multicast group hands the sender its own datagrams too

    def __init__(self, device: str, port: int, owner: str, virtual: bool):
        super().__init__(device, owner=owner, virtual=virtual)
        self.port, self.sock = port, socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def _open(self) -> None:
        s = self.sock
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # every node of the device binds the port
        s.bind((GROUP, self.port))
        s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, socket.inet_aton(GROUP) + LOOPBACK)
        s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, LOOPBACK)  # never off this host
        s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
        s.setblocking(False)

    def _close(self) -> None:
        self.sock.close()

    def _write(self, data: bytes) -> bool:
        return self.sock.sendto(data, (GROUP, self.port)) == len(data)

    def _read(self, timeout_s: float) -> bytes | None:
        if timeout_s > 0 and not select.select([self.sock], [], [], timeout_s)[0]:
            return None
        try:
            return self.sock.recv(65536)
        except BlockingIOError:
            return None


class UdpDatagramDevice(DeviceKind):
    name, Config = "udp_datagram", UdpDatagramConfig

    def resolve(self, device: str, config: UdpDatagramConfig, run: RunInfo) -> dict:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:  # a port the OS has free now
            return {"port": 0 if run.validating else s.bind(("127.0.0.1", 0)) or s.getsockname()[1]}

    def handle(self, device: ResolvedDevice, node, **options) -> UdpDatagramHandle:
        return UdpDatagramHandle(device.name, device["port"], node.name, node.ctx.clock == "virtual")
