"""The emulated X3D answers a pymavlink ground station over real UDP on 127.0.0.1; the driver counts bad
packets and detects link loss. Nodes are stepped by hand with a real-time context (no framework
exchange), the GCS is plain pymavlink (mavutil)."""

from __future__ import annotations

import math
import socket
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from hil.drivers.mavlink.autopilot import DEFAULT_PARAMS
from hil.testing import Harness
from hil.drivers.mavlink.vehicle import MavlinkVehicle
from hil.drivers.mavlink.x3d import EmulatedX3D
from hil.node import NodeError
from tests.gcs import StepsUntil

KEY = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff"


def _harness(node, run_id, period):
    """The node on the framework's engine, its device emulated, reading what the outside peer sent."""
    return Harness(node, devices={"x3d": {"mavlink": "emulated"}}, run_id=run_id, periods={node.name: period},
                   sync=False).start()


class Sim(StepsUntil):
    """An emulated X3D stepped at 5 ms of simulated time, and a pymavlink GCS on its driver port."""

    def __init__(self, run_id, signing=False, gcs_key=None, **params):
        p = EmulatedX3D.Params(device="x3d", signing_key=KEY if signing else None, **params)
        self.veh = EmulatedX3D("x3d", p)
        self.h = _harness(self.veh, run_id, "5ms")
        vport, dport = ports(self.veh)
        self.gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{dport}", source_system=255, source_component=190,
                                              dialect="common")
        if gcs_key is not None:
            self.gcs.setup_signing(bytes.fromhex(gcs_key), sign_outgoing=True)
        self.t = 0
        self.seen: list = []
        self.vport = vport

    def step(self, n=1):
        for _ in range(n):
            self.h.run(until=self.t + 1)
            self.t += 5_000_000
            while (m := self.gcs.recv_match(blocking=False)) is not None:
                self.seen.append(m)


    def heartbeat(self):
        self.gcs.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def command(self, cmd, *prm):
        prm = list(prm) + [0.0] * (7 - len(prm))
        self.gcs.mav.command_long_send(1, 1, cmd, 0, *prm)

    def close(self):
        self.h.close()
        self.gcs.close()


@pytest.fixture
def sim(request):
    s = Sim(f"gcs-{request.node.name}-{time.monotonic_ns()}")
    yield s
    s.close()


def _ack(cmd):
    return lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd


def test_heartbeat_params_arm_takeoff_and_telemetry(sim):
    hb = sim.until(lambda m: m.get_type() == "HEARTBEAT")
    assert hb.type == M.MAV_TYPE_QUADROTOR and hb.autopilot == M.MAV_AUTOPILOT_PX4
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    sim.heartbeat()
    # parameter protocol: list, set, read
    sim.gcs.mav.param_request_list_send(1, 1)
    sim.step(2)
    names = {m.param_id: m for m in sim.seen if m.get_type() == "PARAM_VALUE"}
    assert len(names) == len(DEFAULT_PARAMS) and all(m.param_count == len(DEFAULT_PARAMS) for m in names.values())
    sim.seen.clear()
    sim.gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 1.0, M.MAV_PARAM_TYPE_REAL32)
    pv = sim.until(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "MIS_TAKEOFF_ALT")
    assert pv.param_value == 1.0
    # AUTOPILOT_VERSION on request
    sim.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    av = sim.until(lambda m: m.get_type() == "AUTOPILOT_VERSION")
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    # arm with COMMAND_ACK
    sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert sim.until(_ack(M.MAV_CMD_COMPONENT_ARM_DISARM)).result == M.MAV_RESULT_ACCEPTED
    sim.until(lambda m: m.get_type() == "HEARTBEAT" and m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    # takeoff (altitude from MIS_TAKEOFF_ALT)
    sim.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
    assert sim.until(_ack(M.MAV_CMD_NAV_TAKEOFF)).result == M.MAV_RESULT_ACCEPTED
    for _ in range(10):  # keep the link alive for 5 s of flight
        sim.heartbeat()
        sim.step(100)
    latest = {}
    sim.step(40)
    for m in sim.seen:
        latest[m.get_type()] = m
    lp = latest["LOCAL_POSITION_NED"]
    assert abs(lp.z + 1.0) < 0.05 and abs(lp.x) < 0.01 and abs(lp.y) < 0.01 and abs(lp.vz) < 0.1
    att = latest["ATTITUDE"]
    assert abs(att.roll) < 0.01 and abs(att.pitch) < 0.01 and abs(att.yaw - math.pi / 2) < 0.01
    imu = latest["HIGHRES_IMU"]
    assert abs(imu.zacc + 9.807) < 0.2 and abs(imu.xacc) < 0.2
    gp = latest["GLOBAL_POSITION_INT"]
    assert abs(gp.relative_alt - 1000) < 50 and abs(gp.lat / 1e7 - 47.397742) < 1e-6
    assert latest["EXTENDED_SYS_STATE"].landed_state == M.MAV_LANDED_STATE_IN_AIR
    assert modes_name(latest["HEARTBEAT"].custom_mode) == "hold"
    # set message interval: ATTITUDE off
    sim.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1)
    sim.until(_ack(M.MAV_CMD_SET_MESSAGE_INTERVAL))
    sim.seen.clear()
    sim.step(50)
    assert not any(m.get_type() == "ATTITUDE" for m in sim.seen)
    # land and disarm by itself
    sim.command(M.MAV_CMD_NAV_LAND)
    sim.until(_ack(M.MAV_CMD_NAV_LAND))
    for _ in range(8):
        sim.heartbeat()
        sim.step(100)
    assert not sim.veh.pilot.armed and sim.veh.pilot.s["z"] == 0.0


def modes_name(custom):
    from hil.drivers.mavlink.modes import name_of

    return name_of(custom)


def test_link_loss_failsafe_lands_and_disarms(sim):
    sim.until(lambda m: m.get_type() == "HEARTBEAT")
    sim.heartbeat()
    sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    sim.until(_ack(M.MAV_CMD_COMPONENT_ARM_DISARM))
    sim.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 488.0 + 1.5)
    sim.until(_ack(M.MAV_CMD_NAV_TAKEOFF))
    sim.heartbeat()
    sim.step(500)  # 2.5 s: climbing, GCS still fresh
    assert sim.veh.pilot.s["z"] > 0.8 and sim.veh.pilot.mode in ("takeoff", "hold")
    text = sim.until(lambda m: m.get_type() == "STATUSTEXT" and "link lost" in m.text, max_s=3)
    assert "landing" in text.text
    assert sim.veh.pilot.mode == "land"
    sim.step(1000)
    # landed and disarmed: back in the mode before the failsafe, as PX4 after an autonomous landing (PR 19720)
    assert sim.veh.pilot.mode == "hold" and not sim.veh.pilot.armed and sim.veh.pilot.s["z"] == 0.0


def test_signing_rejects_unsigned_commands(request):
    run = f"sign-{time.monotonic_ns()}"
    s = Sim(run, signing=True)
    try:
        s.until(lambda m: m.get_type() == "HEARTBEAT")
        s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # unsigned
        s.step(20)
        assert not any(m.get_type() == "COMMAND_ACK" for m in s.seen)
        assert not s.veh.pilot.armed
        assert s.veh.ep.counts["unsigned_rejected"] >= 1
        # the same command, signed with the right key, is accepted
        s.gcs.setup_signing(bytes.fromhex(KEY), sign_outgoing=True)
        s.gcs.mav.signing.timestamp = s.veh.ep.mav.signing.timestamp  # same clock base as the vehicle
        s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert s.until(_ack(M.MAV_CMD_COMPONENT_ARM_DISARM)).result == M.MAV_RESULT_ACCEPTED
        assert s.veh.pilot.armed
        # a wrong key is rejected too
        s.gcs.setup_signing(b"\x01" * 32, sign_outgoing=True)
        s.gcs.mav.signing.timestamp = s.veh.ep.mav.signing.timestamp + 10
        s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
        s.step(20)
        assert s.veh.pilot.armed and s.veh.ep.counts["bad_signature"] >= 1
    finally:
        s.close()


def ports(node) -> tuple[int, int]:
    """The loopback ports (vehicle, driver) the OS gave the node's emulated device ``x3d`` for this run."""
    dev = node.ctx.devices["x3d"]
    return dev["vehicle_port"], dev["driver_port"]


class FakeVehicle:
    """A raw UDP socket on the emulated vehicle port of the driver ``drv``, speaking pymavlink as system 1."""

    def __init__(self, drv):
        self.vport, self.dport = ports(drv)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", self.vport))
        self.mav = M.MAVLink(None, 1, 1)

    def send(self, msg):
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.sock.sendto(buf, ("127.0.0.1", self.dport))
        return buf

    def raw(self, data):
        self.sock.sendto(data, ("127.0.0.1", self.dport))

    def heartbeat(self):
        return self.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 0, 0, 3, 3))


def _driver(run_id, **params):
    drv = MavlinkVehicle("fc", MavlinkVehicle.Params(device="x3d", **params))
    drv.harness = _harness(drv, run_id, "10ms")
    return drv


def _step(drv, t):
    """Every step of the driver up to and including ``t``."""
    drv.harness.run(until=t + 1)


def test_bad_packets_are_counted_not_fatal():
    run = f"bad-{time.monotonic_ns()}"
    drv = _driver(run, tlog=False)
    fake = FakeVehicle(drv)
    try:
        fake.heartbeat()
        fake.raw(b"\x00garbage bytes\xff" * 3)
        good = bytearray(M.MAVLink_attitude_message(1, 0, 0, 0, 0, 0, 0).pack(fake.mav))
        good[-1] ^= 0xFF  # bad CRC
        fake.raw(bytes(good))
        # unknown message id 0x7FFFFF with a plausible frame
        unk = bytearray(M.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(fake.mav))
        unk[7:10] = b"\xff\xff\x7f"
        fake.raw(bytes(unk))
        fake.raw(M.MAVLink_local_position_ned_message(1, 1, 2, 3, 0, 0, 0).pack(fake.mav)[:15])  # truncated
        fake.send(M.MAVLink_local_position_ned_message(2, 1.5, 2.5, -3.0, 0, 0, 0))
        time.sleep(0.05)
        _step(drv, 10_000_000)
        c = drv.ep.counts
        assert c["bad_prefix"] >= 1 and c["bad_crc"] == 1 and c["unknown_id"] == 1 and c["truncated"] == 1
        assert c["packets_rx"] == 2  # the heartbeat and the last position survived
        assert drv.link_ok and drv.target_sys == 1
        stats = drv.ep.stats()
        assert stats.bad_crc == 1
    finally:
        drv.harness.close()
        fake.sock.close()


def test_link_loss_detected_and_optionally_fatal():
    run = f"loss-{time.monotonic_ns()}"
    drv = _driver(run, link_timeout="3s", tlog=False)
    fake = FakeVehicle(drv)
    try:
        t = 0
        for i in range(20):  # 2 s of heartbeats at 10 Hz
            fake.heartbeat()
            time.sleep(0.001)
            _step(drv, t)
            t += 100_000_000
        assert drv.link_ok
        while t < 6_000_000_000:  # silence
            _step(drv, t)
            t += 100_000_000
        assert not drv.link_ok
        fake.heartbeat()
        time.sleep(0.01)
        _step(drv, t)
        assert drv.link_ok  # regained
    finally:
        drv.harness.close()
    drv = _driver(run + "b", link_timeout="1s", fail_on_link_loss=True, tlog=False)
    try:
        with pytest.raises(NodeError, match="lost"):
            for k in range(30):
                _step(drv, k * 100_000_000)
    finally:
        drv.harness.close()
        fake.sock.close()


def test_a_failed_link_in_real_time_is_named():
    """A link error while reading (a serial adapter pulled) stops the driver with a message saying so."""
    from hil.drivers.mavlink.link import LinkError

    drv = _driver(f"linkerr-{time.monotonic_ns()}", tlog=False)
    try:
        def pulled():
            raise LinkError("device reports readiness to read but returned no data")

        drv.ep.poll = pulled
        with pytest.raises(NodeError, match="MAVLink link failed: device reports readiness"):
            _step(drv, 0)
    finally:
        drv.harness.close()


def test_emulated_ports_are_free_ones_the_os_chose_and_validation_takes_none():
    """Ports derived from the run id could be any program's on a shared machine; the OS's free ones cannot be.
    The plan hands them to node processes (test_mavlink_scenarios runs x3d_hover in procs, bit-identical)."""
    from hil.devices import RunInfo
    from hil.drivers.mavlink.device import MavlinkConfig, MavlinkDevice

    kind, cfg = MavlinkDevice(), MavlinkConfig(mavlink="emulated")
    first = kind.resolve("x3d", cfg, RunInfo("same-run", "procs"))
    held = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2)]
    try:
        held[0].bind(("127.0.0.1", first["vehicle_port"]))
        held[1].bind(("127.0.0.1", first["driver_port"]))
        again = kind.resolve("x3d", cfg, RunInfo("same-run", "procs"))  # the same run id, its ports taken
        assert {again["vehicle_port"], again["driver_port"]}.isdisjoint({first["vehicle_port"], first["driver_port"]})
        assert again["vehicle_port"] != again["driver_port"]
    finally:
        for s in held:
            s.close()
    assert kind.resolve("x3d", cfg, RunInfo("validate", "inproc", validating=True))["vehicle_port"] == 0
    fixed = MavlinkConfig(mavlink="emulated", options={"vehicle_port": 5, "driver_port": 6})
    assert (kind.resolve("x3d", fixed, RunInfo("r", "inproc"))["driver_port"]) == 6
