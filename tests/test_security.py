"""Security of a run's bus, with real Zenoh sessions, real processes and real TLS: peers without the run's
credentials are refused, forged or malformed frames are dropped and counted, every process gets the
scenario's transport settings, and a rig through a router notices a partition and a router restart."""

from __future__ import annotations

import base64
import datetime
import ipaddress
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import msgspec
import pytest
import zenoh

from hil.bus import keys
from hil.bus.auth import RunSecret
from hil.bus.session import BusConfig, free_endpoint, make_config
from hil.engine import protocol
from hil.record import read_samples
from hil.runner import FAULT, PASSED, run
from hil.scenario import load
from tests.conftest import ROOT

PAIR = """\
name: pair
seed: 1
duration: {duration}
clock: {clock}
rig:
  nodes:
    - {{name: a, type: "tests.nodes:Counter", period: 10ms}}
    - {{name: b, type: "tests.nodes:Counter", period: 10ms}}
wiring:
  - a/out -> b/inp
"""


def _wait_for(pred, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def _listening(endpoint: str) -> bool:
    host, port = endpoint.split("/", 1)[1].rsplit(":", 1)
    with socket.socket() as s:
        return s.connect_ex((host, int(port))) == 0


def _client(endpoint: str, **extra) -> zenoh.Session:
    return zenoh.open(make_config(BusConfig(mode="client", listen=[], connect=[endpoint], extra=extra)))


def _refused(endpoint: str, **extra) -> bool:
    try:
        _client(endpoint, **extra).close()
    except zenoh.ZError:
        return True
    return False


def _in_thread(fn):
    box: dict = {}
    thread = threading.Thread(target=lambda: box.setdefault("res", fn()))
    thread.start()
    return thread, box


# -- item 13: a procs run's processes know each other by the run's secret ---------------------------------

def test_procs_refuses_strangers_and_drops_forged_and_malformed_frames(write_scenario, tmp_path):
    """A run whose transport lets other sessions in (a shared user/password, as on a shared router): forged
    samples and a forged abort, without the run's tag, change nothing; tagged frames that are malformed,
    speak for another process's node or name an undeclared port are dropped too; every drop is counted and
    reported. The runner's router refuses a session without the credentials."""
    endpoint = free_endpoint("tcp/127.0.0.1:0")
    dictionary = tmp_path / "users.txt"
    dictionary.write_text("rig:shared-password\n")
    shared = {"transport/auth/usrpwd/user": "rig", "transport/auth/usrpwd/password": "shared-password",
              "transport/auth/usrpwd/dictionary_file": str(dictionary)}
    path = write_scenario(PAIR.format(duration="2s", clock="realtime"))
    loaded = load(path, overrides=[f"bus.listen=[{endpoint}]", f"bus.extra={json.dumps(shared)}"])
    out = tmp_path / "out"
    thread, box = _in_thread(lambda: run(loaded, layout="procs", out_dir=str(out)))
    _wait_for(lambda: (out / "bus.secret").exists() and _listening(endpoint), 60, "the run's router")
    _wait_for(lambda: (out / "plan.json").exists(), 60, "the plan")
    run_id = json.loads((out / "plan.json").read_text())["run_id"]
    signer = RunSecret.read(str(out / "bus.secret")).signer()

    assert _refused(endpoint), "a session without credentials must be refused"
    assert _refused(endpoint, **{"transport/auth/usrpwd/user": "rig", "transport/auth/usrpwd/password": "guess"})

    ack_a, ack_b, ctl = (keys.control_key(run_id, "ack", "a"), keys.control_key(run_id, "ack", "b"),
                         keys.control_key(run_id, "ctl"))

    def frame(node: str, port: str, seq: int) -> bytes:
        raw = msgspec.Raw(b'{"value":1000000.0}')
        return protocol.encode(protocol.Frame(acks=[protocol.Ack(node=node, t=0, samples=[(port, 0, seq, raw)])]))

    attacker = _client(endpoint, **{k: v for k, v in shared.items() if not k.endswith("dictionary_file")})
    try:
        sent = 0
        while thread.is_alive() and sent < 40:
            attacker.put(ack_a, frame("a", "out", 10**9 + sent))              # forged samples of a, untagged
            attacker.put(ctl, protocol.encode(protocol.Control(op="abort")))  # a forged abort, untagged
            attacker.put(ack_a, b"\xff\x00 not json", attachment=b"x" * 32)   # a wrong tag
            attacker.put(ack_a, b"[1, 2", attachment=signer.tag(ack_a, b"[1, 2"))  # tagged, malformed
            forged = frame("a", "out", 10**9 + sent)
            attacker.put(ack_b, forged, attachment=signer.tag(ack_b, forged))  # a's node from b's process
            bad_port = frame("a", "nope", 10**9 + sent)
            attacker.put(ack_a, bad_port, attachment=signer.tag(ack_a, bad_port))  # an undeclared port
            sent += 1
            time.sleep(0.03)
    finally:
        attacker.close()
    thread.join(120)
    res = box["res"]
    assert sent >= 5, "the run ended before the attack"
    assert res.exit_code == PASSED, res.error
    assert res.dropped.get("unauthenticated", 0) >= 2 * sent  # at the runner and in b's process, at least
    for why in ("malformed", "unknown source", "inconsistent"):
        assert res.dropped.get(why, 0) >= 1, (why, res.dropped)
    samples = read_samples(str(out / "recording.mcap"))
    assert max(json.loads(p)["value"] for _, _, p in samples["a/out"]) < 1000, "forged samples were recorded"
    assert max(json.loads(p)["value"] for _, _, p in samples["b/seen"]) < 1000, "forged samples reached b"
    assert "bus frames dropped" in (out / "report.md").read_text()
    assert not (out / "bus.secret").exists(), "the run's secret outlives the run"
