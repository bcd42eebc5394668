"""Security of a run's bus, with real Zenoh sessions, real processes and real TLS: peers without the run's
credentials are refused, forged or malformed frames are dropped and counted, every process gets the
scenario's transport settings, and a rig through a router notices a partition and a router restart."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import threading
import time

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
from tests.certs import RigCA, rig_acl
from tests.conftest import ROOT
from tests.netns import Rig, netns_unavailable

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
realtime: {{max_late_steps: 100%}}  # (about the frames, not the pacing: a busy machine may skip steps)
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
    assert res.dropped.get("unauthenticated", 0) >= sent  # 2 a round at the runner, more in b's process
    for why in ("malformed", "unknown source", "inconsistent"):
        assert res.dropped.get(why, 0) >= 1, (why, res.dropped)
    samples = read_samples(str(out / "recording.mcap"))
    assert max(json.loads(p)["value"] for _, _, p in samples["a/out"]) < 1000, "forged samples were recorded"
    assert max(json.loads(p)["value"] for _, _, p in samples["b/seen"]) < 1000, "forged samples reached b"
    assert "bus frames dropped" in (out / "report.md").read_text()
    assert not (out / "bus.secret").exists(), "the run's secret outlives the run"


# -- item 14: every transport option applies to every process of a run ------------------------------------

@pytest.mark.parametrize("layout", ["inproc", "procs"])
def test_mtls_and_acl_apply_to_every_process_and_refuse_peers_without_credentials(write_scenario, tmp_path, layout):
    """mTLS and access control from the scenario's bus: the run passes (every node process got them; before,
    the procs layout's nodes never did), and a peer without a certificate is refused, in both layouts; in
    procs a peer with a valid certificate but without the run's secret is refused too."""
    ca = RigCA(tmp_path)
    endpoint = free_endpoint("tls/127.0.0.1:0")
    extra = {**ca.mtls("hil-rig", ["127.0.0.1"]), **rig_acl("hil-rig")}
    path = write_scenario(PAIR.format(duration="1.5s", clock="realtime"))
    loaded = load(path, overrides=[f"bus.listen=[{endpoint}]", f"bus.extra={json.dumps(extra)}"])
    thread, box = _in_thread(lambda: run(loaded, layout=layout, out_dir=str(tmp_path / "out")))
    _wait_for(lambda: _listening(endpoint) or not thread.is_alive(), 60, "the run's listener")
    tls = "transport/link/tls/"
    guest_cert, guest_key = ca.issue("guest", [])
    no_cert = _refused(endpoint, **{tls + "root_ca_certificate": ca.ca})
    plain_tcp = _refused(endpoint.replace("tls/", "tcp/"))
    valid_cert = {tls + "root_ca_certificate": ca.ca, tls + "connect_certificate": guest_cert,
                  tls + "connect_private_key": guest_key, tls + "enable_mtls": True}
    cert_only = _refused(endpoint, **valid_cert)
    secret_file = tmp_path / "out" / "bus.secret"
    with_secret = layout == "procs" and secret_file.exists() and not _refused(
        endpoint, **valid_cert, **RunSecret.read(str(secret_file)).client())
    heard = {}
    if layout == "inproc":  # a guest's certificate lets it in, but access control lets it see nothing
        for cn, cfg in (("guest", valid_cert), ("hil-rig", {k: v for k, v in extra.items() if k.startswith(tls)})):
            got: list = []
            with _client(endpoint, **cfg) as watcher:
                sub = watcher.declare_subscriber("hil/**", lambda smp, got=got: got.append(smp))
                time.sleep(0.5)
                sub.undeclare()
            heard[cn] = len(got)
    thread.join(120)
    res = box["res"]
    assert res.exit_code == PASSED, res.error
    assert no_cert and plain_tcp, "a peer without a client certificate must be refused"
    # In one process a certificate is all it takes (nothing there reads the bus); in procs the run's secret too.
    assert cert_only == (layout == "procs")
    assert with_secret == (layout == "procs"), "with the run's secret a peer gets in (so the refusals mean it)"
    if layout == "inproc":
        assert heard["hil-rig"] > 0 and heard["guest"] == 0, heard


# -- item 15: a rig on two hosts through a router, in network namespaces ----------------------------------

FAR_NODE = """\
name: far
duration: 3600s
rig:
  nodes:
    - {name: b, type: "tests.nodes:Counter", period: 10ms, external: true}
signals:
  ref: {initial: 1}
wiring:
  - timeline/ref -> b/inp
"""


NETNS_MISSING = netns_unavailable()


@pytest.mark.skipif(NETNS_MISSING is not None, reason=f"network namespaces unavailable: {NETNS_MISSING}")
def test_two_hosts_through_a_router_detect_a_partition_and_a_router_restart(write_scenario, tmp_path):
    """The runner on host a, node b on host b, a `hil router` between them; mTLS everywhere and the
    router's access control on. A partition of host b's link, and then (in a second run) a router restart,
    each end the run with exit 3 naming what was lost, on both hosts, within seconds."""
    ca = RigCA(tmp_path)
    lease = {"transport/link/tx/lease": 1000}  # detect a silent link in about a second (default 10 s)
    with Rig() as rig:
        port = rig.free_port()
        listen = [f"tls/10.231.1.1:{port}", f"tls/10.231.2.1:{port}"]
        router_cfg = tmp_path / "router.yaml"
        router_tls = ca.mtls("router", ["10.231.1.1", "10.231.2.1"])
        router_cfg.write_text(json.dumps({"listen": listen, "extra": {**router_tls, **rig_acl("hil-rig"), **lease}}))
        rig_tls = ca.mtls("hil-rig", [])
        # The runner's timeline on host a feeds node b on host b (b steps only on what a sends: lockstep
        # across the router); the run is far longer than the test.
        scenario = write_scenario(FAR_NODE)
        overrides = ["--set", f"bus.connect=[{listen[0]}]", "--set", f"bus.extra={json.dumps({**rig_tls, **lease})}"]

        def start_run(name: str):
            began = time.monotonic()
            out = tmp_path / name  # the runner keeps trying the router while that starts: both at once
            router = rig.start("r", ["router", "--config", router_cfg], tmp_path / f"{name}-router.log")
            runner = rig.start("a", ["run", scenario, "--layout", "procs", "--out", out, "-q", *overrides],
                               tmp_path / f"{name}-runner.log")
            _wait_for(lambda: (out / "plan.json").exists() and (out / "bus.secret").exists(), 60, "the runner's plan")
            node_b = rig.start("b", ["node", "run", "--plan", out / "plan.json", "--name", "b", "--connect", listen[1]],
                               tmp_path / f"{name}-b.log")
            rec = out / "recording.mcap"
            _wait_for(lambda: (rec.exists() and rec.stat().st_size > 30_000) or runner.poll() is not None, 90,
                      "the run to go through the router")
            assert runner.poll() is None, (tmp_path / f"{name}-runner.log").read_text()
            print(f"{name}: going after {time.monotonic() - began:.1f} s")
            return router, runner, node_b

        def ended(name: str, runner, node_b, since: float) -> None:
            rc_runner, rc_b = runner.wait(30), node_b.wait(30)
            took = time.monotonic() - since
            runner_log, b_log = (tmp_path / f"{name}-runner.log").read_text(), (tmp_path / f"{name}-b.log").read_text()
            error = (tmp_path / name / "error.log").read_text() if (tmp_path / name / "error.log").exists() else ""
            assert rc_runner == FAULT, runner_log
            assert "lost node process 'b'" in error, runner_log + error
            assert rc_b == FAULT and "lost the runner" in b_log, b_log
            print(f"{name}: noticed in {took:.1f} s")
            assert took < 25, f"{name}: took {took:.1f} s to notice"

        # 1. Host b's link goes down: nothing is sent, nothing is closed; only the lease tells.
        router, runner, node_b = start_run("partition")
        t0 = time.monotonic()
        rig.ip("-n", rig.ns["b"], "link", "set", rig.dev["b"], "down")
        ended("partition", runner, node_b, t0)
        router.send_signal(signal.SIGTERM)
        assert router.wait(15) == 0
        rig.ip("-n", rig.ns["b"], "link", "set", rig.dev["b"], "up")

        # 2. The router dies and comes back.
        router, runner, node_b = start_run("restart")
        t0 = time.monotonic()
        router.kill()
        router.wait()
        rig.start("r", ["router", "--config", router_cfg], tmp_path / "restart-router2.log")
        ended("restart", runner, node_b, t0)


def test_router_config_errors_are_clear(tmp_path):
    """A router file that is missing or has an unknown key: exit 2, a message naming it, no traceback."""
    from tests.conftest import hil_cli

    missing = hil_cli("router", "--config", tmp_path / "nope.yaml", timeout=60)
    bad = tmp_path / "router.yaml"
    bad.write_text("listen: [tcp/127.0.0.1:0]\nextras: {}\n")
    unknown = hil_cli("router", "--config", bad, timeout=60)
    for proc, words in ((missing, "nope.yaml"), (unknown, "extras")):
        assert proc.returncode == 2 and words in proc.stdout + proc.stderr, proc.stdout + proc.stderr
        assert "Traceback" not in proc.stderr


# -- issue 26: a run in one process that listens beyond loopback serves only clients with its secret --------

SERVED = """\
name: served
duration: 3600s
clock: realtime
rig:
  nodes:
    - {name: a, type: "tests.nodes:Counter", period: 10ms}
wiring: []
realtime: {max_late_steps: 100%}
"""


def test_inproc_run_listening_beyond_loopback_wants_its_secret(write_scenario, tmp_path):
    """Runner in the router's namespace listening on 10.231.1.1, `hil bus echo` from host a: refused
    without the run's secret, served with it; the console says what is served to whom; the secret goes
    with the run."""
    with Rig() as rig:
        endpoint = f"tcp/10.231.1.1:{rig.free_port()}"
        out = tmp_path / "o"
        runner = rig.start("r", ["run", write_scenario(SERVED), "--out", out, "--set", f"bus.listen=[{endpoint}]"],
                           tmp_path / "runner.log")
        _wait_for(lambda: (out / "bus.secret").exists() or runner.poll() is not None, 60, "the run's secret")
        assert runner.poll() is None, (tmp_path / "runner.log").read_text()
        assert (out / "bus.secret").stat().st_mode & 0o077 == 0  # owner only

        def echo(*extra) -> subprocess.CompletedProcess:
            return subprocess.run(["ip", "netns", "exec", rig.ns["a"], sys.executable, "-m", "hil.cli", "bus", "echo",
                                   "hil/**", "--connect", endpoint, "--count", "1", "--duration", "20", *extra],
                                  cwd=ROOT, capture_output=True, text=True, timeout=60)

        stranger = echo()
        assert stranger.returncode != 0 and "a/out" not in stranger.stdout, stranger.stdout + stranger.stderr
        member = echo("--secret", str(out / "bus.secret"))
        assert member.returncode == 0 and "a/out" in member.stdout, member.stdout + member.stderr
        runner.send_signal(signal.SIGINT)
        assert runner.wait(30) == 130
        log = (tmp_path / "runner.log").read_text()
        assert f"servedat{endpoint}toclientspresentingitssecret" in "".join(log.split()), log
        assert f"--secret{out}/bus.secret" in "".join(log.split()), log  # (the console may wrap the path)
        assert not (out / "bus.secret").exists()


def test_loopback_listener_says_it_serves_this_machine(write_scenario, tmp_path):
    res = subprocess.run([sys.executable, "-m", "hil.cli", "run", write_scenario(SERVED.replace("3600s", "0.05s")
                          .replace("realtime", "virtual", 1)), "--out", str(tmp_path / "o")],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == PASSED, res.stderr
    text = " ".join((res.stdout + res.stderr).split())
    assert "to any process of this machine" in text and "--secret" not in text, text
    assert not (tmp_path / "o" / "bus.secret").exists()
