"""Same-host socket links for frames: the runner's own node processes exchange their frames over Unix-domain
stream sockets, not Zenoh (``HIL_NODE_LINKS=unix``, the default where usable; ``router`` opts out).

In lockstep across two processes a step waits on one frame each way; through Zenoh each frame costs a put
that hands it to Zenoh's sending thread and a receiving thread that hands it on to the main thread (the
GIL, two wake-ups), ~100 CPU µs a round trip per process (``bench/bench_hop.py``). Over a socket the main
thread writes the frame itself and the consumer's main thread, blocked in ``poll``, reads it: no thread
hop. Vector SIL Kit links the participants of one host the same way (local domain sockets).

What goes where. Each node process has one socket to the runner and one to each node process it exchanges
frames with (``direct.linked``); it writes its frames (the same bytes as the Zenoh payload: the recording
does not change) to the runner, which records them, judges stalls and names lost processes, and to each
process that reads them (``readers``). Everything else stays on Zenoh: the runner's word (``@ctl``),
liveliness, status, the per-port keys for ``hil bus echo``, nodes on other hosts. A Zenoh sample for the
main thread wakes its ``poll`` through a pipe (``wake_fd``).

Frames are length-prefixed (4 bytes, little-endian): any size, never dropped. What a full socket does not
take is kept, in order, and written as it drains (at every look at the sockets): no process ever blocks
writing, so two processes writing to each other cannot deadlock, nor the runner hang on a frozen reader. A
socket's end of file is a lost process: the runner names it (as it names a process that left the bus); a
node process that loses the runner ends its run (``RunLost``).

Set-up: the runner makes a private directory (mode 0700) with one socket path per process (written in
the plan); every process listens on its own path, connects to the runner and to the linked processes
whose names sort before its own (retrying until they listen), and accepts the rest. A connection starts
with a hello, the connecting process's name tagged with the run's secret for the listener's path: a
stranger (or a process of another run) is refused. Once every process is connected the runner removes the
directory (a connected socket outlives its path): a runner killed mid-run leaves nothing in ``/tmp``.
"""

from __future__ import annotations

import collections
import os
import select
import socket
import struct
import tempfile
import threading
import time
from typing import Iterator

from hil.bus.auth import FrameSigner
from hil.engine import direct
from hil.engine.remote import _proc_key
from hil.engine.system import System

MODE = "unix"
#: A frame's length, before its bytes.
HEADER = struct.Struct("<I")
#: Bytes read from a socket at a time (a frame may span several reads).
READ_BYTES = 1 << 18
#: How often a connection to a process that does not listen yet is tried again.
RETRY_S = 0.005
_TAG = len(FrameSigner(b"").tag("", b""))  # bytes of a hello's tag


def usable(endpoint: str, connect: list[str], extra: dict, external: set[str]) -> bool:
    """Where direct links could be used (``direct.usable``) and ``HIL_NODE_LINKS=unix`` asks for sockets."""
    return direct.usable(endpoint, connect, extra, external, mode=MODE)


def sources(system: System, process: str) -> set[str]:
    """The processes whose frames ``process`` reads: they feed one of its nodes or share a device with one
    (the runner's process among them when the timeline feeds a node here)."""
    proc = {m.name: m.process for m in system.members}
    out = {proc[w.source_node] for w in system.wires if proc[w.node] == process and proc[w.source_node] != process}
    mine = {dev for m in system.members if m.process == process for dev in m.exchanges}
    out |= {m.process for m in system.members if m.process != process and mine.intersection(m.exchanges)}
    return out


def readers(system: System, process: str) -> set[str]:
    """The node processes that read ``process``'s frames (the runner reads every node process's besides)."""
    return {p for p in system.processes() if p != process and process in sources(system, p)}


def paths(runner: str, groups: list[str]) -> tuple[str, dict[str, str]]:
    """A private directory and the socket path of every process in it (the runner's as ``runner``)."""
    # (mode 0700: only this user reaches the sockets; a socket's path has at most ~107 bytes)
    where = tempfile.mkdtemp(prefix="hil-sock-", dir=None if len(tempfile.gettempdir()) < 80 else "/tmp")
    return where, {p: os.path.join(where, str(i)) for i, p in enumerate([runner, *groups])}


def listen(path: str) -> socket.socket:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.bind(path)
    sock.listen(64)
    return sock


def _hello_key(path: str) -> str:
    return f"hil/socket-hello/{path}"


def hello(signer: FrameSigner, name: str, path: str) -> bytes:
    """What a process says first on a connection to ``path``: its name, tagged with the run's secret."""
    body = name.encode()
    return HEADER.pack(len(body)) + body + signer.tag(_hello_key(path), body)


def read_hello(sock: socket.socket, signer: FrameSigner, path: str, timeout_s: float) -> str | None:
    """The name a connection to ``path`` gives, or None if its hello is missing or not the run's."""
    sock.settimeout(timeout_s)
    try:
        head = _read_exactly(sock, HEADER.size)
        body = _read_exactly(sock, HEADER.unpack(head)[0]) if head is not None else None
        tag = _read_exactly(sock, _TAG) if body is not None else None
    except OSError:
        return None
    if tag is None or not signer.verify(_hello_key(path), body, tag):
        return None
    return body.decode(errors="replace")


def _read_exactly(sock: socket.socket, n: int) -> bytes | None:
    out = bytearray()
    while len(out) < n:
        data = sock.recv(n - len(out))
        if not data:
            return None
        out += data
    return bytes(out)


def connect(path: str, deadline: float) -> socket.socket:
    """A connection to the process listening on ``path``, tried until ``deadline`` (monotonic s)."""
    while True:
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            sock.connect(path)
            return sock
        except (FileNotFoundError, ConnectionRefusedError):
            sock.close()
            if time.monotonic() > deadline:
                raise TimeoutError(f"nobody listens on {path}") from None
            time.sleep(RETRY_S)


class _Conn:
    __slots__ = ("sock", "fd", "key", "buf", "out")

    def __init__(self, sock: socket.socket, key: str):
        sock.setblocking(False)
        self.sock, self.fd, self.key, self.buf = sock, sock.fileno(), key, bytearray()
        self.out = bytearray()  # written, not yet taken by the socket


class FrameSockets:
    """This process's frame sockets: ``send`` writes a frame to each reader, ``wait`` blocks until something
    comes in (or ``wake_fd`` is written), ``take`` gives the frames read, as (process key, payload)."""

    def __init__(self, wake: bool = False):
        self._conns: dict[int, _Conn] = {}
        self._to: list[_Conn] = []
        self._poll = select.poll()
        self._ready: collections.deque[tuple[str, bytes]] = collections.deque()
        self._pending = 0  # connections with output kept back
        self._lock = threading.Lock()  # the main thread and the long-step flusher both send
        #: The processes (keys) whose socket closed.
        self.lost: set[str] = set()
        self.wake_fd = -1
        self._wake_r = -1
        if wake:
            self._wake_r, self.wake_fd = os.pipe()
            os.set_blocking(self._wake_r, False)
            os.set_blocking(self.wake_fd, False)
            self._poll.register(self._wake_r, select.POLLIN)

    def add(self, sock: socket.socket, key: str, reads_mine: bool) -> None:
        """A connection to process ``key`` (``_proc_key``); ``reads_mine``: it reads this process's frames."""
        conn = _Conn(sock, key)
        self._conns[conn.fd] = conn
        self._poll.register(conn.fd, select.POLLIN)
        if reads_mine:
            self._to.append(conn)

    @property
    def holding(self) -> bool:
        """Whether output waits for a socket to drain (it goes at the next ``wait`` or ``take``)."""
        return self._pending > 0

    @property
    def keys(self) -> set[str]:
        return {c.key for c in self._conns.values()}

    # -- out ------------------------------------------------------------------------------------------
    def send(self, payload: bytes) -> None:
        """``payload`` to every reader, whole (what a full socket does not take now follows as it drains)."""
        data = HEADER.pack(len(payload)) + payload
        with self._lock:
            for conn in self._to:
                if conn.key not in self.lost:
                    self._write(conn, data)

    def _write(self, conn: _Conn, data: bytes) -> None:
        if conn.out:  # (behind what waits already)
            conn.out += data
            return
        try:
            sent = conn.sock.send(data)
        except BlockingIOError:
            sent = 0
        except OSError:  # (broken pipe, reset: it died; the runner names it)
            self._gone(conn)
            return
        if sent < len(data):  # the rest when the socket drains: ``poll`` says when
            conn.out += memoryview(data)[sent:]
            self._pending += 1
            self._poll.modify(conn.fd, select.POLLIN | select.POLLOUT)

    def _flush(self, conn: _Conn) -> None:
        try:
            sent = conn.sock.send(conn.out)
        except BlockingIOError:
            return
        except OSError:
            self._gone(conn)
            return
        del conn.out[:sent]
        if not conn.out:
            self._pending -= 1
            self._poll.modify(conn.fd, select.POLLIN)

    # -- in -------------------------------------------------------------------------------------------
    def wait(self, timeout_s: float) -> None:
        """Block until a socket has something (read it), the wake pipe is written or output kept back can be
        written (write it), at most ``timeout_s``."""
        self._pump(self._poll.poll(timeout_s * 1e3))

    def take(self) -> Iterator[tuple[str, bytes]]:
        """The frames that came in (without blocking), in order per process."""
        if not self._ready or self._pending:
            self._pump(self._poll.poll(0))
        ready = self._ready
        while ready:
            yield ready.popleft()

    def _pump(self, events: list[tuple[int, int]]) -> None:
        if not events:
            return
        with self._lock:
            for fd, ev in events:
                conn = self._conns.get(fd)
                if conn is not None:
                    if ev & select.POLLOUT and conn.out:
                        self._flush(conn)
                    if ev & ~select.POLLOUT:
                        self._read(conn)
                elif fd == self._wake_r:
                    try:
                        os.read(fd, 4096)
                    except BlockingIOError:
                        pass

    def _read(self, conn: _Conn) -> None:
        if conn.key in self.lost:
            return
        while True:
            try:
                data = conn.sock.recv(READ_BYTES)
            except BlockingIOError:
                break
            except OSError:
                data = b""
            if not data:
                self._gone(conn)
                break
            buf = conn.buf
            buf += data
            pos, size = 0, len(buf)
            while size - pos >= 4:
                n = HEADER.unpack_from(buf, pos)[0]
                if size - pos - 4 < n:
                    break
                self._ready.append((conn.key, bytes(buf[pos + 4:pos + 4 + n])))
                pos += 4 + n
            del buf[:pos]
            if len(data) < READ_BYTES:  # (the socket is empty: spare the call that would say so)
                break

    def _gone(self, conn: _Conn) -> None:
        if conn.out:
            conn.out.clear()
            self._pending -= 1
        self.lost.add(conn.key)
        try:
            self._poll.unregister(conn.fd)
        except KeyError:
            pass

    def close(self) -> None:
        for conn in self._conns.values():
            conn.sock.close()
        self._conns = {}
        self._to = []
        for fd in (self._wake_r, self.wake_fd):
            if fd >= 0:
                os.close(fd)
        self._wake_r = self.wake_fd = -1


def join(system: System, process: str, where: dict[str, str], signer: FrameSigner, timeout_s: float) -> FrameSockets:
    """(A node process) Its sockets to the runner and to every linked process, once all are connected; raises
    ``TimeoutError`` if one is not within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    runner = next(p for p in where if p.startswith("@"))  # (the runner's process: ``_proc_key``)
    mine, linked = readers(system, process) | {runner}, direct.linked(system, process)
    later = {p for p in linked if p > process}
    listener = listen(where[process]) if later else None
    out = FrameSockets(wake=True)
    try:
        for p in [runner, *sorted(q for q in linked if q < process)]:
            sock = connect(where[p], deadline)
            sock.sendall(hello(signer, process, where[p]))
            out.add(sock, _proc_key(p), p in mine)
        while later:
            listener.settimeout(max(0.01, deadline - time.monotonic()))
            try:
                sock, _ = listener.accept()
            except TimeoutError:
                raise TimeoutError(f"no socket from node process(es) {', '.join(sorted(later))}") from None
            name = read_hello(sock, signer, where[process], max(0.01, deadline - time.monotonic()))
            if name not in later:  # a stranger, or a process of another run
                sock.close()
                continue
            later.discard(name)
            out.add(sock, _proc_key(name), name in mine)
    except BaseException:
        out.close()
        raise
    finally:
        if listener is not None:
            listener.close()
    return out


class Acceptor:
    """(The runner) Its listening socket: the node processes' connections, taken as they come."""

    def __init__(self, system: System, path: str, signer: FrameSigner, groups: list[str]):
        self.system, self.path, self.signer = system, path, signer
        self.waiting = set(groups)  # node processes not connected yet
        self._mine = {p for p in groups if any(q.startswith("@") for q in sources(system, p))}
        self._listener = listen(path)
        self._listener.setblocking(False)

    def accept(self, into: FrameSockets) -> None:
        """Every connection pending now, each checked by its hello."""
        while self.waiting:
            try:
                sock, _ = self._listener.accept()
            except BlockingIOError:
                return
            name = read_hello(sock, self.signer, self.path, 1.0)
            if name not in self.waiting:
                sock.close()
                continue
            self.waiting.discard(name)
            into.add(sock, _proc_key(name), name in self._mine)

    def close(self) -> None:
        self._listener.close()
