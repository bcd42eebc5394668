"""udp_multicast on loopback: own echoes filtered, sender timestamps kept, and a lockstep run across two processes
whose decoded traffic is identical to the same run on the in-process virtual bus."""

import json
import os
import random
import socket
import subprocess
import sys
import textwrap
import time

import can
import msgspec
import pytest

from hil import devices
from hil.devices import ResolvedDevice, RunInfo
from hil.drivers.can.bridge import CanBridge
from hil.drivers.can.dbc import MOTOR_DBC
from hil.drivers.can.motor_encoder import MotorEncoder
from hil.drivers.can.port import CanPort
from hil.node import NodeContext, StallError
from hil.testing import Harness


def udp_device():
    """An emulated can0 as the procs layout resolves it (``hil_udp_multicast`` on loopback), for a fresh run."""
    run_id = f"udp-test-{os.getpid()}-{random.randrange(1 << 30)}"
    kind = devices.kind("can")
    config = msgspec.convert({"can": "emulated"}, kind.Config)
    return ResolvedDevice("can0", "can", True, kind.resolve("can0", config, RunInfo(run_id, "procs")), kind)


def port(dev, name="can0"):
    return CanPort(name, dev.settings).open()


def _loopback_ok():
    try:
        p = port(udp_device(), "probe")
    except Exception:
        return False
    p.close()
    return True


pytestmark = pytest.mark.skipif(not _loopback_ok(), reason="IPv4 multicast on 127.0.0.1 is not available here")


def frame(can_id, *data):
    return can.Message(arbitration_id=can_id, is_extended_id=False, data=bytes(data))


def test_socket_stays_on_loopback():
    p = port(udp_device())
    try:
        sock = p.bus._multicast._socket
        assert socket.inet_ntoa(sock.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, 4)) == "127.0.0.1"
        assert sock.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL) == 0
        assert sock.getsockname()[0] == p.config["channel"]  # bound to the group, not to every address
    finally:
        p.close()


def test_own_echoes_are_filtered_and_timestamps_kept():
    dev = udp_device()
    a, b = port(dev), port(dev)
    assert a.config["interface"] == "hil_udp_multicast" and a.echoes
    try:
        for k in range(3):
            a.send(frame(0x10, k), k * 1_000_000)
        b.send(frame(0x20, 7), 2_000_000)
        b.send(frame(0x20, 8), 2_000_000)
        # before a's next step: the others (b) sent 2; a receives those plus its own 3 echoes
        a.sync(b.sent, 2.0)
        got = a.receive()
        assert [(m.arbitration_id, m.data[0], m.timestamp) for m in got] == [(0x20, 7, 0.002), (0x20, 8, 0.002)]
        assert a.stats["echoes"] == 3 and a.taken == 5
        b.sync(a.sent, 2.0)
        assert [(m.data[0], m.timestamp) for m in b.receive()] == [(0, 0.0), (1, 0.001), (2, 0.002)]
        assert b.stats["echoes"] == 2
    finally:
        a.close()
        b.close()


MOTOR_SIDE = textwrap.dedent(
    """
    import json, sys
    from hil import devices
    from hil.devices import ResolvedDevice
    from hil.drivers.can.motor_encoder import MotorEncoder
    from hil.node import NodeContext
    from hil.testing import Harness
    settings, steps = json.loads(sys.argv[1]), int(sys.argv[2])
    dev = ResolvedDevice("can0", "can", True, settings, devices.kind("can"))
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0", noise_counts=3.0),
                      NodeContext(name="motor", seed=42, layout="procs", devices={"can0": dev}))
    h = Harness(me, periods={"motor": "1ms"}).start()  # the port opens here
    print("ready", flush=True)
    sys.stdin.readline()  # every port of the run is open: time may start (frames sent earlier are lost)
    for k in range(steps):
        t = k * 1_000_000
        # the harness counts only this process's senders: sync on the bridge's frames in the other process as
        # a run's transport would (it sends one a step: k before step k); the harness's own sync adds none
        me.port.sync(k, 10.0, t)
        h.run(until=t + 1)
    h.close()
    print(json.dumps({"omega": h.values("omega"), "stats": me.stats, "port": me.port.stats}), flush=True)
    """
)


def _bridge_run(dev, steps, started=None):
    """The controller side alone (the motor ECU in another process): a bridge sending 6 V, then -3 V from the
    middle on, recording decoded counts (one frame a step)."""
    br = CanBridge("ctl", CanBridge.Params(device="can0", dbc=MOTOR_DBC, node="ControllerECU"),
                   NodeContext(name="ctl", layout="procs", devices={"can0": dev}))
    with Harness(br, periods={"ctl": "1ms"}) as h:
        _commands(h, steps)
        h.start()  # the port opens here
        if started is not None:
            started()
        for k in range(steps):
            t = k * 1_000_000
            br.port.sync(k, 10.0, t)  # the motor, in the other process, sends one frame a step
            h.run(until=t + 1)
    return _counts(h), br.stats


def _commands(h, steps):
    h.feed("ctl/MotorCommand.Voltage", 6.0, at=0)  # visible from the step at 1 ms on
    h.feed("ctl/MotorCommand.Voltage", -3.0, at=steps // 2 * 1_000_000)


def _counts(h):
    return [(t, msg.value) for t, msg in h.published("ctl/EncoderFeedback.Count")]


def test_two_processes_match_the_in_process_run():
    steps = 400
    # reference: both nodes in this process on the in-process virtual bus, on the engine (Jacobi: the motor
    # syncs on the k frames the bridge sent before step k, the bridge on the motor's)
    ctl = CanBridge("ctl", CanBridge.Params(device="can0", dbc=MOTOR_DBC, node="ControllerECU"))
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0", noise_counts=3.0), NodeContext(name="motor", seed=42))
    with Harness([ctl, me], devices={"can0": {"can": "emulated"}}, periods={"ctl": "1ms", "motor": "1ms"}) as h:
        assert me.ctx.devices["can0"]["interface"] == "hil_virtual"
        _commands(h, steps)
        h.run(until=steps * 1_000_000)
    ref_counts, ref_omega = _counts(h), h.values("motor/omega")
    assert len(ref_counts) == steps - 1 and len(set(c for _, c in ref_counts)) > 50
    assert len(ref_omega) == steps

    # the same, the motor ECU in another process over udp_multicast on loopback
    dev = udp_device()
    child = subprocess.Popen(
        [sys.executable, "-c", MOTOR_SIDE, json.dumps(dev.settings), str(steps)],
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


def test_fd_frames_on_a_classic_bus_are_counted_and_named_in_the_stall():
    dev = udp_device()
    fd = CanPort("can0", {**dev.settings, "fd": True}).open()
    classic = CanPort("can0", {**dev.settings, "options": {**dev.settings["options"], "fd": False}}).open()
    try:
        fd.send(can.Message(arbitration_id=0x10, is_fd=True, data=bytes(16)), 0)
        with pytest.raises(StallError, match="1 CAN FD frames dropped: the device is not fd"):
            classic.sync(fd.sent, 0.5, 1_000_000)
        assert classic.bus_stats()["fd_dropped"] == 1
    finally:
        fd.close()
        classic.close()


def test_a_datagram_that_is_not_a_frame_is_counted_and_the_next_frames_still_arrive():
    """recv_nowait (the port's drain, without select) counts garbage as bad_packets and goes on."""
    dev = udp_device()
    a, b = port(dev), CanPort("can0", dev.settings, clock="realtime").open()
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
        a.send(frame(0x10, 1), 0)
        raw.sendto(b"\xc1 not msgpack", (dev.settings["channel"], dev.settings["options"]["port"]))
        a.send(frame(0x10, 2), 1_000_000)
        got = []
        for _ in range(200):
            got += b.receive()
            if len(got) == 2:
                break
            time.sleep(0.005)
        assert [m.data[0] for m in got] == [1, 2] and b.stats["bad_packets"] == 1
    finally:
        raw.close()
        a.close()
        b.close()


def _fields(m):
    return (m.timestamp, m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.is_error_frame, m.channel, m.dlc,
            bytes(m.data), m.is_fd, m.bitrate_switch, m.error_state_indicator)


def test_an_unstamped_outside_frame_gets_its_kernel_receive_time_in_real_time():
    """A peer that leaves python-can's timestamps at 0 (real time, hil_udp_multicast): frames that arrive
    50 ms apart but are read in one step (a late step, a loaded machine) keep their spacing, from the kernel's
    receive time (SO_TIMESTAMPNS, as stock udp_multicast stamps every frame) -- not all the receiving step's
    time, which made encoder.speed divide by zero-length intervals."""
    import time

    dev = udp_device()
    now = [5_000_000_000]  # the node's clock: one step, long after the frames came
    p = CanPort("can0", dev.settings, clock="realtime", owner="bridge", now=lambda: now[0]).open()
    peer = can.Bus(interface="hil_udp_multicast", channel=dev.settings["channel"], port=dev.settings["options"]["port"])
    try:
        for k in range(4):
            peer.send(can.Message(arbitration_id=0x181, is_extended_id=False, data=bytes([k]), timestamp=0.0))
            time.sleep(0.05)
        time.sleep(0.1)
        got = p.receive()
    finally:
        peer.shutdown()
        p.close()
    assert [m.data[0] for m in got] == [0, 1, 2, 3] and p.stats["restamped"] >= 3
    gaps = [b.timestamp - a.timestamp for a, b in zip(got, got[1:])]
    assert all(0.045 < g < 1.0 for g in gaps[1:]), gaps  # (the first frame sets the stamps, the others follow)
    assert got[-1].timestamp <= now[0] / 1e9 + 1e-6  # on the node's clock, not after the step that read it


def test_carried_frames_are_the_frames_the_group_delivers():
    """Across processes in virtual time the engine carries a port's frames in its acknowledgements (JSON):
    what ``deliver`` hands the other port is field for field what the group delivered (FD, BRS, ESI, remote,
    extended IDs, error frames), the run's own frames never come back from the group, and a listener on the
    group still hears them (from the mirror address)."""
    from hil.engine import protocol

    kind = devices.kind("can")
    run_id = f"udp-carry-{os.getpid()}-{random.randrange(1 << 30)}"
    dev = ResolvedDevice("can0", "can", True, kind.resolve("can0", msgspec.convert({"can": "emulated", "fd": True}, kind.Config),
                                                           RunInfo(run_id, "procs")), kind)
    frames = [can.Message(arbitration_id=0x18FF1234, is_extended_id=True, data=b"\x01\x02"),
              can.Message(arbitration_id=0x123, is_extended_id=False, is_remote_frame=True, dlc=4),
              can.Message(arbitration_id=0x7A, is_extended_id=False, is_fd=True, bitrate_switch=True,
                          error_state_indicator=True, data=bytes(range(12))),
              can.Message(arbitration_id=0x0, is_extended_id=False, is_error_frame=True, data=b"\x00" * 8)]
    plain_tx, plain_rx = CanPort("can0", dev.settings, owner="a").open(), CanPort("can0", dev.settings, owner="b").open()
    a, b = CanPort("can0", dev.settings, owner="a"), CanPort("can0", dev.settings, owner="b")
    assert a.carry() and b.carry()
    a.open(), b.open()
    listener = can.Bus(interface="hil_udp_multicast", channel=dev.settings["channel"], port=dev.settings["options"]["port"], fd=True)
    try:
        for k, f in enumerate(frames):
            plain_tx.send(f, k * 1_000_000)
        plain_rx.sync(plain_tx.sent, 2.0)
        for k, f in enumerate(frames):
            a.send(can.Message(**{s: getattr(f, s) for s in ("arbitration_id", "is_extended_id", "is_remote_frame",
                                                             "is_error_frame", "dlc", "data", "is_fd", "bitrate_switch",
                                                             "error_state_indicator")}), k * 1_000_000)
        ack = protocol.Ack(node="a", t=3_000_000, traffic={"can0": msgspec.Raw(a.carried())})
        wire = msgspec.json.decode(protocol.encode(protocol.Frame(acks=[ack])), type=protocol.Frame).acks[0]
        with pytest.raises(ValueError):  # not the number of frames the counts say: nothing delivered
            b.deliver("a", bytes(wire.traffic["can0"]), 3)
        b.deliver("a", bytes(wire.traffic["can0"]), 4)
        b.sync(a.sent, 2.0, 4_000_000)
        expected = plain_rx.receive()  # (sorted by ID, as b's batch)
        got = b.receive()
        assert [_fields(m) for m in got] == [_fields(m) for m in expected]
        assert b.stats["echoes"] == 0 and a.carried() is None and b.taken == 4
        heard = []
        while (m := listener.recv(0.5)) is not None:
            heard.append(m)
        assert sum(m.channel == a.mark for m in heard) == 8  # plain_tx's (owner a too) and a's mirrored
        assert a.mark.startswith("hil:") and a.mark != "hil:a"  # hil:<the run's token>:a
    finally:
        for p in (plain_tx, plain_rx, a, b):
            p.close()
        listener.shutdown()


def test_the_transport_carries_frames_only_as_the_counts_say():
    """A node process's transport (real Zenoh session) carries the CAN frames of a device shared with another
    process: an acknowledgement's frames reach the local port; an acknowledgement whose frames do not match
    the counts it adds (frames without a count that moved or the other way round, a device its node does not use,
    frames with ``done``) is dropped as inconsistent; one whose frames do not decode as frames, or are not as
    many as its count adds, as malformed: none of them delivers anything."""
    import zenoh

    from hil.bus.session import BusConfig, make_config
    from hil.engine import protocol
    from hil.engine.host import NodeHost
    from hil.engine.follower import ZenohFollower
    from hil.engine.system import Member, System
    from hil.node import Node

    dev = udp_device()

    class User(Node):
        def setup(self):
            self.port = CanPort("can0", dev.settings, owner=self.name)
            self.exchanges.append(self.port)

    manifest = {"exchanges": ["can0"], "outputs": {}}
    members = [Member(n, lambda n=n: User(n), 1_000_000, process=f"p{n}", manifest=manifest) for n in ("a", "b")]
    system = System(run_id=f"carry-{os.getpid()}", end_ns=10_000_000, members=members)
    session = zenoh.open(make_config(BusConfig(listen=[])))
    host = NodeHost(members[1])
    host.setup()
    transport = ZenohFollower(system, session, ["b"])
    try:
        transport.wire([host])
        host.open()
        assert host.node.port.carrying
        frame = [0, [0x181, 0, 8, "00" * 8]]  # [t_ns, [ID, flags, DLC, data]]

        def ack(t, sent, traffic=None, **kw):
            raw = {dev: msgspec.Raw(msgspec.json.encode(frames)) for dev, frames in (traffic or {}).items()}
            return protocol.Ack(node="a", t=t, sent={"can0": sent}, traffic=raw, **kw)

        assert transport.link.consistent("pa", ack(0, 1, {"can0": [frame]})) is None
        for bad in (ack(0, 1), ack(0, 0, {"can0": [frame]}),
                    ack(0, 1, {"can0": [frame], "can1": [frame]}), ack(0, 1, {"can0": [frame]}, done=True)):
            assert transport.link.consistent("pa", bad) == "inconsistent", bad
        transport.link.apply("pa", [ack(0, 0, {"can0": [frame]}), ack(0, 1, {"can0": [[0, [0x181, "x", 8, "00"]]]}),
                                ack(0, 2, {"can0": [frame]}), ack(0, 1, {"can0": [frame]})])
        assert transport.dropped["inconsistent"] == 1 and transport.dropped["malformed"] == 2
        mark = host.node.port.run_mark + "a"
        assert [(m.arbitration_id, m.channel, m.timestamp) for _, m in host.node.port._delivered] == [(0x181, mark, 0.0)]
    finally:
        host.close()
        transport.close()
        session.close()
