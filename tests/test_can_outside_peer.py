"""Outside peers on an emulated CAN bus: a plain python-can process (``tests/can_peer.py``) on hil's loopback
bus as the motor ECU (with and without timestamps, real time) and as an injector of foreign frames and
undecodable datagrams (virtual time). Nothing an outside process sends changes a virtual-time run; a peer
that leaves its stamps at 0 is restamped with a warning; every count reaches the report."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap

import msgspec
import pytest

from hil import devices
from hil.devices import RunInfo
from hil.record import read_samples
from hil.runner import PASSED, run
from hil.scenario import load
from tests.conftest import ROOT, RT_SETTINGS, assert_held_or_lost, real_time_run
from tests.test_can_udp import _loopback_ok

pytestmark = pytest.mark.skipif(not _loopback_ok(), reason="IPv4 multicast on 127.0.0.1 is not available here")

SLICE = ROOT / "scenarios" / "motor_speed_pid.yaml"

ECU_SCENARIO = textwrap.dedent("""\
    name: outside_ecu
    duration: 2.5s
    clock: realtime
    rig:
      devices:
        can0: {can: emulated, outside_peers: true}
      nodes:
        - {name: bridge, type: can.bridge, period: 1ms, params: {device: can0, dbc: motor, node: ControllerECU}}
        - {name: speed, type: encoder.speed, period: 1ms, params: {stamped: true, filter_tau: 5ms}}
        - {name: pid, type: pid, period: 1ms, params: {kp: 0.3, ki: 6.0, u_min: -12, u_max: 12}}
    wiring:
      - bridge/EncoderFeedback.Count -> speed/count
      - bridge/EncoderFeedback.stamp -> speed/stamp
      - speed/speed -> pid/measurement
      - timeline/speed_ref -> pid/setpoint
      - pid/u -> bridge/MotorCommand.Voltage
    signals:
      speed_ref: {initial: 0, unit: rad/s}
    timeline:
      - {at: 0.3s, set: {speed_ref: 10}}
    checks:
      - {name: holds 10 rad/s, kind: steady_state_error, signal: speed/speed, ref: timeline/speed_ref, window: [1.5s, 2.5s], max: 1.5}
      - {name: no runaway, kind: bounds, signal: pid/u, window: [1.5s, 2.5s], min: -11.5, max: 11.5}
    """)


def where(run_id: str, layout: str = "inproc") -> tuple[str, int]:
    """The group and port of can0 in run ``run_id`` (what `hil run` prints at start)."""
    kind = devices.kind("can")
    cfg = msgspec.convert({"can": "emulated", "outside_peers": True}, kind.Config)
    s = kind.resolve("can0", cfg, RunInfo(run_id, layout))
    assert s["interface"] == "hil_udp_multicast"
    return s["channel"], s["options"]["port"]


def _real_time(mode: str):
    """An ECU is a real-time device: as root its stand-in runs SCHED_FIFO 70 (below the run's 80), so that a
    busy machine starves neither side -- a starved peer sent stale feedback and the PID ran away under load
    10-15. Its loop sleeps to each millisecond, so it cannot hold a core. Elsewhere: the default policy."""
    if os.geteuid() != 0 or not mode.startswith("ecu"):
        return None
    return lambda: os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(70))


class Peer:
    def __init__(self, run_id: str, mode: str):
        group, port = where(run_id)
        self.proc = subprocess.Popen([sys.executable, str(ROOT / "tests" / "can_peer.py"), group, str(port), mode, "60"],
                                     stdout=subprocess.PIPE, text=True, cwd=ROOT, preexec_fn=_real_time(mode))
        assert self.proc.stdout.readline().strip() == "ready"

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.proc.kill()
        self.proc.wait()


def counters(res, name="can0.bridge"):
    return res.devices[name]["counters"]


def test_foreign_frames_change_nothing_in_virtual_time(tmp_path):
    """An injector of frames with the run's own IDs and of garbage datagrams, in virtual time: the run is
    the same as without it (every sample but the counters), and the injection is counted and reported."""
    loaded = load(SLICE, overrides=["duration=2.2s", "rig.devices.can0.outside_peers=true"])
    clean = run(loaded, run_id="peer-clean", out_dir=str(tmp_path / "clean"))
    with Peer("peer-dirty", "inject"):
        dirty = run(loaded, run_id="peer-dirty", out_dir=str(tmp_path / "dirty"))
    assert dirty.error is None
    # the checks up to 2.2 s pass (the ruckig profile comes later), with the same values as the clean run
    assert [r.passed for r in dirty.results[:4]] == [True] * 4, [r.message for r in dirty.results]
    assert [(r.passed, r.value) for r in dirty.results] == [(r.passed, r.value) for r in clean.results]
    c = counters(dirty)
    assert c["outside"] > 100 and c["bad_packets"] > 5, c
    assert counters(dirty, "can0.motor")["outside"] > 100
    assert counters(clean)["outside"] == counters(clean)["bad_packets"] == 0
    assert any("kept out of the virtual-time exchange" in w for w in dirty.warnings), dirty.warnings
    a, b = read_samples(clean.recording), read_samples(dirty.recording)
    data = sorted(t for t in a if not t.endswith(("/stats", "/log")))
    assert data == sorted(t for t in b if not t.endswith(("/stats", "/log")))
    assert all(a[t] == b[t] for t in data)  # bit for bit
    # published while it runs (the bridge's stats record) and in the report
    last = msgspec.json.decode(b["bridge/stats"][-1][2])["fields"]
    assert last["outside"] > 0 and last["bad_packets"] > 0
    report = (tmp_path / "dirty" / "report.md").read_text()
    assert "## Devices" in report and "bad_packets" in report and "kept out of the virtual-time exchange" in report
    assert f"{where('peer-dirty')[0]}" in report  # where outside processes join


def test_a_capture_of_one_run_replayed_into_the_next_is_outside(tmp_path):
    """Stock ``can.logger`` records run A; stock ``can.player`` plays that capture back into run B (virtual
    time, outside peers on). The capture keeps the frames' channel -- hil's mark -- and the player sends it
    again, so the mark carries a token of its run: run B counts the replayed frames as outside, keeps them out
    and is bit for bit a run without them."""
    import os
    import signal
    import time

    loaded = load(SLICE, overrides=["duration=2.2s", "rig.devices.can0.outside_peers=true"])
    capture = tmp_path / "capture.log"
    group, port = where("replay-a")
    logger = subprocess.Popen([sys.executable, "-m", "can.logger", "-i", "hil_udp_multicast", "-c", group,
                               "--bus-kwargs", f"port={port}", "-f", str(capture)],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    assert "Connected to" in logger.stdout.readline()
    try:
        first = run(loaded, run_id="replay-a", out_dir=str(tmp_path / "a"))
    finally:
        logger.send_signal(signal.SIGINT)
        logger.communicate(timeout=30)
    assert first.error is None
    frames = [line.split() for line in capture.read_text().splitlines()]
    assert len(frames) > 4000 and {f[1].rpartition(":")[2] for f in frames} == {"bridge", "motor"}, frames[:3]
    assert all(f[1].startswith("hil:") for f in frames)  # the mark, as the capture keeps it
    group, port = where("replay-b")
    player = subprocess.Popen(  # stock can.player, over and over with the capture's own timing, while run B runs
        ["bash", "-c", f"while true; do {sys.executable} -m can.player -i hil_udp_multicast -c {group} "
                       f"--bus-kwargs=port={port} {capture}; done"], start_new_session=True, cwd=ROOT,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.5)  # (the player is sending)
        replayed = run(loaded, run_id="replay-b", out_dir=str(tmp_path / "b"))
    finally:
        os.killpg(player.pid, signal.SIGKILL)
        player.wait()
    clean = run(loaded, run_id="replay-clean", out_dir=str(tmp_path / "clean"))
    assert replayed.error is None
    assert [(r.passed, r.value) for r in replayed.results] == [(r.passed, r.value) for r in clean.results]
    assert counters(replayed)["outside"] > 100 and counters(replayed, "can0.motor")["outside"] > 100
    a, b = read_samples(clean.recording), read_samples(replayed.recording)
    data = sorted(t for t in a if not t.endswith(("/stats", "/log")))
    assert all(a[t] == b[t] for t in data)  # bit for bit


def test_a_flood_of_foreign_ids_is_one_warning_per_kind(tmp_path):
    """1,500 random foreign IDs in virtual time: the console and the report get one line per node for them,
    with the count and the first IDs; every ID's own line is in the node's log in the recording."""
    loaded = load(SLICE, overrides=["duration=1s", "checks=[]", "rig.devices.can0.outside_peers=true"])
    group, port = where("peer-flood")
    flood = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""\
        import random, time, can
        bus = can.Bus(interface="hil_udp_multicast", channel="{group}", port={port})
        ids = random.Random(7).sample(range(0x200, 0x7FF), 1500)
        print("ready", flush=True)
        while True:
            for i in ids:
                bus.send(can.Message(arbitration_id=i, is_extended_id=False, data=b"\\x01"))
                time.sleep(0.0002)
        """)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    assert flood.stdout.readline().strip() == "ready"
    try:
        res = run(loaded, run_id="peer-flood", out_dir=str(tmp_path))
    finally:
        flood.kill()
        flood.wait()
    assert res.error is None
    seen = counters(res)["outside"]
    mine = [w for w in res.warnings if "kept out" in w]
    assert len(mine) == 2, mine  # bridge and motor: one line each
    assert all("IDs (0x" in w and ", ...)" in w for w in mine), mine
    n = int(mine[0].split("frames with ", 1)[1].split(" IDs", 1)[0])
    assert 100 < n <= 1500 and seen >= n
    report = (tmp_path / "report.md").read_text()
    assert report.count("kept out of the virtual-time exchange") == 2
    logs = [msgspec.json.decode(s[2])["text"] for s in read_samples(res.recording)["bridge/log"]]
    assert sum("kept out" in text for text in logs) == n  # the details, ID by ID


@pytest.mark.parametrize("mode", ["ecu", "ecu-stamped"])
def test_an_outside_ecu_in_real_time(tmp_path, mode):
    """A python-can process plays the motor ECU in real time. Without timestamps (python-can's default 0)
    the bridge's stamps would never advance, encoder.speed would read 0 and the PID run away at 12 V: the
    port restamps with the arrival time and says so. With its own stamps nothing is restamped."""
    path = tmp_path / "ecu.yaml"
    path.write_text(ECU_SCENARIO)
    loaded = load(path, overrides=RT_SETTINGS)

    def attempt(i):
        with Peer(f"peer-{mode}{i}", mode):
            return run(loaded, run_id=f"peer-{mode}{i}", out_dir=str(tmp_path / f"out{i}"))

    res = real_time_run(attempt, lambda r: r.exit_code == PASSED)
    assert_held_or_lost(res)  # a machine too busy for 1 kHz says so; the frames below are counted either way
    c = counters(res)
    assert c["outside"] > 1000  # every feedback frame comes from outside the run, delivered in real time
    if mode == "ecu":
        assert c["restamped"] > 1000
        assert any("do not advance" in w and "0x181" in w for w in res.warnings), res.warnings
    else:  # only the unstamped stray frames (ID 0x7F0, one in 11) are restamped
        assert 0 < c["restamped"] < c["outside"] / 5
        assert not any("do not advance" in w and "0x181" in w for w in res.warnings), res.warnings
    assert "bridge/log" in read_samples(res.recording)  # the warnings are recorded on the node's log


def test_an_injector_in_real_time_is_delivered_counted_and_named(tmp_path):
    """Real time: outside frames are the bus's traffic (a rogue ECU is on the bus), delivered and counted;
    an outside sender of an ID a node of the run sends is named; garbage datagrams are counted."""
    loaded = load(SLICE, overrides=["duration=1s", "checks=[]", "rig.devices.can0.outside_peers=true",
                                    "realtime.max_late_steps=100%"])  # (about the frames, not the pacing)
    with Peer("peer-rt-inject", "inject"):
        res = run(loaded, run_id="peer-rt-inject", clock="realtime", out_dir=str(tmp_path))
    assert res.exit_code == PASSED, res.error
    assert counters(res)["outside"] > 300 and counters(res)["bad_packets"] > 5
    assert counters(res, "can0.motor")["outside"] > 300
    assert any("0x181" in w and "'motor'" in w and "two senders" in w for w in res.warnings), res.warnings
    assert any("0x101" in w and "'bridge'" in w and "two senders" in w for w in res.warnings), res.warnings
    assert not any("kept out" in w for w in res.warnings)


def test_an_outside_ecu_in_virtual_time_is_reported_not_used(tmp_path):
    """Virtual time: the outside ECU's frames cannot take part, so the run has no feedback -- the checks
    fail for want of data and the warning says why, instead of a silently wrong result."""
    path = tmp_path / "ecu.yaml"
    path.write_text(ECU_SCENARIO.replace("clock: realtime", "clock: virtual"))
    with Peer("peer-ecu-virtual", "ecu"):
        res = run(load(path), run_id="peer-ecu-virtual", out_dir=str(tmp_path / "out"))
    assert res.exit_code == 1 and res.error is None
    assert any("0x181" in w and "kept out of the virtual-time exchange" in w for w in res.warnings), res.warnings
    assert counters(res)["received"] == 0 and counters(res)["outside"] > 0


def test_first_second_of_the_candump_log_converts_with_log2asc(tmp_path):
    """The candump log of a run: python-can reads it back, and can-utils' log2asc converts its first second
    into one ASC header and one line per frame with rising times (timestamps under 1 s used to restart the
    header on every line)."""
    import can

    from hil.drivers.can.port import LOG_EPOCH

    res = run(load(SLICE, overrides=["duration=1.2s", "checks=[]"]), out_dir=str(tmp_path))
    assert res.exit_code == PASSED
    log = tmp_path / "can" / "can0.bridge.log"
    first = [line for line in log.read_text().splitlines() if float(line[1:line.index(")")]) < LOG_EPOCH + 1.0]
    assert len(first) == 2000  # 1000 sent, 1000 received (when their last bit left the 500 kbit/s wire)
    frames = list(can.LogReader(str(log)))
    assert frames[0].channel == "can0" and round(frames[0].timestamp - LOG_EPOCH, 6) == 0.0
    if shutil.which("log2asc") is None:
        pytest.skip("can-utils' log2asc is not installed (apt-get install can-utils; .ci/run installs it)")
    part = tmp_path / "first.log"
    part.write_text("\n".join(first) + "\n")
    out = subprocess.run(["log2asc", "-I", str(part), "can0"], capture_output=True, text=True, check=True).stdout
    lines = out.splitlines()
    assert sum(line.startswith("date ") for line in lines) == 1, lines[:6]
    rows = [line.split() for line in lines[3:]]
    assert len(rows) == len(first) and all(r[1] == "1" for r in rows)
    times = [float(r[0]) for r in rows]
    assert times == sorted(times) and 0.999 < times[-1] < 0.9995  # sent at 0.999 s behind the command (lower ID)


def test_procs_in_virtual_time_carries_the_frames_mirrors_them_and_keeps_outside_frames_out(tmp_path):
    """procs, virtual time: the CAN frames travel in the engine's acknowledgements, so no port reads the run's
    frames back from the multicast group (no echoes), yet a listener on the group hears every frame the run
    sent, and an injector's frames are counted and kept out: the data are bit for bit those of one process."""
    import threading

    import can

    loaded = load(SLICE, overrides=["duration=1s", "checks=[]"])
    clean = run(loaded, run_id="procs-clean", out_dir=str(tmp_path / "clean"))
    group, port = where("procs-dirty", "procs")
    listener = can.Bus(interface="hil_udp_multicast", channel=group, port=port)
    heard: dict[str, int] = {}
    done = threading.Event()

    def listen() -> None:  # while the run runs: a socket buffer may not hold a whole run
        while True:
            try:
                msg = listener.recv(0.2)
            except can.CanOperationError:  # the injector's datagrams that are not CAN frames
                continue
            if msg is None and done.is_set():
                return
            if msg is not None and isinstance(msg.channel, str) and msg.channel.startswith("hil:"):
                heard[msg.channel] = heard.get(msg.channel, 0) + 1  # hil:<run token>:<node>

    thread = threading.Thread(target=listen)
    thread.start()
    try:
        with Peer("procs-dirty", "inject"):  # (the group and port do not depend on the layout)
            dirty = run(loaded, run_id="procs-dirty", layout="procs", out_dir=str(tmp_path / "dirty"))
    finally:
        done.set()
        thread.join()
        listener.shutdown()
    assert dirty.error is None, dirty.error
    bridge, motor = counters(dirty), counters(dirty, "can0.motor")
    assert bridge["echoes"] == motor["echoes"] == 0, (bridge, motor)  # nothing read back: carried
    assert bridge["received"] == counters(clean)["received"] and motor["received"] == counters(clean, "can0.motor")["received"]
    assert bridge["outside"] > 100 and motor["outside"] > 100 and bridge["bad_packets"] > 5, bridge
    runs: dict[str, dict[str, int]] = {}  # by run token (the same test elsewhere on this machine uses the group too)
    for channel, n in heard.items():
        token, _, node = channel[len("hil:"):].partition(":")
        runs.setdefault(token, {})[node] = n
    assert {"bridge": bridge["sent"], "motor": motor["sent"]} in runs.values(), (runs, bridge["sent"], motor["sent"])
    a, b = read_samples(clean.recording), read_samples(dirty.recording)
    data = sorted(t for t in a if not t.endswith(("/stats", "/log")))
    assert data == sorted(t for t in b if not t.endswith(("/stats", "/log")))
    assert all(a[t] == b[t] for t in data)  # bit for bit
