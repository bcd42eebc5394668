"""Byte links for MAVLink: ``udpin:``, ``udpout:``, ``tcp:``, ``tcpin:`` and ``serial:``, with writes that
never drop silently.

pymavlink's own ``mavudp``/``mavtcp`` writers swallow ``socket.error`` (a full send buffer drops or
truncates frames, see ``notes/dependencies.md`` §4). These transports block until the bytes are handed to
the kernel (bounded by ``write_timeout``) and raise :class:`LinkError` otherwise. Reads never block: the
driver drains what has arrived (``recv``), or waits on ``wait_readable`` for the virtual-time exchange.

Connection strings follow pymavlink's: ``udpin:HOST:PORT`` listens and answers whoever spoke last (the
peer must send first), ``udpout:HOST:PORT`` sends to that address (``udp:`` is ``udpin:``),
``tcp:HOST:PORT`` connects, ``tcpin:HOST:PORT`` accepts one client, ``serial:DEVICE[:BAUD]`` (or a bare
``/dev/...`` path) opens a serial port through pyserial. An empty HOST is loopback (127.0.0.1), never every
interface; ``udpout:`` sends from loopback to a loopback peer (options ``source_address`` and ``source_port``
choose another local address and port).

:class:`MemoryTransport` is the in-process pair the two ends of an emulated device use when both run in one
process in virtual time (chosen by :class:`drivers.mavlink.device.MavlinkLink`, never named in a rig).
"""

from __future__ import annotations

import errno
import ipaddress
import os
import select
import socket
import time
from collections import deque
from typing import Any

Addr = tuple[str, int]


class LinkError(Exception):
    """A link could not be opened or written."""


class Transport:
    #: True when one read returns one datagram (UDP), False for a byte stream (TCP, serial).
    datagram = True
    #: False when nothing more can arrive while we wait (an in-process link: what was sent is already in).
    live = True
    peer: Addr | None = None
    description = ""

    def fileno(self) -> int:
        raise NotImplementedError

    def send(self, buf: bytes) -> bool:
        """Hand ``buf`` to the kernel, blocking if needed. False when there is no peer to send to yet."""
        raise NotImplementedError

    def recv(self) -> tuple[bytes, Addr | None] | None:
        """One datagram (or a chunk of the stream) if something has arrived, else None. Never blocks."""
        raise NotImplementedError

    def wait_readable(self, timeout: float) -> bool:
        try:
            r, _, _ = select.select([self.fileno()], [], [], max(0.0, timeout))
        except (OSError, ValueError):
            return False
        return bool(r)

    def close(self) -> None:
        pass


class MemoryTransport(Transport):
    """One end of a link inside the process: what one end sends, the other receives as it was sent, one
    datagram a send, in order. For two nodes of one process in virtual time, where the steps run one after
    the other on one thread (see :class:`drivers.mavlink.device.MavlinkLink`): no socket, no syscall."""

    live = False

    def __init__(self, description: str):
        self.description = description
        self.inbox: deque[bytes] = deque()
        self.other: MemoryTransport | None = None

    @classmethod
    def pair(cls, a: str, b: str) -> tuple["MemoryTransport", "MemoryTransport"]:
        """Two connected ends, described as ``a`` and ``b``."""
        ta, tb = cls(a), cls(b)
        ta.other, tb.other = tb, ta
        return ta, tb

    def fileno(self) -> int:
        raise LinkError(f"{self.description} has no file descriptor")

    def send(self, buf: bytes) -> bool:
        self.other.inbox.append(buf)  # type: ignore[union-attr]
        return True

    def recv(self) -> tuple[bytes, Addr | None] | None:
        return (self.inbox.popleft(), None) if self.inbox else None

    def wait_readable(self, timeout: float) -> bool:
        return bool(self.inbox)


def _split_hostport(rest: str, what: str) -> Addr:
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit():
        raise LinkError(f"{what}: expected HOST:PORT, got {rest!r}")
    return (host or "127.0.0.1"), int(port)  # no host: loopback (every interface only when asked: 0.0.0.0)


class UdpTransport(Transport):
    """A UDP socket: bound to ``bind`` (or an ephemeral port), sending to ``peer``; ``learn_peer`` makes it
    answer whoever sent last (``udpin:``)."""

    def __init__(self, bind: Addr | None, peer: Addr | None, *, learn_peer: bool, rcvbuf: int = 4 << 20,
                 write_timeout: float = 2.0, broadcast: bool = False):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # No SO_REUSEADDR: on Linux it lets a second socket bind the same UDP port and take its datagrams.
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, rcvbuf)
        except OSError:  # pragma: no cover - capped by the kernel, never fatal
            pass
        if broadcast:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        try:
            if bind is not None:
                self.sock.bind(bind)
        except OSError as exc:
            self.sock.close()
            raise LinkError(f"cannot bind UDP {bind[0]}:{bind[1]}: {exc.strerror or exc}") from None
        self.sock.setblocking(False)  # reads never wait; writes wait for room below (never drop)
        self.write_timeout = write_timeout
        self.retries = 0
        self.peer, self.learn_peer = peer, learn_peer
        self.description = f"udp bound {self.sock.getsockname()[0]}:{self.sock.getsockname()[1]}" + (
            f" -> {peer[0]}:{peer[1]}" if peer else "")

    def fileno(self) -> int:
        return self.sock.fileno()

    def send(self, buf: bytes) -> bool:
        if self.peer is None:
            return False
        deadline = None
        while True:
            try:
                self.sock.sendto(buf, self.peer)
                return True
            except (BlockingIOError, InterruptedError):
                pass
            except OSError as exc:
                if exc.errno not in (errno.ENOBUFS, errno.EAGAIN, errno.ECONNREFUSED):
                    raise LinkError(f"UDP write to {self.peer} failed: {exc.strerror or exc}") from None
            # the send buffer is full: wait for room (bounded), never drop the frame
            self.retries += 1
            now = time.monotonic()
            deadline = deadline or now + self.write_timeout
            if now >= deadline:
                raise LinkError(f"UDP write to {self.peer[0]}:{self.peer[1]} timed out (send buffer full)")
            select.select([], [self.sock], [], min(0.01, deadline - now))

    def recv(self) -> tuple[bytes, Addr | None] | None:
        try:
            data, addr = self.sock.recvfrom(65535, socket.MSG_DONTWAIT)
        except (BlockingIOError, InterruptedError, socket.timeout):
            return None
        except OSError as exc:
            if exc.errno in (errno.ECONNREFUSED, errno.EAGAIN):
                return None
            raise
        if self.learn_peer:
            self.peer = addr
        return data, addr

    def close(self) -> None:
        self.sock.close()


class TcpTransport(Transport):
    datagram = False

    def __init__(self, addr: Addr, *, server: bool, connect_timeout: float = 5.0, write_timeout: float = 2.0):
        self.server, self.addr, self.write_timeout = server, addr, write_timeout
        self.sock: socket.socket | None = None
        self.listener: socket.socket | None = None
        if server:
            self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                self.listener.bind(addr)
            except OSError as exc:
                raise LinkError(f"cannot listen on TCP {addr[0]}:{addr[1]}: {exc.strerror or exc}") from None
            self.listener.listen(1)
            self.listener.setblocking(False)
        else:
            try:
                self.sock = socket.create_connection(addr, timeout=connect_timeout)
            except OSError as exc:
                raise LinkError(f"cannot connect to TCP {addr[0]}:{addr[1]}: {exc.strerror or exc}") from None
            self._configure()
        self.description = f"tcp {'listening on' if server else 'to'} {addr[0]}:{addr[1]}"

    def _configure(self) -> None:
        assert self.sock is not None
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock.settimeout(self.write_timeout)
        self.peer = self.sock.getpeername()

    def _accept(self) -> None:
        if self.sock is None and self.listener is not None:
            try:
                self.sock, _ = self.listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            self._configure()

    def fileno(self) -> int:
        self._accept()
        return (self.sock or self.listener).fileno()  # type: ignore[union-attr]

    def send(self, buf: bytes) -> bool:
        self._accept()
        if self.sock is None:
            return False
        try:
            self.sock.sendall(buf)  # blocks until all bytes are queued (never a silent partial frame)
        except OSError as exc:
            raise LinkError(f"TCP write failed: {exc}") from None
        return True

    def recv(self) -> tuple[bytes, Addr | None] | None:
        self._accept()
        if self.sock is None:
            return None
        try:
            data = self.sock.recv(65536, socket.MSG_DONTWAIT)
        except (BlockingIOError, InterruptedError, socket.timeout):
            return None
        if not data:
            raise LinkError("TCP peer closed the connection")
        return data, self.peer

    def close(self) -> None:
        for s in (self.sock, self.listener):
            if s is not None:
                s.close()


class SerialTransport(Transport):
    """A serial line (a USB autopilot, a telemetry radio, a pseudo-terminal) through pyserial: raw mode (no
    echo, no line discipline, 8N1, no flow control), the baud rate set, opened exclusively (a second program on
    the same port would take half its bytes). Reads return whatever the line holds, never blocking: MAVLink's
    framing across reads is pymavlink's (a byte stream, :attr:`datagram` False). A line that goes away (the
    adapter unplugged, the other end of a pty closed) raises :class:`LinkError` naming the device."""

    datagram = False

    def __init__(self, device: str, baud: int, **kwargs: Any):
        try:
            import serial  # pyserial
        except ImportError:
            raise LinkError("serial links need pyserial: pip install pyserial") from None
        self.device = device
        try:
            # pyserial puts the tty in raw mode (termios: ICANON, ECHO, ISIG, OPOST, IXON ... off; CS8, CLOCAL)
            self.port = serial.Serial(device, baudrate=baud, timeout=0, write_timeout=kwargs.pop("write_timeout", 2.0),
                                      exclusive=True, **kwargs)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LinkError(f"cannot open serial port {device} at {baud} baud: {exc}") from None
        self._fd = self.port.fileno()
        self._poll = select.poll()
        self._poll.register(self._fd, select.POLLIN | select.POLLPRI | select.POLLHUP | select.POLLERR)
        self.description = f"serial {device} at {baud} baud"

    def fileno(self) -> int:
        return self._fd

    def _gone(self, why: str) -> LinkError:
        return LinkError(f"serial device {self.device} is gone ({why}: unplugged, or the other end of the line "
                         "closed)")

    def send(self, buf: bytes) -> bool:
        try:
            n = self.port.write(buf)  # loops over partial writes until write_timeout
        except Exception as exc:
            if getattr(exc, "errno", None) == errno.EIO or "Input/output error" in str(exc):
                raise self._gone("write: input/output error") from None
            raise LinkError(f"serial write to {self.device} failed: {exc}") from None
        if n != len(buf):
            raise LinkError(f"serial write to {self.device} wrote {n} of {len(buf)} bytes")
        return True

    def recv(self) -> tuple[bytes, Addr | None] | None:
        # A raw tty with VMIN=VTIME=0 reads 0 bytes both when it is empty and when it hung up: poll tells them apart.
        if not self._poll.poll(0):
            return None
        try:
            data = os.read(self._fd, 65536)  # non-blocking (pyserial opens the port O_NONBLOCK)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError as exc:
            raise self._gone(f"read: {exc.strerror or exc}") from None
        if not data:  # readable (or hung up) with nothing to read
            raise self._gone("hung up")
        return data, None

    def close(self) -> None:
        try:
            self.port.close()
        except Exception:  # a vanished device may refuse even that
            pass


def open_link(connection: str, *, baud: int = 57600, options: dict[str, Any] | None = None) -> Transport:
    """Open a connection string (see the module docstring)."""
    options = dict(options or {})
    scheme, sep, rest = connection.partition(":")
    if not sep or scheme.startswith("/"):
        scheme, rest = "serial", connection
    scheme = scheme.lower()
    if scheme in ("udpin", "udp"):
        return UdpTransport(_split_hostport(rest, connection), None, learn_peer=True)
    if scheme == "udpout":
        peer = _split_hostport(rest, connection)
        # send from loopback to a loopback peer; elsewhere from the address the rig names (default: any)
        default = "127.0.0.1" if is_loopback(peer[0]) else "0.0.0.0"
        bind = (str(options.get("source_address") or default), int(options.get("source_port") or 0))
        return UdpTransport(bind, peer, learn_peer=False, broadcast=peer[0].endswith(".255"))
    if scheme == "tcp":
        return TcpTransport(_split_hostport(rest, connection), server=False)
    if scheme == "tcpin":
        return TcpTransport(_split_hostport(rest, connection), server=True)
    if scheme == "serial":
        device, sep, b = rest.rpartition(":")
        if sep and b.isdigit():
            rest, baud = device, int(b)
        return SerialTransport(rest, int(options.get("baud", baud)))
    raise LinkError(f"unknown MAVLink connection {connection!r}: expected udpin:, udpout:, tcp:, tcpin: or serial:")


def is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


def wall_signing_timestamp() -> int:
    """MAVLink 2 signing timestamp (10 µs units since 2015-01-01) from the wall clock, for real-time links."""
    return int((time.time() - 1420070400) * 100_000)
