"""The live view (``hil run --live``) and recorded playback (``hil replay --live``), watched by a real
Foxglove WebSocket protocol client (tests/foxglove_client.py) over loopback."""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil.record import read_samples
from hil.record.live import LiveError, parse_address
from tests.foxglove_client import FoxgloveClient

ROOT = Path(__file__).resolve().parents[1]
HIL = [sys.executable, "-m", "hil.cli"]
SCENARIO = str(ROOT / "scenarios" / "motor_speed_pid.yaml")


def _start(args: list[str], stream: str = "stderr") -> tuple[subprocess.Popen, str]:
    """A hil command in the background and the live view's URL it prints."""
    proc = subprocess.Popen(HIL + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    lines = []
    for line in getattr(proc, stream):
        lines.append(line)
        if m := re.search(r"live view: (wss?://\S+)", line):
            return proc, m.group(1)
    proc.kill()
    raise AssertionError("no live view address printed: " + "".join(lines) + proc.stderr.read())


def test_address_defaults_to_loopback_and_an_os_chosen_port():
    assert parse_address(None) == ("127.0.0.1", 0)
    assert parse_address("") == ("127.0.0.1", 0)
    assert parse_address("8765") == ("127.0.0.1", 8765)
    assert parse_address("0.0.0.0:9000") == ("0.0.0.0", 9000)
    with pytest.raises(LiveError, match="port"):
        parse_address("localhost:http")


def test_live_run_advertises_every_recorded_channel_and_streams_simulated_time(tmp_path):
    out = tmp_path / "run"
    proc, url = _start(["run", SCENARIO, "--live", "--set", "live.wait=60", "--out", str(out), "-q"])
    assert url.startswith("ws://127.0.0.1:")
    client = FoxgloveClient(url)
    try:
        client.handshake(until_channels=5)
        topics = client.topics()
        scalar = topics["motor/omega"]
        assert scalar["encoding"] == "json" and scalar["schemaEncoding"] == "jsonschema"
        assert json.loads(scalar["schema"])["properties"]["value"]["type"] == "number"
        assert scalar["metadata"]["unit"] == "rad/s" and scalar["metadata"]["node"] == "motor"
        client.subscribe_all()
        got = client.receive(timeout=30)  # until the run ends and the server closes
    finally:
        client.close()
    assert proc.wait(timeout=60) == 0, proc.stderr.read()
    recorded = read_samples(str(out / "recording.mcap"))
    assert set(recorded) <= set(topics), "a recorded channel was not advertised"
    by_topic: dict[str, list] = {}
    for m in got:
        by_topic.setdefault(m.topic, []).append(m)
    # log time = simulated time, in order per channel, and the payloads are the recorded ones
    for topic, msgs in by_topic.items():
        times = [m.log_time for m in msgs]
        assert times == sorted(times) and times[-1] <= 4_000_000_000, topic
        rec = {t: json.loads(p) for t, _, p in recorded[topic]}
        assert all(rec[m.log_time] == m.payload for m in msgs), topic
    assert by_topic["pid/u"], "nothing received on pid/u"
    report = (out / "report.md").read_text()
    assert "live view" in report and "1 client(s)" in report


def test_a_client_that_stops_reading_has_its_oldest_messages_dropped_and_counted(tmp_path):
    """Virtual time outruns any client: one that reads nothing during the run loses the oldest of its queue,
    the run does not wait for it, and the report counts the overflows."""
    out = tmp_path / "run"
    # 30 s simulated stream ~10 MB to the client: more than the kernel can hold for it (the client's receive
    # buffer pinned small before connecting, the server's send buffer at most net.ipv4.tcp_wmem's 4 MB) plus
    # the server's queue, whatever the load; the default 4 s (~1.5 MB) could all fit in the send buffer.
    proc, url = _start(["run", SCENARIO, "--live", "127.0.0.1:0", "--set", "live.wait=60", "--set", "duration=30s",
                        "--out", str(out), "-q"])
    host, port = url.removeprefix("ws://").split(":")
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect((host, int(port)))
    from websockets.sync.client import connect

    ws = connect(url, sock=sock, subprotocols=["foxglove.sdk.v1"], max_size=None, max_queue=1)
    channels = []
    while len(channels) < 10:
        doc = json.loads(ws.recv(timeout=10))
        channels += doc.get("channels", [])
    ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": i + 1, "channelId": c["id"]}
                                                               for i, c in enumerate(channels)]}))
    try:
        assert proc.wait(timeout=120) == 0  # not stalled by a client that reads nothing
        received = 0
        try:
            while True:
                ws.recv(timeout=5)
                received += 1
        except Exception:
            pass
    finally:
        ws.close()
    recorded = sum(len(v) for k, v in read_samples(str(out / "recording.mcap")).items()
                   if k in {c["topic"] for c in channels})
    summary = proc.stderr.read()
    assert received < recorded
    assert re.search(r"overflowed [1-9]\d* times", summary), summary


def test_replay_live_plays_pauses_and_seeks(tmp_path):
    out = tmp_path / "run"
    subprocess.run(HIL + ["run", SCENARIO, "--out", str(out), "-q"], check=True, cwd=ROOT, capture_output=True)
    proc, url = _start(["replay", str(out), "--live"], stream="stdout")
    client = FoxgloveClient(url)
    try:
        client.handshake()
        info = client.server_info
        assert "playbackControl" in info["capabilities"]
        assert info["dataStartTime"] == {"sec": 0, "nsec": 0} and info["dataEndTime"] == {"sec": 4, "nsec": 0}
        client.subscribe_all()
        assert client.receive(timeout=0.5) == []  # paused at the start
        client.playback(True, speed=2.0, request_id="play")
        first = client.receive(n=100, timeout=10)
        assert len(first) == 100 and first[0].log_time == 0
        client.playback(True, speed=2.0, seek_ns=3_000_000_000, request_id="seek")
        after: list = []
        deadline = time.monotonic() + 60  # (a loaded machine: what was in flight comes first)
        while time.monotonic() < deadline and sum(m.log_time >= 3_000_000_000 for m in after) < 200:
            after += client.receive(n=50, timeout=10)
        assert any(s[4] == "seek" and s[3] and s[1] == 3_000_000_000 for s in client.states)
        # what was in flight before the seek, then the recording from 3 s on, and nothing before 3 s after it
        jump = next(i for i, m in enumerate(after) if m.log_time >= 3_000_000_000)
        assert all(m.log_time >= 3_000_000_000 for m in after[jump:])
        client.playback(False, request_id="pause")
        while client.receive(timeout=2.0):  # what was in flight, until quiet
            pass
        assert client.receive(timeout=1.0) == []  # paused: nothing more
        assert client.states[-1][0] == 1 and client.states[-1][4] == "pause"
        assert client.times, "no server time broadcast"
    finally:
        client.close()
        proc.terminate()
        proc.wait(timeout=20)


def test_live_view_in_real_time_is_not_stalled_by_a_client(tmp_path):
    """A real-time run with a subscribed client ends on time: the server never makes the loop wait."""
    out = tmp_path / "run"
    proc, url = _start(["run", SCENARIO, "--clock", "realtime", "--set", "duration=2s", "--set", "checks=[]",
                        "--live", "--set", "live.wait=60", "--out", str(out), "-q"])
    client = FoxgloveClient(url)
    try:
        client.handshake(until_channels=5)
        client.subscribe_all()
        t0 = time.monotonic()
        got = client.receive(timeout=30)
    finally:
        client.close()
    code = proc.wait(timeout=60)
    assert code in (0, 4), proc.stderr.read()  # 4: the loaded machine lost real time, not the client
    assert time.monotonic() - t0 < 10
    assert got and max(m.log_time for m in got) > 1_500_000_000


@pytest.mark.parametrize("layout, scenarios", [("motor_speed_pid", ["motor_speed_pid.yaml"]),
                                               ("x3d", ["x3d_hover.yaml", "x3d_step_lqr.yaml"])])
def test_shipped_layouts_plot_topics_the_scenarios_publish(layout, scenarios):
    from hil.record.live import layout_path
    from hil.scenario.loader import load

    doc = json.loads(layout_path(layout).read_text())
    outputs = set()
    for name in scenarios:
        loaded = load(str(ROOT / "scenarios" / name))
        outputs |= {f"{n}/{p}" for n, m in loaded.manifests.items() for p in m["outputs"]}
    paths = [p["value"] for c in doc["configById"].values() for p in c.get("paths", [])]
    paths += [c["topicPath"] for c in doc["configById"].values() if "topicPath" in c]
    topics = {re.match(r'"([^"]+)"', p).group(1) for p in paths}
    assert topics and topics <= outputs, topics - outputs

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(doc["layout"])) == sorted(doc["configById"])


def test_live_view_over_tls_serves_wss_only(tmp_path, write_scenario):
    import ssl

    from tests.certs import RigCA

    ca = RigCA(tmp_path)
    cert, key = ca.issue("localhost", ["127.0.0.1"])
    out = tmp_path / "run"
    proc, url = _start(["run", SCENARIO, "--set", f"live={{wait: 60, tls_cert: {cert}, tls_key: {key}}}",
                        "--out", str(out), "-q"])
    assert url.startswith("wss://127.0.0.1:")
    from websockets.sync.client import connect

    with pytest.raises(Exception):  # plain ws:// is refused
        connect(url.replace("wss://", "ws://"), subprotocols=["foxglove.sdk.v1"], open_timeout=5).recv(timeout=5)
    ctx = ssl.create_default_context(cafile=ca.ca)
    with connect(url, ssl=ctx, subprotocols=["foxglove.sdk.v1"], max_size=None, open_timeout=10) as ws:
        info = json.loads(ws.recv(timeout=10))
        assert info["op"] == "serverInfo"
        channels = []
        while not channels:
            channels = json.loads(ws.recv(timeout=10)).get("channels", [])
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": i + 1, "channelId": c["id"]}
                                                                   for i, c in enumerate(channels)]}))
        frame = ws.recv(timeout=30)
        assert isinstance(frame, bytes) and frame[0] == 1  # message data, over TLS
    assert proc.wait(timeout=120) == 0, proc.stderr.read()


def test_a_bad_live_address_is_invalid_input(tmp_path):
    from tests.conftest import hil_cli

    proc = hil_cli("run", SCENARIO, "--live", "127.0.0.1:http", "--out", tmp_path / "o", "-q")
    assert proc.returncode == 2 and "the port must be a number" in proc.stderr


def test_the_recording_is_the_same_with_the_live_view(tmp_path):
    """Channels advertised up front change nothing in the file: the MCAP sink writes a channel with its
    first message, so a run with --live records byte for byte what it records without."""
    from hil.runner.run import run
    from hil.scenario import load

    loaded = load(str(ROOT / "tests" / "scenarios" / "first_order_pid.yaml"))
    a = run(loaded, out_dir=str(tmp_path / "a"), run_id="same", reports=False)
    b = run(loaded, out_dir=str(tmp_path / "b"), run_id="same", reports=False, live="127.0.0.1:0")
    assert a.exit_code == b.exit_code == 0 and b.live
    assert (tmp_path / "a" / "recording.mcap").read_bytes() == (tmp_path / "b" / "recording.mcap").read_bytes()
