"""Zenoh sessions that are safe on a shared machine: loopback only, multicast scouting off.

A multi-host rig passes ``connect``/``listen`` endpoints (a router's address, TLS endpoints and their
certificates through ``extra``); ``hil router`` starts a router.
"""

from __future__ import annotations

import json
import socket
from contextlib import contextmanager
from typing import Any, Iterator

import msgspec
import zenoh


class BusConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """How a run reaches Zenoh. The defaults keep a run to itself on this machine."""

    mode: str = "peer"
    #: Endpoints this session listens on. Default: one ephemeral TCP port on loopback.
    listen: list[str] = msgspec.field(default_factory=lambda: ["tcp/127.0.0.1:0"])
    connect: list[str] = []
    #: Extra Zenoh configuration as path -> JSON value, e.g. {"transport/link/tls/root_ca_certificate": "ca.pem"}.
    extra: dict[str, Any] = {}


def free_tcp_endpoint(host: str = "127.0.0.1") -> str:
    """A TCP endpoint on a port that was free a moment ago (so that child processes can be told where to connect)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return f"tcp/{host}:{s.getsockname()[1]}"


def make_config(cfg: BusConfig) -> zenoh.Config:
    if cfg.mode not in ("peer", "client", "router"):
        raise ValueError(f"bus mode must be peer, client or router, not {cfg.mode!r}")
    z = zenoh.Config()
    z.insert_json5("mode", json.dumps(cfg.mode))
    z.insert_json5("listen/endpoints", json.dumps(cfg.listen))
    z.insert_json5("connect/endpoints", json.dumps(cfg.connect))
    z.insert_json5("scouting/multicast/enabled", "false")
    # Runs on one machine must never find each other by gossip either, unless they share a router.
    z.insert_json5("scouting/gossip/enabled", "false" if not cfg.connect else "true")
    for path, value in cfg.extra.items():
        z.insert_json5(path, json.dumps(value))
    return z


@contextmanager
def open_session(cfg: BusConfig | None = None) -> Iterator[zenoh.Session]:
    """Open a session and always close it: a Zenoh process with a callback subscriber never exits otherwise."""
    session = zenoh.open(make_config(cfg or BusConfig()))
    try:
        yield session
    finally:
        session.close()
