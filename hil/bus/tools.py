"""Live introspection of a run's bus: ``hil bus echo``, ``hil bus hz``, and ``hil router``."""

from __future__ import annotations

import collections
import sys
import threading
import time

import msgspec
import zenoh
from rich.console import Console

from hil.bus.auth import RunSecret
from hil.bus.header import Header
from hil.bus.session import BusConfig, make_config, open_session

DEFAULT_ROUTER = "tcp/127.0.0.1:7887"


def _config(connect: list[str], secret: str | None = None) -> BusConfig:
    # With no endpoint given, look for a local router on hil's default port.
    extra = RunSecret.read(secret).client() if secret else {}
    return BusConfig(mode="client", listen=[], connect=connect or [DEFAULT_ROUTER], extra=extra)


def _describe(sample) -> str:
    header = ""
    if sample.attachment is not None:
        try:
            h = Header.unpack(sample.attachment.to_bytes())
            header = f" t={h.t_ns / 1e9:.6f}s seq={h.seq} src={h.source}"
        except ValueError:
            header = " (no hil header)"
    return f"{sample.key_expr}{header} {sample.payload.to_string()}"


def echo(key: str, *, connect: list[str], count: int = 0, duration: float = 0.0, console: Console,
         secret: str | None = None) -> int:
    """Print every sample on ``key`` until ``count`` samples or ``duration`` seconds (0: until Ctrl-C)."""
    seen = 0
    with open_session(_config(connect, secret)) as s:
        sub = s.declare_subscriber(key, zenoh.handlers.FifoChannel(4096))
        # On stderr, so stdout stays the samples alone: a script can wait for it before it publishes.
        print(f"hil bus echo: listening on {key}", file=sys.stderr, flush=True)
        end = time.monotonic() + duration if duration else None
        try:
            while end is None or time.monotonic() < end:
                sample = sub.try_recv()
                if sample is None:
                    time.sleep(0.01)
                    continue
                console.print(_describe(sample), markup=False, highlight=False)
                seen += 1
                if count and seen >= count:
                    break
        except KeyboardInterrupt:
            pass
        sub.undeclare()
    return 0 if seen or not count else 1


def hz(key: str, *, connect: list[str], count: int = 0, duration: float = 0.0, console: Console,
       secret: str | None = None) -> int:
    """Print the rate of each key matching ``key`` once a second (wall clock), like ``ros2 topic hz``."""
    counts: collections.Counter = collections.Counter()
    lock = threading.Lock()

    def on_sample(sample) -> None:
        with lock:
            counts[str(sample.key_expr)] += 1

    with open_session(_config(connect, secret)) as s:
        sub = s.declare_subscriber(key, on_sample)
        start = last = time.monotonic()
        total = 0
        try:
            while not duration or time.monotonic() - start < duration:
                time.sleep(1.0)
                now = time.monotonic()
                with lock:
                    snapshot, counts = dict(counts), collections.Counter()
                for k, n in sorted(snapshot.items()):
                    console.print(f"{k}: {n / (now - last):.1f} Hz", markup=False, highlight=False)
                    total += n
                last = now
                if count and total >= count:
                    break
        except KeyboardInterrupt:
            pass
        sub.undeclare()
    return 0


def load_bus(path: str) -> BusConfig:
    """A bus configuration file: YAML (or JSON) shaped like a scenario's ``bus:`` section."""
    from ruamel.yaml import YAML

    with open(path) as f:
        doc = YAML(typ="safe", pure=True).load(f) or {}
    try:
        return msgspec.convert(doc, BusConfig)
    except msgspec.ValidationError as exc:
        raise ValueError(f"{path}: {exc}") from None


def router(listen: list[str], *, console: Console, config: str | None = None) -> int:
    """A Zenoh router for multi-host rigs (TLS, authentication and access control from ``config``); runs
    until Ctrl-C or SIGTERM."""
    import signal

    base = load_bus(config) if config else BusConfig(listen=[])
    cfg = msgspec.structs.replace(base, mode="router", listen=listen or base.listen or [DEFAULT_ROUTER])
    signal.signal(signal.SIGTERM, signal.default_int_handler)  # a service manager's stop: close cleanly
    try:
        session = zenoh.open(make_config(cfg))
    except zenoh.ZError as exc:  # a taken port, a missing certificate, a bad access_control block
        console.print(f"hil router: cannot start: {exc}", markup=False, highlight=False)
        return 3
    try:
        console.print(f"hil router listening on {', '.join(cfg.listen)} (Ctrl-C stops)", markup=False, highlight=False)
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        session.close()
    return 0
