"""hil.engine.inbox over real Zenoh sessions: frames from another session come through the FIFO, a sample of
another subscription wakes a blocked wait, a wait past its timeout is woken by the tagged no-op frame, and
an undeclared FIFO ends the waits instead of hanging them."""

from __future__ import annotations

import time
import uuid

from hil.bus.auth import RunSecret
from hil.bus.session import BusConfig, free_tcp_endpoint, open_session
from hil.engine import protocol
from hil.engine.inbox import Inbox

WAKE = protocol.encode(protocol.Frame(acks=[]))


def _pair():
    endpoint = free_tcp_endpoint()
    return (open_session(BusConfig(listen=[endpoint])),
            open_session(BusConfig(listen=[], connect=[endpoint])))


def _matched(pub) -> None:
    for _ in range(500):
        if pub.matching_status.matching:
            return
        time.sleep(0.01)
    raise AssertionError("the subscription never reached the other session")


def test_fifo_frames_wakes_and_close():
    base = f"test/inbox/{uuid.uuid4().hex}"
    frames, ctl = f"{base}/ack/peer", f"{base}/ctl"
    signer = RunSecret.new().signer()
    tag = signer.tag(frames, WAKE)
    a_cm, b_cm = _pair()
    with a_cm as mine, b_cm as other:
        inbox = Inbox()
        sub = inbox.subscribe_fifo(mine, frames, frames, WAKE, tag)
        ctl_sub = mine.declare_subscriber(ctl, inbox.callback())
        try:
            # a frame from the other session comes through the FIFO
            pub = other.declare_publisher(frames)
            _matched(pub)
            pub.put(b'{"acks":[]}', attachment=b"x")
            got = inbox.get(5.0)
            assert got is not None and got.payload.to_bytes() == b'{"acks":[]}' and got.attachment.to_bytes() == b"x"

            # nothing comes: the wait is woken by the no-op frame, tagged with the run's secret
            woke = inbox.get(0.05)
            assert woke is not None and woke.payload.to_bytes() == WAKE
            assert signer.verify(str(woke.key_expr), WAKE, woke.attachment.to_bytes())
            assert list(inbox.drain()) == []

            # a sample of another subscription (the runner's word) wakes a wait that blocks on the FIFO
            cpub = other.declare_publisher(ctl)
            _matched(cpub)
            cpub.put(b"go")
            seen = []
            for _ in range(3):  # the wake frame first, then the word itself from the queue
                sample = inbox.get(5.0)
                seen.extend(s.payload.to_bytes() for s in ([sample] if sample is not None else []))
                seen.extend(s.payload.to_bytes() for s in inbox.drain())
                if b"go" in seen:
                    break
            assert b"go" in seen
        finally:
            ctl_sub.undeclare()
            sub.undeclare()
        assert inbox.get(0.01) is None  # undeclared: the wait ends, nothing more comes
        inbox.close()


def test_without_fifo_the_queue_times_out():
    inbox = Inbox()
    assert inbox.get(0.001) is None
    assert list(inbox.drain()) == []


def test_a_groups_run_receiving_through_the_fifo_records_the_bytes_of_one_process(tmp_path):
    """``HIL_FRAME_RECEIVE=fifo`` (opt-in): the CAN slice in two process groups, its frames through the FIFO,
    records what the same run in one process records."""
    import os
    import subprocess
    import sys

    from tests.conftest import ROOT

    groups = ["rig.nodes.motor.process=plant", "rig.nodes.bridge.process=plant",
              "rig.nodes.speed.process=control", "rig.nodes.pid.process=control"]

    def run(out, *extra, env=None):
        return subprocess.run([sys.executable, "-m", "hil.cli", "run", str(ROOT / "scenarios" / "motor_speed_pid.yaml"),
                               "--set", "duration=300ms", "--set", "checks=[]", "--out", str(out), "-q", *extra],
                              cwd=ROOT, env=dict(os.environ, **(env or {})), capture_output=True, text=True, timeout=240)

    fifo = run(tmp_path / "fifo", "--layout", "procs", *[a for g in groups for a in ("--set", g)],
               env={"HIL_FRAME_RECEIVE": "fifo", "HIL_NODE_LINKS": "router"})  # (the FIFO is on Zenoh's path)
    assert fifo.returncode == 0, fifo.stderr
    one = run(tmp_path / "inproc")
    assert one.returncode == 0, one.stderr
    assert (tmp_path / "fifo" / "recording.mcap").read_bytes() == (tmp_path / "inproc" / "recording.mcap").read_bytes()
