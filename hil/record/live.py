"""A run, or a recording, served live over the Foxglove WebSocket protocol (foxglove-sdk's server).

A live run's server sits on the recorder's own Foxglove context: every recorded channel reaches it with the
recording's JSON schema, its metadata (node, port, unit) and log time = simulated time, written when the
recorder writes (virtual time: at each 100 ms chunk of simulated time; real time: at every flush). With no
client subscribed the server is one more sink the SDK filters out, so a run costs what it costs without it.
The server never makes the loop wait: a slow client's outgoing queue (``BACKLOG`` messages) drops its
oldest data messages, and each time a client's queue overflows is counted (the SDK says so in its log,
not how many it dropped; see ``overflows``).

Loopback by default; port 0 lets the OS choose, and ``url`` says which it chose. Foxglove layouts for the
default scenario and the X3D ship beside this module (``layouts/``, see ``layout_path``).
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import foxglove
from foxglove.websocket import Capability, ChannelView, Client, ServerListener

#: Data messages queued per client before the oldest are dropped (the SDK's default).
BACKLOG = 1024
DEFAULT_ADDRESS = "127.0.0.1:0"
#: How long closing waits for clients to leave before the run ends without them (wall seconds).
CLOSE_WAIT_S = 2.0


def layout_path(name: str) -> Path:
    """A Foxglove layout hil ships (``motor_speed_pid``, ``x3d``): import it in Foxglove (Layouts -> Import)."""
    return Path(__file__).with_name("layouts") / f"{name}.json"


class LiveError(ValueError):
    """A live-view address that cannot be used."""


def parse_address(text: str | None) -> tuple[str, int]:
    """``HOST:PORT``, ``:PORT``, ``PORT`` or ``HOST`` -> (host, port); the host defaults to loopback, the port
    to 0 (the OS chooses)."""
    text = (text or DEFAULT_ADDRESS).strip()
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = ("", text) if text.isdigit() else (text, "0")
    host = host.strip("[]") or "127.0.0.1"
    try:
        number = int(port or 0)
    except ValueError:
        raise LiveError(f"live view address {text!r}: the port must be a number (HOST:PORT)") from None
    if not 0 <= number <= 65535:
        raise LiveError(f"live view address {text!r}: port {number} is outside 0-65535")
    return host, number


class _Overflows(logging.Handler):
    """Counts the SDK's "outbox for client ... full" events (one each time a slow client's queue overflows)."""

    def __init__(self):
        super().__init__(logging.INFO)
        self.count = 0

    def emit(self, record: logging.LogRecord) -> None:
        if "full" in record.getMessage():
            self.count += 1


_overflows = _Overflows()
_logging_on = False


def _count_overflows() -> None:
    """Route the SDK's log into Python once a process, to count overflows; nothing of it is printed."""
    global _logging_on
    if _logging_on:
        return
    _logging_on = True
    sdk = logging.getLogger("foxglove")
    sdk.propagate = False  # its INFO lines (client connected ...) stay out of the run's output
    sdk.setLevel(logging.INFO)
    lossy = logging.getLogger("foxglove.websocket.connected_client.send_lossy")
    lossy.addHandler(_overflows)
    if not sdk.handlers:
        sdk.addHandler(logging.NullHandler())
    foxglove.set_log_level(logging.INFO)


class _Subscriptions(ServerListener):
    """Which clients are subscribed to what; wakes ``wait_for_subscriber``."""

    def __init__(self, playback=None):
        self.clients: set[int] = set()
        self.subscriptions = 0
        self.subscribed = threading.Event()
        self._playback = playback

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.clients.add(client.id)
        self.subscriptions += 1
        self.subscribed.set()

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self.subscriptions = max(0, self.subscriptions - 1)

    def on_playback_control_request(self, request):
        return self._playback(request) if self._playback is not None else None


class LiveServer:
    """A Foxglove WebSocket server on ``context`` (the recorder's, or a replay's own)."""

    def __init__(self, context: foxglove.Context, address: str | None = None, *, name: str = "hil",
                 playback_range: tuple[int, int] | None = None, playback=None,
                 tls: tuple[bytes, bytes] | None = None):
        """``tls``: (PEM certificate, PEM PKCS#8 key): the server then accepts wss:// only."""
        host, port = parse_address(address)
        _count_overflows()
        self._overflows0 = _overflows.count
        self.listener = _Subscriptions(playback)
        caps = [Capability.Time]
        try:
            self.server = foxglove.start_server(
                name=name, host=host, port=port, context=context, capabilities=caps,
                server_listener=self.listener, supported_encodings=["json"], playback_time_range=playback_range,
                message_backlog_size=BACKLOG, tls_cert=tls[0] if tls else None, tls_key=tls[1] if tls else None)
        except (RuntimeError, ValueError) as exc:  # the address is taken or cannot be bound, a bad certificate
            raise LiveError(f"live view: cannot listen on {host}:{port}: {exc}") from None
        self.tls = tls is not None
        self.host = host
        self.port = self.server.port
        self._closed = False
        self.waited_s = 0.0

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{'wss' if self.tls else 'ws'}://{host}:{self.port}"

    @property
    def loopback(self) -> bool:
        return self.host in ("127.0.0.1", "localhost", "::1") or self.host.startswith("127.")

    @property
    def clients(self) -> int:
        """Clients that subscribed to something during the run."""
        return len(self.listener.clients)

    @property
    def overflows(self) -> int:
        """How many times a client's queue overflowed (its oldest messages dropped) since this server started."""
        return _overflows.count - self._overflows0

    def wait_for_subscriber(self, timeout_s: float) -> bool:
        """Block up to ``timeout_s`` wall seconds for a client's first subscription (before the run starts);
        ``waited_s`` adds the time it took."""
        t0 = time.perf_counter()
        try:
            return self.listener.subscribed.wait(timeout_s) if timeout_s > 0 else self.listener.subscribed.is_set()
        finally:
            self.waited_s += time.perf_counter() - t0

    def time(self, t_ns: int) -> None:
        """The server's current time (the Time capability): simulated time."""
        self.server.broadcast_time(t_ns)

    def summary(self) -> str:
        dropped = (f"; a client's queue overflowed {self.overflows} times (its oldest messages dropped)"
                   if self.overflows else "; nothing dropped")
        return f"live view {self.url}: {self.clients} client(s){dropped}"

    def close(self) -> None:
        """Stop the server. The SDK's stop waits for every client to say goodbye, and a client that stopped
        reading never does (it would hold the finished run for as long as its keepalive lets it live): the
        stop gets ``CLOSE_WAIT_S`` and is then left to finish on its own thread while the run ends."""
        if not self._closed:
            self._closed = True
            stopping = threading.Thread(target=self.server.stop, name="hil-live-stop", daemon=True)
            stopping.start()
            stopping.join(CLOSE_WAIT_S)
