"""python-can's ``udp_multicast`` bus, kept on the loopback interface and keeping the sender's timestamps.

Stock :class:`can.interfaces.udp_multicast.UdpMulticastBus` binds on every interface, joins the group on
the default route and sends through it (on a shared machine the frames leave through ``eth0``), and it
replaces each frame's timestamp with the receive time. :class:`UdpMulticastBus` here differs in three ways:

* ``local_only=True`` (the default): the socket sends through ``127.0.0.1`` (``IP_MULTICAST_IF``), joins the
  group on ``127.0.0.1`` only, binds to the group address, uses TTL 0 and ``IP_MULTICAST_ALL=0``. Frames
  never leave the host, and this works on Linux even when ``lo`` has no MULTICAST flag (IPv4; IPv6
  multicast on ``lo`` needs ``ip link set lo multicast on``). ``local_only=False`` is python-can's
  behaviour (for a multi-host rig).
* ``preserve_timestamps=True`` (the default): a received frame keeps the timestamp its sender packed
  (simulated time in a virtual-time run), like the ``virtual`` bus with ``preserve_timestamps=True``.
* a larger receive buffer (``rcvbuf``, 4 MiB requested) so a burst of a virtual-time step is not dropped.
* a CAN FD frame on a classic bus (``fd=False``) is dropped as python-can does, but counted (``fd_dropped``).
* ``mirror_only()`` (virtual time across processes, where hil carries the run's frames in its own
  acknowledgements): from then on the bus sends from :data:`MIRROR_SOURCE` and its socket blocks that source
  (``IP_BLOCK_SOURCE``), so outside listeners still hear every frame while no port of the run reads the
  run's frames back; what it still receives comes from outside the run.
* ``recv_nowait()``: the next datagram without ``select`` and the receive-time ancillary data
  (:class:`~hil.drivers.can.port.CanPort` drains the socket with it; about a third of python-can's
  per-frame receive cost) -- unless ``kernel_times`` is set (real time): then each frame's kernel receive
  time (``SO_TIMESTAMPNS``, Unix seconds) is in ``rx_time`` once it is returned, for a sender that leaves its
  stamps at 0 (:meth:`~hil.drivers.can.port.CanPort.receive` restamps with it).

The wire format (msgpack) is python-can's own: a stock ``can.Bus(interface="udp_multicast")`` on the same
group and port hears these frames, but it sends through the default route, which a loopback-only socket
does not hear -- an outside program joins with ``interface="hil_udp_multicast"``. Every instance still
receives its own frames: :class:`hil.drivers.can.port.CanPort` filters those.
"""

from __future__ import annotations

import socket
import struct
import time
from typing import Any

import can
from can.interfaces.udp_multicast import bus as _udp
from can.interfaces.udp_multicast.utils import is_msgpack_installed, pack_message, unpack_message

from .frame import Frame, as_message

IP_MULTICAST_ALL = getattr(socket, "IP_MULTICAST_ALL", 49)  # Linux; absent from older Python builds
IP_BLOCK_SOURCE = getattr(socket, "IP_BLOCK_SOURCE", 38)  # Linux (struct ip_mreq_source: group, interface, source)
#: The source address of a run's frames once its ports carry them themselves (``mirror_only``): another
#: loopback address (Linux answers for all of 127.0.0.0/8 on ``lo``), which only the run's own sockets block.
MIRROR_SOURCE = "127.0.0.2"
DEFAULT_RCVBUF = 4 * 1024 * 1024


class _Multicast(_udp.GeneralPurposeUdpMulticastBus):
    def __init__(self, group: str, port: int, hop_limit: int, *, local_only: bool, rcvbuf: int):
        self.local_only = local_only
        self.rcvbuf = rcvbuf
        super().__init__(group, port, hop_limit)

    def _create_socket(self, address_family: socket.AddressFamily) -> socket.socket:
        if not self.local_only:
            sock = super()._create_socket(address_family)
            self._set_rcvbuf(sock)
            return sock
        sock = socket.socket(address_family, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if hasattr(socket, "SO_REUSEPORT"):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
            self._set_rcvbuf(sock)
            try:
                sock.setsockopt(socket.SOL_SOCKET, _udp.SO_TIMESTAMPNS, 1)
                self.timestamp_nanosecond = True
            except OSError:
                self.timestamp_nanosecond = False
            group = socket.inet_pton(address_family, self.group)
            if self.ip_version == 4:
                lo = socket.inet_aton("127.0.0.1")
                sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, struct.pack("@I", self.hop_limit))
                sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
                sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, lo)
                try:
                    sock.setsockopt(socket.IPPROTO_IP, IP_MULTICAST_ALL, 0)
                except OSError:  # pragma: no cover - not Linux
                    pass
                sock.bind((self.group, self.port))
                sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, group + lo)
            else:
                index = socket.if_nametoindex("lo")
                sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_MULTICAST_HOPS, struct.pack("@I", self.hop_limit))
                sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_MULTICAST_LOOP, 1)
                sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_MULTICAST_IF, index)
                sock.bind(("", self.port))
                sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_JOIN_GROUP, group + struct.pack("@I", index))
            return sock
        except OSError as error:
            sock.close()
            hint = " (IPv6 multicast on lo needs 'ip link set lo multicast on'; use an IPv4 group such as 239.x.y.z)"
            raise can.CanInitializationError(
                f"could not open a loopback multicast socket for {self.group}:{self.port}: {error}"
                + (hint if self.ip_version == 6 else "")
            ) from error

    def _set_rcvbuf(self, sock: socket.socket) -> None:
        if self.rcvbuf:
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, self.rcvbuf)
            except OSError:  # pragma: no cover - capped by net.core.rmem_max, never fatal
                pass


class UdpMulticastBus(_udp.UdpMulticastBus):
    """``udp_multicast`` on loopback with the sender's timestamps; see the module docstring."""

    def __init__(
        self,
        channel: str = _udp.UdpMulticastBus.DEFAULT_GROUP_IPv4,
        port: int = 43113,
        hop_limit: int | None = None,
        receive_own_messages: bool = False,
        fd: bool = True,
        *,
        local_only: bool = True,
        preserve_timestamps: bool = True,
        rcvbuf: int = DEFAULT_RCVBUF,
        **kwargs: Any,
    ) -> None:
        is_msgpack_installed()
        if receive_own_messages:
            raise can.CanInterfaceNotImplementedError("receiving own messages is not yet implemented")
        can.BusABC.__init__(self, channel, **kwargs)
        if hop_limit is None:
            hop_limit = 0 if local_only else 1
        self.local_only = local_only
        self.preserve_timestamps = preserve_timestamps
        self._multicast = _Multicast(str(channel), int(port), hop_limit, local_only=local_only, rcvbuf=rcvbuf)
        self._can_protocol = can.CanProtocol.CAN_FD if fd else can.CanProtocol.CAN_20
        self.channel_info = f"udp_multicast {channel}:{port}" + (" (loopback)" if local_only else "")
        self.fd_dropped = 0
        self._mirror: socket.socket | None = None
        #: Read each datagram's kernel receive time into ``rx_time`` (costs a recvmsg; real time only).
        self.kernel_times = False
        self.rx_time: float | None = None

    def mirror_only(self) -> bool:
        """Send from :data:`MIRROR_SOURCE` from now on and stop receiving what is sent from there: the run's
        frames still reach outside listeners, never the run's own sockets. False (nothing changed) off IPv4
        loopback: the caller then drops the run's frames it reads back by their mark."""
        multicast = self._multicast
        if not self.local_only or multicast.ip_version != 4:
            return False
        lo, group = socket.inet_aton("127.0.0.1"), socket.inet_aton(multicast.group)
        mirror = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            mirror.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, struct.pack("@I", 0))
            mirror.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            mirror.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, lo)
            mirror.bind((MIRROR_SOURCE, 0))
            multicast._socket.setsockopt(socket.IPPROTO_IP, IP_BLOCK_SOURCE, group + lo + socket.inet_aton(MIRROR_SOURCE))
        except OSError:  # pragma: no cover - not Linux: stay as it was
            mirror.close()
            return False
        self._mirror = mirror
        return True

    def send(self, msg: can.Message | Frame, timeout: float | None = None) -> None:
        msg = as_message(msg)  # (python-can's packing takes its own message: a node may send hil's Frame)
        mirror = self._mirror
        if mirror is None:
            return super().send(msg, timeout)
        if self._can_protocol is not can.CanProtocol.CAN_FD and msg.is_fd:
            raise can.CanOperationError("cannot send FD message over bus with CAN FD disabled")
        try:
            mirror.sendto(pack_message(msg), self._multicast._send_destination)
        except OSError as error:
            raise can.CanOperationError("failed to send via socket") from error

    def shutdown(self) -> None:
        if self._mirror is not None:
            self._mirror.close()
            self._mirror = None
        super().shutdown()

    def recv_nowait(self) -> can.Message | None:
        """The next frame if one has arrived, else None (no filters are installed on hil's ports)."""
        multicast = self._multicast
        while True:
            try:
                if self.kernel_times and multicast.timestamp_nanosecond:
                    data, ancillary, _, _ = multicast._socket.recvmsg(
                        multicast.max_buffer, multicast.received_ancillary_buffer_size, socket.MSG_DONTWAIT)
                    self.rx_time = _kernel_time(ancillary, multicast.received_timestamp_struct)
                else:
                    data = multicast._socket.recv(multicast.max_buffer, socket.MSG_DONTWAIT)
            except BlockingIOError:
                return None
            except OSError as exc:
                raise can.CanOperationError(f"Failed to receive: {exc}") from exc
            try:
                msg = unpack_message(data, None if self.preserve_timestamps else {"timestamp": time.time()},
                                     check=True)
            except Exception as exc:
                raise can.CanOperationError("could not unpack received message") from exc
            if self._can_protocol is not can.CanProtocol.CAN_FD and msg.is_fd:
                self.fd_dropped += 1  # dropped as python-can does, and the next one taken
                continue
            return msg

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        result = self._multicast.recv(timeout)
        if not result:
            return None, False
        data, _, timestamp = result
        self.rx_time = timestamp
        try:
            msg = unpack_message(data, None if self.preserve_timestamps else {"timestamp": timestamp}, check=True)
        except Exception as exc:
            raise can.CanOperationError("could not unpack received message") from exc
        if self._can_protocol is not can.CanProtocol.CAN_FD and msg.is_fd:
            self.fd_dropped += 1
            return None, False
        return msg, False


def _kernel_time(ancillary: list, layout: str) -> float | None:
    """The SO_TIMESTAMPNS control message of a datagram, in Unix seconds (None without one)."""
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == _udp.SO_TIMESTAMPNS:
            seconds, nanoseconds = struct.unpack(layout, data[:struct.calcsize(layout)])
            return seconds + nanoseconds * 1e-9
    return None
