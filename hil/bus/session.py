"""Zenoh sessions that are safe on a shared machine: loopback only, multicast scouting off.

A multi-host rig passes ``connect``/``listen`` endpoints (a router's address, TLS endpoints and their
certificates through ``extra``); ``hil router`` starts a router. In a multi-process run every process gets
the same transport settings (``process_bus``): TLS, mTLS, user/password and access control apply to all of
them alike, and the run's secret (``hil.bus.auth``) authenticates them unless the scenario's own settings do.
"""

from __future__ import annotations

import ipaddress
import json
import os
import re
import socket
from contextlib import contextmanager
from typing import Any, Iterator

import msgspec
import zenoh

from hil.bus.auth import USRPWD, RunSecret, configures_auth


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
    v6 = ":" in host
    with socket.socket(socket.AF_INET6 if v6 else socket.AF_INET) as s:
        s.bind((host, 0))
        return f"tcp/[{host}]:{s.getsockname()[1]}" if v6 else f"tcp/{host}:{s.getsockname()[1]}"


def free_endpoint(template: str) -> str:
    """``template`` (``tcp/127.0.0.1:0``, ``tls/10.0.0.2:0``) with its port 0 replaced by a port that was free a
    moment ago; the protocol and host stay (a TLS listener stays TLS)."""
    m = re.fullmatch(r"(\w+)/(.+):0", template)
    if m is None:
        return template
    proto, host = m.groups()
    return free_tcp_endpoint(host.strip("[]")).replace("tcp/", f"{proto}/", 1)


def is_local_endpoint(endpoint: str) -> bool:
    """Whether only this machine's processes can reach a Zenoh endpoint: a loopback address or a unix socket."""
    proto, _, address = endpoint.partition("#")[0].partition("?")[0].partition("/")
    if proto.startswith("unixsock"):
        return True
    host = address.rsplit(":", 1)[0].strip("[]")
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


def guard_listener(bus: BusConfig, secret_file: str) -> tuple[BusConfig, bool]:
    """The session of a run in one process, as it listens. A loopback listener serves this machine only, as
    ``hil bus echo`` expects; one that other hosts reach (``bus.listen: [tcp/0.0.0.0:7447]``) would serve
    every sample to anyone, so unless the scenario authenticates sessions itself, clients must present a
    secret made for the run: written to ``secret_file`` (mode 0600, a Zenoh user/password dictionary) and
    passed as ``hil bus echo --secret``. True if it did so."""
    if all(is_local_endpoint(e) for e in bus.listen) or configures_auth(bus.extra):
        return bus, False
    RunSecret.new().write(secret_file)
    return msgspec.structs.replace(bus, extra={**bus.extra, f"{USRPWD}/dictionary_file": secret_file}), True


#: Zenoh's setting of how long a link may stay silent before its peer drops it (10 s unless set).
LEASE = "transport/link/tx/lease"


#: ``1``: every process of a multi-process run on Zenoh's low-latency unicast transport (``LOWLATENCY``), unless
#: the scenario sets ``transport/unicast/...`` itself. Opt-in: it has no fragmentation, so a message larger
#: than a batch (64 KiB) is dropped without a word (measured, eclipse-zenoh 1.10.2: a 60,000 B put never
#: arrived), and it has no priorities (``qos`` off). Both ends of a link must ask for it, else the link is
#: Zenoh's usual one.
LOWLATENCY_ENV = "HIL_ZENOH_LOWLATENCY"
UNICAST = "transport/unicast/"
LOWLATENCY = {"transport/unicast/lowlatency": True, "transport/unicast/qos/enabled": False}


def process_bus(bus: BusConfig, secret: RunSecret, *, mode: str, listen: list[str], connect: list[str],
                to_runner: bool, dictionary_file: str | None = None, lease_s: float | None = None) -> BusConfig:
    """The session of one process of a multi-process run: the scenario's Zenoh settings as they are, plus,
    unless the scenario authenticates sessions itself, the run's secret — checked against ``dictionary_file``
    when accepting (the runner), presented only when connecting ``to_runner``: Zenoh refuses a session that
    presents a user/password to a router that has none configured (measured, eclipse-zenoh 1.10), so a rig
    through a router of its own uses that router's authentication (and the frames' tags still hold).
    ``lease_s``: the lease this session announces (its peers drop its link after that long without a word
    from it), unless the scenario sets one."""
    extra = dict(bus.extra)
    if os.environ.get(LOWLATENCY_ENV, "0") == "1" and not any(k.startswith(UNICAST) for k in extra):
        extra.update(LOWLATENCY)
    if lease_s is not None and LEASE not in extra:  # (the scenario's own lease wins)
        extra[LEASE] = max(2000, round(lease_s * 1000))  # (at least 2 s: a busy machine is no lost link)
    if not configures_auth(extra):
        if to_runner:
            extra.update(secret.client())
        if dictionary_file is not None:
            extra[f"{USRPWD}/dictionary_file"] = dictionary_file
    return BusConfig(mode=mode, listen=listen, connect=connect, extra=extra)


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
    if not cfg.connect:  # nothing to scout for: open at once (a router waited its default 500 ms for peers)
        z.insert_json5("scouting/delay", "0")
    for path, value in cfg.extra.items():
        z.insert_json5(path, json.dumps(value))
    return z


def token_alive(session: zenoh.Session, key: str, timeout_s: float = 1.0) -> bool:
    """Whether a liveliness token on ``key`` answers now. A token's DELETE is a hint, not proof: when a
    router link drops, Zenoh 1.10 may also retract tokens that are still alive by another route (measured:
    a runner's own token, at its direct clients, when its link to the rig's router went)."""
    return any(reply.ok is not None for reply in session.liveliness().get(key, timeout=timeout_s))


#: Zenoh's threads (``ZENOH_RUNTIME``, RON) for a process that runs no Python on them: one thread receives,
#: sends, accepts and keeps time, instead of five (two of them receiving): a frame through a router woke
#: three threads. Not for a process whose callbacks run on Zenoh's thread and wait for the GIL there: its
#: sends would wait with them.
ONE_THREAD = "(rx: (handover: app), tx: (handover: app), acc: (handover: app), net: (handover: app))"
RUNTIME_ENV = "ZENOH_RUNTIME"


@contextmanager
def zenoh_runtime(spec: str) -> Iterator[None]:
    """Zenoh's threads as ``spec`` says, if this process starts Zenoh inside (Zenoh reads ``ZENOH_RUNTIME``
    once, when a process first uses it) and the user set no ``ZENOH_RUNTIME`` of their own; child
    processes started after it keep Zenoh's default."""
    if RUNTIME_ENV in os.environ:
        yield
        return
    os.environ[RUNTIME_ENV] = spec
    try:
        yield
    finally:
        os.environ.pop(RUNTIME_ENV, None)


@contextmanager
def open_session(cfg: BusConfig | None = None) -> Iterator[zenoh.Session]:
    """Open a session and always close it: a Zenoh process with a callback subscriber never exits otherwise."""
    session = zenoh.open(make_config(cfg or BusConfig()))
    try:
        yield session
    finally:
        session.close()
