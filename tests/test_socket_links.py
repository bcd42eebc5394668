"""Same-host socket links for frames (``hil.engine.sockets``, ``HIL_NODE_LINKS=unix``): frames of any size
between real processes, strangers refused, a run over them records the bytes of one process, and a killed
node process is named within the stall timeout."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from hil.bus.auth import RunSecret
from hil.engine import direct, sockets
from hil.record import iter_messages
from hil.runner import FAULT
from hil.scenario.loader import load
from hil.scenario.plan import RUNNER, make_plan
from tests.conftest import ROOT
from tests.test_direct_links import GROUPS, SLICE
from tests.test_process_faults import FROZEN, _args, _gone, _left_behind, _start

SIZES = [0, 1, 200, 65_535, 65_536, 70_000, 1_000_000, 3_000_000]


def _frame(i: int, size: int) -> bytes:
    return bytes([i % 251]) * size


def _exchange(sock: socket.socket, key: str) -> list[tuple[str, bytes]]:
    """Send every size while the other side does the same (neither reads first), then take all of its frames."""
    fs = sockets.FrameSockets(wake=True)
    fs.add(sock, key, reads_mine=True)
    for i, size in enumerate(SIZES):
        fs.send(_frame(i, size))
    got: list[tuple[str, bytes]] = []
    deadline = time.monotonic() + 30
    while len(got) < len(SIZES) and time.monotonic() < deadline:
        fs.wait(0.5)
        got.extend(fs.take())
    while fs.holding and time.monotonic() < deadline:  # (ours may still wait for its socket to drain)
        fs.wait(0.5)
    fs.close()
    return got


def test_frames_of_any_size_pass_both_ways_at_once_between_processes():
    """Frames up to 3 MB, both processes writing before either reads: no deadlock on full buffers (what a
    full socket does not take waits and follows), nothing lost, nothing cut, in order."""
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    pid = os.fork()
    if pid == 0:  # pragma: no cover (the child ends in os._exit)
        a.close()
        got = _exchange(b, "parent")
        ok = [p for _k, p in got] == [_frame(i, s) for i, s in enumerate(SIZES)]
        os._exit(0 if ok else 1)
    b.close()
    got = _exchange(a, "child")
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0  # the child got every frame of ours, whole
    assert [k for k, _p in got] == ["child"] * len(SIZES)
    assert [len(p) for _k, p in got] == SIZES
    assert [p for _k, p in got] == [_frame(i, s) for i, s in enumerate(SIZES)]


def test_a_peer_that_dies_is_lost():
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    pid = os.fork()
    if pid == 0:  # pragma: no cover
        os.kill(os.getpid(), signal.SIGKILL)
    b.close()
    os.waitpid(pid, 0)
    fs = sockets.FrameSockets()
    fs.add(a, "gone", reads_mine=True)
    fs.wait(1.0)
    assert list(fs.take()) == [] and fs.lost == {"gone"}
    fs.send(b"to nobody")  # (no error: the runner names the process)
    fs.close()


def test_the_runner_accepts_only_the_runs_processes(tmp_path):
    system = make_plan(load(SLICE, overrides=GROUPS), run_id="t-sock").system
    secret, other = RunSecret.new(), RunSecret.new()
    path = str(tmp_path / "r")
    acceptor = sockets.Acceptor(system, path, secret.signer(), ["control", "plant"])
    try:
        stranger = sockets.connect(path, time.monotonic() + 5)
        stranger.sendall(sockets.hello(other.signer(), "plant", path))  # another run's secret
        impostor = sockets.connect(path, time.monotonic() + 5)
        impostor.sendall(sockets.hello(secret.signer(), "plant", str(tmp_path / "elsewhere")))  # meant for another path
        fs = sockets.FrameSockets()
        acceptor.accept(fs)
        assert fs.keys == set() and acceptor.waiting == {"control", "plant"}
        genuine = sockets.connect(path, time.monotonic() + 5)
        genuine.sendall(sockets.hello(secret.signer(), "plant", path))
        acceptor.accept(fs)
        assert fs.keys == {"plant"} and acceptor.waiting == {"control"}
        fs.close()
        for s in (stranger, impostor):
            s.close()
    finally:
        acceptor.close()


def test_who_reads_whose_frames():
    groups = make_plan(load(SLICE, overrides=GROUPS), run_id="t-sock").system
    assert sockets.sources(groups, "plant") == {"control"}
    assert sockets.sources(groups, "control") == {"plant", RUNNER}  # (the timeline feeds the PID's setpoint)
    assert sockets.readers(groups, "plant") == {"control"} and sockets.readers(groups, RUNNER) == {"control"}


def test_socket_links_only_when_asked_for(monkeypatch):
    monkeypatch.setenv(direct.LINKS_ENV, "direct")
    assert not sockets.usable("tcp/127.0.0.1:7447", [], {}, set())
    monkeypatch.setenv(direct.LINKS_ENV, "unix")
    assert sockets.usable("tcp/127.0.0.1:7447", [], {}, set())
    assert not direct.usable("tcp/127.0.0.1:7447", [], {}, set())
    assert not sockets.usable("tcp/10.0.0.2:7447", [], {}, set())  # a node on another host
    assert not sockets.usable("tcp/127.0.0.1:7447", [], {"transport/auth/usrpwd/user": "u"}, set())
    assert not sockets.usable("tcp/127.0.0.1:7447", [], {}, {"pid"})  # a node run by hand


def _run(path, out, *extra, env=None):
    return subprocess.run([sys.executable, "-m", "hil.cli", "run", str(path), "--out", str(out), "-q", *extra],
                          cwd=ROOT, env=dict(os.environ, **(env or {})), capture_output=True, text=True, timeout=240)


@pytest.mark.parametrize("groups", [False, True], ids=["one node a process", "two process groups"])
def test_a_run_over_socket_links_records_the_bytes_of_one_process(tmp_path, groups):
    args = ["--set", "duration=300ms", "--set", "checks=[]"]
    over = [a for o in (GROUPS if groups else []) for a in ("--set", o)]
    linked = _run(SLICE, tmp_path / "unix", "--layout", "procs", *args, *over, env={direct.LINKS_ENV: "unix"})
    assert linked.returncode == 0, linked.stderr
    one = _run(SLICE, tmp_path / "inproc", *args)
    assert one.returncode == 0, one.stderr
    plan = json.loads((tmp_path / "unix" / "plan.json").read_text())
    assert set(plan["sockets"]) == {RUNNER} | ({"plant", "control"} if groups else {"motor", "bridge", "speed", "pid"})
    assert not any(os.path.exists(p) for p in plan["sockets"].values())  # (removed at the end)
    assert (tmp_path / "unix" / "recording.mcap").read_bytes() == (tmp_path / "inproc" / "recording.mcap").read_bytes()


LOUD = """\
name: loud
duration: 30ms
rig:
  nodes:
    - {name: loud, type: "tests.nodes:Loud", period: 1ms, params: {chars: 150000}}
    - {name: a, type: "tests.nodes:Counter", period: 1ms}
wiring:
  - a/out -> a/inp
"""


def test_frames_over_64_kib_reach_the_recording(tmp_path):
    """A node logging 150 kB a step: its frames (up to 16 steps batched) cross to the runner whole."""
    path = tmp_path / "loud.yaml"
    path.write_text(LOUD)
    linked = _run(path, tmp_path / "unix", "--layout", "procs", env={direct.LINKS_ENV: "unix"})
    assert linked.returncode == 0, linked.stderr
    one = _run(path, tmp_path / "inproc")
    assert one.returncode == 0, one.stderr
    logs = [m for m in iter_messages(str(tmp_path / "unix" / "recording.mcap")) if m[0] == "loud/log"]
    assert len(logs) == 31 and all(len(m[4]) > 150_000 for m in logs)  # (0 to 30 ms, both ends in)
    assert (tmp_path / "unix" / "recording.mcap").read_bytes() == (tmp_path / "inproc" / "recording.mcap").read_bytes()


def test_a_killed_node_process_is_named_within_the_stall_timeout(tmp_path, monkeypatch):
    """SIGKILL of a node process mid-run: its sockets close, and the runner ends the run naming it."""
    monkeypatch.setenv(direct.LINKS_ENV, "unix")
    path = tmp_path / "frozen.yaml"
    path.write_text(FROZEN)
    out = tmp_path / "o"
    proc = _start(path, out, "--layout", "procs")
    assert json.loads((out / "plan.json").read_text())["sockets"]
    (pid,) = [p for p in _left_behind(out) if b"a" in _args(p)]
    os.kill(pid, signal.SIGKILL)
    killed = time.monotonic()
    _, stderr = proc.communicate(timeout=60)
    took = time.monotonic() - killed
    error = " ".join(stderr.split())
    assert proc.returncode == FAULT, stderr
    assert "node process 'a'" in error and ("code -9" in error or "lost node process 'a'" in error), error
    assert "stalled" not in error and took < 3 + 10, took  # (named as lost, not as a stall; a loaded machine's teardown)
    assert _gone(out, 5.0) == []


def test_a_reader_that_does_not_read_never_blocks_the_writer():
    """A frozen reader (here: one that never reads): the writer's sends return at once, what its socket does
    not take waits, in order, and goes once the reader reads again."""
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    writer, reader = sockets.FrameSockets(), sockets.FrameSockets()
    writer.add(a, "reader", reads_mine=True)
    reader.add(b, "writer", reads_mine=False)
    t0 = time.monotonic()
    for i in range(40):
        writer.send(_frame(i, 500_000))  # 20 MB: far more than a socket's buffer
    assert time.monotonic() - t0 < 5 and writer.holding
    got: list[bytes] = []
    deadline = time.monotonic() + 30
    while len(got) < 40 and time.monotonic() < deadline:
        writer.wait(0)
        reader.wait(0.05)
        got.extend(p for _k, p in reader.take())
    assert got == [_frame(i, 500_000) for i in range(40)] and not writer.holding
    writer.close()
    reader.close()


def test_a_killed_runner_leaves_no_socket_directory(tmp_path, monkeypatch):
    """The socket paths are removed once every process is connected (a connected socket outlives its path):
    a runner SIGKILLed mid-run leaves no ``hil-sock-*`` directory in the temporary directory, and its node
    processes end with it."""
    monkeypatch.setenv(direct.LINKS_ENV, "unix")
    tmp = tmp_path / "t"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    path = tmp_path / "frozen.yaml"
    path.write_text(FROZEN)
    out = tmp_path / "o"
    proc = _start(path, out, "--layout", "procs")
    where = os.path.dirname(next(iter(json.loads((out / "plan.json").read_text())["sockets"].values())))
    assert os.path.dirname(where) == str(tmp)  # (the run made its directory here)
    assert not os.path.exists(where)  # running, and its paths gone already
    proc.kill()
    proc.communicate(timeout=30)
    assert _gone(out, 10.0) == []
    assert [p.name for p in tmp.iterdir() if p.name.startswith("hil-sock-")] == []
