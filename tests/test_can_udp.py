"""udp_multicast on loopback: own echoes filtered, sender timestamps kept, and a lockstep run across two processes
whose decoded traffic is identical to the same run on the in-process virtual bus."""

import json
import os
import random
import socket
import subprocess
import sys
import textwrap

import can
import pytest

from hil.drivers.can.port import CanPort
from hil.drivers.can.testing import virtual_device


def udp_device():
    rnd = random.Random(os.getpid() * 7919 + random.randrange(1 << 30))
    return {
        "kind": "can", "interface": "udp_multicast", "channel": f"239.{rnd.randrange(100, 200)}.{rnd.randrange(256)}.{rnd.randrange(1, 255)}",
        "bitrate": None, "fd": False, "emulated": True, "options": {"port": rnd.randrange(40000, 60000)},
    }


def _loopback_ok():
    try:
        p = CanPort("probe", udp_device())
    except Exception:
        return False
    p.close()
    return True


pytestmark = pytest.mark.skipif(not _loopback_ok(), reason="IPv4 multicast on 127.0.0.1 is not available here")


def frame(can_id, *data):
    return can.Message(arbitration_id=can_id, is_extended_id=False, data=bytes(data))


def test_socket_stays_on_loopback():
    p = CanPort("can0", udp_device())
    try:
        sock = p.bus._multicast._socket
        assert socket.inet_ntoa(sock.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, 4)) == "127.0.0.1"
        assert sock.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL) == 0
        assert sock.getsockname()[0] == p.config["channel"]  # bound to the group, not to every address
    finally:
        p.close()


def test_own_echoes_are_filtered_and_timestamps_kept():
    dev = udp_device()
    a, b = CanPort("can0", dev), CanPort("can0", dev)
    try:
        for k in range(3):
            a.send(frame(0x10, k), k * 1_000_000)
        b.send(frame(0x20, 7), 2_000_000)
        b.send(frame(0x20, 8), 2_000_000)
        # before a's next step: the others (b) sent 2; a receives those plus its own 3 echoes
        a.sync(b.sent, 2.0)
        got = a.receive()
        assert [(m.arbitration_id, m.data[0], m.timestamp) for m in got] == [(0x20, 7, 0.002), (0x20, 8, 0.002)]
        assert a.stats["echoes"] == 3 and a.raw_received == 5
        b.sync(a.sent, 2.0)
        assert [(m.data[0], m.timestamp) for m in b.receive()] == [(0, 0.0), (1, 0.001), (2, 0.002)]
        assert b.stats["echoes"] == 2
    finally:
        a.close()
        b.close()


MOTOR_SIDE = textwrap.dedent(
    """
    import json, sys
    from hil.drivers.can.motor_encoder import MotorEncoder
    from hil.node import NodeContext
    dev, steps = json.loads(sys.argv[1]), int(sys.argv[2])
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0", noise_counts=3.0),
                      NodeContext(name="motor", seed=42, layout="procs", devices={"can0": dev}))
    me.setup()
    omega = []
    me.outputs["omega"]._sink = lambda port, header, payload: omega.append(payload.decode())
    me.start(0)
    print("ready", flush=True)
    sys.stdin.readline()  # every port of the run is open: time may start (frames sent earlier are lost)
    for k in range(steps):
        t = k * 1_000_000
        me.port.sync(k, 10.0, t)  # the bridge sends one frame a step: k frames before step k
        me.now_ns = t
        me.step(t)
    me.stop()
    print(json.dumps({"omega": omega, "stats": me.stats, "port": me.port.stats}), flush=True)
    """
)


def _bridge_run(dev, steps, motor_step=None, started=None):
    """The controller side: a bridge sending 6 V then -3 V, recording decoded counts (one frame a step)."""
    from hil.bus import codec
    from hil.bus.header import Header
    from hil.bus.schemas import Scalar
    from hil.drivers.can.bridge import CanBridge
    from hil.drivers.can.dbc import MOTOR_DBC
    from hil.node import NodeContext

    br = CanBridge("ctl", CanBridge.Params(device="can0", dbc=MOTOR_DBC, node="ControllerECU"),
                   NodeContext(name="ctl", devices={"can0": dev}))
    br.setup()
    counts = []
    br.outputs["EncoderFeedback.Count"]._sink = lambda port, header, payload: counts.append((header.t_ns, payload.decode()))
    br.start(0)
    if started is not None:
        started()
    volts = br.inputs["MotorCommand.Voltage"]
    for k in range(steps):
        t = k * 1_000_000
        if k in (0, steps // 2):
            volts._deliver(t, k, Header(t, k, "src"), codec.encode(Scalar(value=6.0 if k == 0 else -3.0)))
        br.port.sync(k, 10.0, t)  # the motor sends one frame a step
        br.now_ns = t
        volts._advance(t)
        br.step(t)
        if motor_step is not None:
            motor_step(k, t)
    br.stop()
    return counts, br.stats


def test_two_processes_match_the_in_process_run():
    steps = 400
    # reference: both nodes in this process on the virtual bus, same lockstep
    from hil.drivers.can.motor_encoder import MotorEncoder
    from hil.node import NodeContext

    vdev = virtual_device()
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0", noise_counts=3.0),
                      NodeContext(name="motor", seed=42, devices={"can0": vdev}))
    me.setup()
    ref_omega = []
    me.outputs["omega"]._sink = lambda port, header, payload: ref_omega.append(payload.decode())
    me.start(0)

    def motor_step(k, t):  # the motor steps at the same t, after the bridge (Jacobi: it syncs on k frames)
        me.port.sync(k, 5.0, t)
        me.now_ns = t
        me.step(t)

    ref_counts, _ = _bridge_run(vdev, steps, motor_step)
    me.stop()
    assert len(ref_counts) == steps - 1 and len(set(c for _, c in ref_counts)) > 50

    # the same, the motor ECU in another process over udp_multicast on loopback
    dev = udp_device()
    child = subprocess.Popen(
        [sys.executable, "-c", MOTOR_SIDE, json.dumps(dev), str(steps)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=os.path.dirname(os.path.dirname(__file__)),
    )

    def go():
        child.stdin.write("go\n")
        child.stdin.flush()

    try:
        assert child.stdout.readline().strip() == "ready"
        counts, stats = _bridge_run(dev, steps, started=go)
        out, _ = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == 0
    result = json.loads(out.strip().splitlines()[-1])
    assert counts == ref_counts  # bit-identical decoded traffic, noise included
    assert result["omega"] == ref_omega
    assert result["port"]["echoes"] == steps - 1 and stats["unknown_id"] == 0
