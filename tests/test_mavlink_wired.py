"""The X3D as a wiring of nodes (``scenarios/fragments/x3d.yaml``): the plant FMU in an ``fmu`` node, the
emulated PX4 autopilot (modes, failsafes, missions, flight control) in a ``mavlink.autopilot`` node, its
MAVLink server (parameters, commands, missions, streams) in a ``mavlink.server`` node over the ``mavlink``
device, and the paper's controllers in place of the autopilot's flight control on the same ports. Each node
is tested alone with the harness, the three together with a pymavlink ground station, and the scenarios.
``mavlink.x3d`` (the same parts in one node, the FMU in-process) keeps its recordings byte for byte
(bench/recording_digests.py); the wiring adds loop delay, so its trajectory is close to, not equal to,
x3d_hover's: the test states how close."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from hil.drivers.mavlink import modes
from hil.drivers.mavlink.autopilot import DEFAULT_PARAMS
from hil.drivers.mavlink.autopilot_node import AutopilotNode
from hil.drivers.mavlink.emulated import COMMAND_PORTS, STATE_PORTS
from hil.drivers.mavlink.server_node import MavlinkServerNode
from hil.drivers.mavlink.topics import (CommandResult, MissionItem, MissionList, ParamSet, ParamTable,
                                        VehicleCommand, VehicleStatus)
from hil.drivers.mavlink.vehicle import MavlinkVehicle
from hil.record.reader import RecordingSignals
from hil.runner import PASSED, run
from hil.scenario import load
from hil.testing import Harness
from tests.conftest import ROOT
from tests.gcs import StepsUntil

WIRED = ROOT / "scenarios" / "x3d_wired.yaml"
WIRED_PID = ROOT / "scenarios" / "x3d_wired_pid.yaml"
HOVER = ROOT / "scenarios" / "x3d_hover.yaml"
GCS = (255, 190)  # the ground station's system and component


def _run(path, out, layout="inproc"):
    res = run(load(str(path)), layout=layout, out_dir=str(out))
    assert res.exit_code == PASSED, res.error or [r for r in res.results if not r.passed]
    return RecordingSignals.from_file(str(out / "recording.mcap"))


def _at_rest(h, node):
    for n in STATE_PORTS:  # level, at rest on the ground
        h.feed(f"{node}/{n}", 1.0 if n == "qw" else (9.807 if n == "az" else 0.0))
    h.feed(f"{node}/on_ground", 1.0)


def _command(cmd, *prm, kind="command"):
    return VehicleCommand.of(kind, cmd, list(prm) + [0.0] * (7 - len(prm)), source_system=GCS[0],
                             source_component=GCS[1])


def test_the_autopilot_node_alone_acts_on_commands_and_commands_a_climb():
    """The autopilot with its uplink fed by hand: each command answered on ``result``, its status and
    parameters published when they change, its commands on the ports a plant (or a paper controller) uses."""
    h = Harness(AutopilotNode("ap", AutopilotNode.Params()), periods={"ap": "5ms"})
    try:
        assert {n for n, _ in COMMAND_PORTS} <= set(h.nodes[0].outputs)
        _at_rest(h, "ap")
        h.feed("ap/command", _command(M.MAV_CMD_COMPONENT_ARM_DISARM, 5.0), at="50ms")  # param1 is 0 or 1
        h.feed("ap/command", _command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 1e5), at="60ms")  # the server's
        h.feed("ap/command", _command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), at="100ms")
        h.feed("ap/command", _command(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, 488.0 + 3.0), at="200ms")
        h.feed("ap/param_set", ParamSet(name="MPC_XY_P", value=0.5), at="300ms")
        h.run(until="2s")
        bad, stream, arm, takeoff = (m for _, m in h.published("ap/result"))
        assert stream.result == M.MAV_RESULT_UNSUPPORTED
        assert (bad.result, bad.rejected, bad.target_system) == (M.MAV_RESULT_DENIED, True, GCS[0])
        assert "param1" in bad.reason and bad.what == "command COMPONENT_ARM_DISARM refused"
        assert (arm.result, arm.rejected, takeoff.result) == (M.MAV_RESULT_ACCEPTED, False, M.MAV_RESULT_ACCEPTED)
        statuses = [m for _, m in h.published("ap/status")]
        assert (statuses[0].armed, statuses[0].mode) == (False, "hold")
        assert any(s.armed and s.mode == "takeoff" for s in statuses)
        assert len(statuses) < 10  # published when it changes, not every step
        tables = [m for _, m in h.published("ap/params")]
        assert len(tables) == 2 and tables[0].names == list(DEFAULT_PARAMS)
        assert dict(zip(tables[1].names, tables[1].values))["MPC_XY_P"] == 0.5
        assert abs(dict(zip(tables[0].names, tables[0].values))["MPC_THR_HOVER"] - 5.29578 / 10.59) < 1e-9
        assert h.values("ap/armed")[0] == 0.0 and h.values("ap/armed")[-1] == 1.0
        thrust = h.values("ap/thrust")
        assert thrust[0] == 0.0 and 5.29578 < thrust[-1] <= 10.59  # disarmed: off; then climbing to 3 m
        assert max(abs(v) for v in h.values("ap/p_cmd")) < 1e-9  # straight up
        assert any("armed" in m.text for _, m in h.published("ap/text"))
    finally:
        h.close()


def test_the_autopilot_flies_the_mission_list_it_is_given_and_reports_progress():
    h = Harness(AutopilotNode("ap", AutopilotNode.Params()), periods={"ap": "5ms"})
    try:
        _at_rest(h, "ap")
        delay = MissionItem(seq=0, frame=M.MAV_FRAME_MISSION, command=M.MAV_CMD_NAV_DELAY, param1=0.1, param2=0,
                            param3=0, param4=0, x=0, y=0, z=0)
        speed = MissionItem(seq=1, frame=M.MAV_FRAME_MISSION, command=M.MAV_CMD_DO_CHANGE_SPEED, param1=0,
                            param2=3.0, param3=0, param4=0, x=0, y=0, z=0)
        h.feed("ap/mission", MissionList(items=[delay, speed]), at="10ms")
        h.feed("ap/command", _command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), at="20ms")
        h.feed("ap/command", _command(M.MAV_CMD_MISSION_START), at="30ms")
        h.run(until="1s")
        assert [m.value for _, m in h.published("ap/mission_reached")] == [0, 1]
        progress = [m for _, m in h.published("ap/mission_current")]
        assert progress[-1].state == M.MISSION_STATE_COMPLETE and progress[-1].total == 2
        assert h.nodes[0].pilot.speed == 3.0
    finally:
        h.close()


def test_the_server_node_alone_passes_commands_on_and_answers_with_the_autopilots_result():
    """The server with a driver on its device and the autopilot's side fed by hand: the driver's arm goes out
    on ``command``; its COMMAND_ACK is the result fed back; the heartbeat says what ``status`` says."""
    srv = MavlinkServerNode("x3d", MavlinkServerNode.Params(device="x3d"))
    drv = MavlinkVehicle("fc", MavlinkVehicle.Params(device="x3d", arm=True, tlog=False))
    h = Harness([srv, drv], devices={"x3d": {"mavlink": "emulated"}}, run_id=f"srv-{time.monotonic_ns()}",
                periods={"x3d": "5ms", "fc": "10ms"})
    try:
        _at_rest(h, "x3d")
        h.feed("x3d/params", ParamTable(names=list(DEFAULT_PARAMS), values=list(DEFAULT_PARAMS.values())))
        h.run(until="1s")
        commands = [m for _, m in h.published("x3d/command")]
        assert commands and commands[0].command == M.MAV_CMD_COMPONENT_ARM_DISARM and commands[0].values[0] == 1.0
        assert h.last("x3d/home").lat == 47.397742
        assert h.values("fc/armed")[-1] == 0.0
        c = commands[0]
        t = h.now_ns
        h.feed("x3d/result", CommandResult(kind="command", command=c.command, result=M.MAV_RESULT_ACCEPTED,
                                           target_system=c.source_system, target_component=c.source_component),
               at=t)
        h.feed("x3d/status", VehicleStatus(armed=True, mode="hold", landed_state=M.MAV_LANDED_STATE_ON_GROUND,
                                           mission_state=M.MISSION_STATE_NO_MISSION, link_lost=False), at=t)
        h.run(until=t + 2_000_000_000)
        acks = [m for _, m in h.published("fc/ack")]
        assert any(a.command == M.MAV_CMD_COMPONENT_ARM_DISARM and a.result == M.MAV_RESULT_ACCEPTED for a in acks)
        assert h.values("fc/armed")[-1] == 1.0  # the server's heartbeat says armed: the status it was given
        assert h.published("x3d/gcs_heartbeat")  # the driver's heartbeats, for the data-link failsafe
    finally:
        h.close()


class WiredGcs(StepsUntil):
    """The fragment's three nodes (plant FMU, autopilot, server) on the harness, stepped 5 ms at a time, and a
    pymavlink ground station on the server's driver port."""

    def __init__(self, tmp_path):
        scn = tmp_path / "wired.yaml"
        scn.write_text(f"name: w\nduration: 1s\ninclude: {ROOT / 'scenarios' / 'fragments' / 'x3d.yaml'}\n")
        loaded = load(str(scn))
        nodes = [loaded.node_classes[n.name](n.name, loaded.node_params[n.name]) for n in loaded.scenario.rig.nodes]
        spec = {n.name: n for n in loaded.scenario.rig.nodes}
        self.h = Harness(nodes, wires=[f"{w.source} -> {w.to}" for w in loaded.links],
                         devices={"x3d": {"mavlink": "emulated"}}, run_id=f"wired-gcs-{time.monotonic_ns()}",
                         periods={n: s.period for n, s in spec.items()},
                         offsets={n: s.offset for n, s in spec.items()}, sync=False).start()
        self.ap = self.h.by_name["autopilot"]
        dev = self.h.by_name["x3d"].ctx.devices["x3d"]
        self.gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{dev['driver_port']}", source_system=GCS[0],
                                              source_component=GCS[1], dialect="common")
        self.t, self.seen = 0, []

    def step(self, n=1):
        for _ in range(n):
            self.t += 5_000_000
            self.h.run(until=self.t)
            while (m := self.gcs.recv_match(blocking=False)) is not None:
                self.seen.append(m)


    def command(self, cmd, *prm):
        self.seen.clear()
        self.gcs.mav.command_long_send(1, 1, cmd, 0, *(list(prm) + [0.0] * (7 - len(prm))))
        return self.until(lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd).result

    def fly(self, seconds):
        for _ in range(int(seconds)):
            self.gcs.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self.step(200)

    def close(self):
        self.h.close()
        self.gcs.close()


@pytest.fixture
def wired(tmp_path):
    w = WiredGcs(tmp_path)
    yield w
    w.close()


def test_a_pymavlink_ground_station_flies_the_wired_x3d(wired):
    """Parameters, arm, takeoff, a mission, land: a plain pymavlink GCS over UDP against the fragment's nodes
    (the plant a real FMU), each answer coming through the bus from the autopilot node."""
    hb = wired.until(lambda m: m.get_type() == "HEARTBEAT")
    assert hb.autopilot == M.MAV_AUTOPILOT_PX4 and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    wired.gcs.mav.param_request_list_send(1, 1)
    wired.step(4)
    values = {m.param_id: m.param_value for m in wired.seen if m.get_type() == "PARAM_VALUE"}
    assert len(values) == len(DEFAULT_PARAMS) and abs(values["MPC_THR_HOVER"] - 0.5) < 0.01  # the airframe's
    wired.step(20)
    wired.seen.clear()
    wired.gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 1.5, M.MAV_PARAM_TYPE_REAL32)
    assert wired.until(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "MIS_TAKEOFF_ALT").param_value == 1.5
    assert wired.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 5) == M.MAV_RESULT_DENIED  # refused in the autopilot
    assert wired.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert wired.command(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7) == M.MAV_RESULT_ACCEPTED
    wired.fly(5)
    assert abs(wired.ap.pilot.s["z"] - 1.5) < 0.05  # the autopilot set MIS_TAKEOFF_ALT from the server
    lp = [m for m in wired.seen if m.get_type() == "LOCAL_POSITION_NED"] or [
        wired.until(lambda m: m.get_type() == "LOCAL_POSITION_NED")]
    assert abs(lp[-1].z + 1.5) < 0.05
    # a mission: one waypoint 3 m north at 2 m, uploaded to the server, flown by the autopilot
    lat = int(round((47.397742 + math.degrees(3.0 / 6_378_137.0)) * 1e7))
    wired.gcs.mav.mission_count_send(1, 1, 1, M.MAV_MISSION_TYPE_MISSION)
    req = wired.until(lambda m: m.get_type() == "MISSION_REQUEST_INT")
    wired.gcs.mav.mission_item_int_send(1, 1, req.seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT,
                                        0, 1, 0, 0.5, 0, math.nan, lat, int(round(8.545594 * 1e7)), 2.0,
                                        M.MAV_MISSION_TYPE_MISSION)
    assert wired.until(lambda m: m.get_type() == "MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    assert wired.command(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_ACCEPTED
    wired.gcs.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    assert wired.until(lambda m: m.get_type() == "MISSION_ITEM_REACHED", max_s=15).seq == 0
    assert abs(wired.ap.pilot.s["y"] - 3.0) < wired.ap.ap["NAV_ACC_RAD"]
    wired.gcs.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, modes.custom_mode("land"))
    wired.fly(8)
    assert not wired.ap.pilot.armed and wired.ap.pilot.s["z"] == 0.0  # landed and disarmed by itself
    wired.seen.clear()
    hb = wired.until(lambda m: m.get_type() == "HEARTBEAT")
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_the_wired_x3d_flies_x3d_hover_close_to_the_in_process_one_and_repeats(tmp_path):
    wired = _run(WIRED, tmp_path / "a")
    _run(WIRED, tmp_path / "b", layout="procs")
    assert (tmp_path / "a" / "recording.mcap").read_bytes() == (tmp_path / "b" / "recording.mcap").read_bytes()
    hover = _run(HOVER, tmp_path / "hover")
    worst = {}
    for n in ("x", "y", "z", "vz", "roll", "pitch"):
        t, v = hover.series(f"x3d/{n}_enu")
        tw, vw = wired.series(f"plant/{n}")
        assert np.all(np.isin(t, tw))  # the plant's 5 ms samples include every 20 ms truth sample
        worst[n] = float(np.max(np.abs(v - vw[np.isin(tw, t)])))
    # the command reaches the plant one period (5 ms) later than in mavlink.x3d, and the driver's takeoff
    # reaches the autopilot one server step later (through the bus): the climb starts 5 ms late (at 0.62 s the
    # in-process vehicle climbs at 0.02 m/s, the wired one not yet), millimetres in altitude
    assert worst["z"] < 0.01 and worst["vz"] < 0.05, worst
    assert worst["z"] > 0.0, "one period of loop delay must show; identical would mean no delay"


def test_a_paper_controller_replaces_the_autopilots_flight_control_on_the_same_ports(tmp_path):
    links = load(str(WIRED_PID)).links  # the scenario's wires to the plant's inputs replace the fragment's
    assert [w.source for w in links if w.to == "plant/thrust_cmd"] == ["ctl/thrust"]
    assert [w.source for w in links if w.to == "x3d/thrust"] == ["ctl/thrust"]
    rec = _run(WIRED_PID, tmp_path / "pid")
    t, x = rec.series("plant/x")
    assert abs(x[np.searchsorted(t, 25 * 10**9)] - 1.0) < 0.1  # 1 m east at 25 s
    # the autopilot stays disarmed: its own thrust stays 0 (the server still serves the telemetry)
    _, thrust = rec.series("autopilot/thrust")
    assert np.all(thrust == 0.0)
    _, ctl_thrust = rec.series("ctl/thrust")
    assert np.max(ctl_thrust) > 5.0


def test_mavsdk_flies_the_wired_x3d_in_real_time(tmp_path):
    """MAVSDK (its own native core) against the fragment's three nodes in real time over UDP: health,
    parameters of both types (served from the autopilot node's table, set there), arm, takeoff, a mission
    uploaded to the server and flown by the autopilot, land and auto-disarm."""
    pytest.importorskip("mavsdk")
    from mavsdk.plugins.mission import MissionItem, MissionPlan

    from tests.test_mavlink_mavsdk import Gcs, _offset

    scn = tmp_path / "wired_gcs.yaml"
    scn.write_text(f"name: wired_gcs\nduration: 90s\nclock: realtime\n"
                   f"include: {ROOT / 'scenarios' / 'fragments' / 'x3d.yaml'}\n")
    gcs = Gcs(tmp_path / "run", scenario=scn, duration="90s")

    def item(north, east, alt):
        lat, lon = _offset(north, east)
        return MissionItem(lat, lon, alt, None, False, None, None, MissionItem.CameraAction.NONE, None, None, 0.5,
                           None, None, MissionItem.VehicleAction.NONE)

    async def go():
        await gcs.until(gcs.tel.subscribe_health, lambda h: h.is_armable and h.is_global_position_ok, 15)
        p = gcs.param
        assert await p.get_param_int("NAV_DLL_ACT") == 3
        await p.set_param_float("MIS_TAKEOFF_ALT", 2.0)
        assert abs(await p.get_param_float("MIS_TAKEOFF_ALT") - 2.0) < 1e-6
        await gcs.action.set_takeoff_altitude(2.0)
        await gcs.action.arm()
        await gcs.action.takeoff()
        await gcs.until(gcs.tel.subscribe_position_velocity_ned, lambda v: abs(v.position.down_m + 2.0) < 0.1, 20)
        await gcs.mission.upload_mission(MissionPlan([item(2, 0, 2.0), item(2, 2, 2.5)]))
        await gcs.mission.start_mission()
        await gcs.until(gcs.mission.subscribe_mission_progress, lambda m: m.current == m.total, 30)
        pos = (await gcs.first(gcs.tel.subscribe_position_velocity_ned())).position
        assert abs(pos.north_m - 2) < 0.6 and abs(pos.east_m - 2) < 0.6, pos
        await gcs.action.land()
        await gcs.until(gcs.tel.subscribe_armed, lambda armed: not armed, 30)
    try:
        gcs.run(go(), 80)
    finally:
        gcs.close()
