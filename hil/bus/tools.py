"""Live introspection of a run's bus: ``hil bus echo``, ``hil bus hz``, and ``hil router``."""

from __future__ import annotations

import collections
import threading
import time

import zenoh
from rich.console import Console

from hil.bus.header import Header
from hil.bus.session import BusConfig, open_session

DEFAULT_ROUTER = "tcp/127.0.0.1:7887"


def _config(connect: list[str]) -> BusConfig:
    # With no endpoint given, look for a local router on hil's default port.
    return BusConfig(mode="client", listen=[], connect=connect or [DEFAULT_ROUTER])


def _describe(sample) -> str:
    header = ""
    if sample.attachment is not None:
        try:
            h = Header.unpack(sample.attachment.to_bytes())
            header = f" t={h.t_ns / 1e9:.6f}s seq={h.seq} src={h.source}"
        except ValueError:
            header = " (no hil header)"
    return f"{sample.key_expr}{header} {sample.payload.to_string()}"


def echo(key: str, *, connect: list[str], count: int = 0, duration: float = 0.0, console: Console) -> int:
    """Print every sample on ``key`` until ``count`` samples or ``duration`` seconds (0: until Ctrl-C)."""
    seen = 0
    with open_session(_config(connect)) as s:
        sub = s.declare_subscriber(key, zenoh.handlers.FifoChannel(4096))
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


def hz(key: str, *, connect: list[str], count: int = 0, duration: float = 0.0, console: Console) -> int:
    """Print the rate of each key matching ``key`` once a second (wall clock), like ``ros2 topic hz``."""
    counts: collections.Counter = collections.Counter()
    lock = threading.Lock()

    def on_sample(sample) -> None:
        with lock:
            counts[str(sample.key_expr)] += 1

    with open_session(_config(connect)) as s:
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


def router(listen: list[str], *, console: Console) -> int:
    """A Zenoh router for multi-host rigs; runs until Ctrl-C."""
    cfg = BusConfig(mode="router", listen=listen or [DEFAULT_ROUTER])
    with open_session(cfg):
        console.print(f"hil router listening on {', '.join(cfg.listen)} (Ctrl-C stops)")
        try:
            threading.Event().wait()
        except KeyboardInterrupt:
            pass
    return 0
