"""Hosts in network namespaces joined by veth pairs, for tests and benches of a rig across hosts (root, or
CAP_SYS_ADMIN, and iproute2's ``ip``)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

from tests.conftest import ROOT


def netns_unavailable() -> str | None:
    """Why network namespaces cannot be made here (None if they can)."""
    if shutil.which("ip") is None:
        return "the ip command (iproute2) is not installed"
    probe = f"hil-probe-{uuid.uuid4().hex[:6]}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f"ip netns add failed: {made.stderr.strip()} (needs root or CAP_SYS_ADMIN)"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


class Rig:
    """Three network namespaces, a router and two hosts, joined by veth pairs (nothing else reaches them):
    host a (10.231.1.2) -- (10.231.1.1) router (10.231.2.1) -- (10.231.2.2) host b."""

    def __init__(self):
        tag = uuid.uuid4().hex[:6]
        self.ns = {h: f"hil-{tag}-{h}" for h in ("r", "a", "b")}
        self.dev = {h: f"h{tag}{h}" for h in ("a", "b", "ra", "rb")}
        self.procs: list[subprocess.Popen] = []

    def ip(self, *args: str) -> None:
        subprocess.run(["ip", *args], check=True, capture_output=True)

    def __enter__(self) -> "Rig":
        for ns in self.ns.values():
            self.ip("netns", "add", ns)
        for host, peer, net in (("a", "ra", 1), ("b", "rb", 2)):
            self.ip("link", "add", self.dev[host], "netns", self.ns[host], "type", "veth", "peer", "name",
                    self.dev[peer], "netns", self.ns["r"])
            for ns, dev, addr in ((self.ns[host], self.dev[host], f"10.231.{net}.2/24"),
                                  (self.ns["r"], self.dev[peer], f"10.231.{net}.1/24")):
                self.ip("-n", ns, "addr", "add", addr, "dev", dev)
                self.ip("-n", ns, "link", "set", dev, "up")
                self.ip("-n", ns, "link", "set", "lo", "up")
        return self

    def __exit__(self, *exc) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        for ns in self.ns.values():
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)

    def free_port(self) -> int:
        """A port the OS chooses, inside the router's namespace (nobody else lives there)."""
        code = "import socket; s = socket.socket(); s.bind(('10.231.1.1', 0)); print(s.getsockname()[1])"
        return int(subprocess.run(["ip", "netns", "exec", self.ns["r"], sys.executable, "-c", code], check=True,
                                  capture_output=True, text=True).stdout)

    def start(self, host: str, args: list, log: Path) -> subprocess.Popen:
        proc = subprocess.Popen(["ip", "netns", "exec", self.ns[host], sys.executable, "-m", "hil.cli", *map(str, args)],
                                cwd=ROOT, stdout=log.open("w"), stderr=subprocess.STDOUT)
        self.procs.append(proc)
        return proc


class TlsRouter:
    """A ``hil router`` in the rig's router namespace, on one port of both its addresses, mutual TLS and
    access control on (``tests.certs``): only certificates named ``hil-rig`` may touch ``hil/**``.
    ``rig_tls``: the Zenoh settings every process of the rig uses; ``listen[0]``/``listen[1]``: the address
    host a / host b dials. ``extra`` goes into the router's own settings too."""

    def __init__(self, rig: Rig, folder: Path, extra: dict | None = None):
        from tests.certs import RigCA, rig_acl

        ca = RigCA(folder)
        port = rig.free_port()
        self.rig, self.folder = rig, folder
        self.listen = [f"tls/10.231.1.1:{port}", f"tls/10.231.2.1:{port}"]
        self.config = folder / "router.yaml"
        tls = ca.mtls("router", ["10.231.1.1", "10.231.2.1"])
        self.config.write_text(json.dumps({"listen": self.listen, "extra": {**tls, **rig_acl("hil-rig"), **(extra or {})}}))
        self.rig_tls = ca.mtls("hil-rig", [])

    def start(self, log_name: str = "router.log") -> subprocess.Popen:
        return self.rig.start("r", ["router", "--config", self.config], self.folder / log_name)
