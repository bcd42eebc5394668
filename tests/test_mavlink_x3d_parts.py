"""The emulated X3D's parts, each alone: the autopilot (modes, failsafes, flight control), the navigator
(missions), the commands, the offboard setpoint reader, the telemetry streams and the sensor models. No
plant and no link: the state is handed in, what goes out is collected as real pymavlink messages."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as M

from hil.drivers.mavlink import mission as mis
from hil.drivers.mavlink.autopilot import DEFAULT_PARAMS, PARAM_CHOICES, PARAM_RANGES, PARAM_TYPES
from hil.drivers.mavlink.commands import Commands
from hil.drivers.mavlink.navigator import Navigator
from hil.drivers.mavlink.params import ParamStore
from hil.drivers.mavlink.pilot import Autopilot
from hil.drivers.mavlink.sensors import Battery, Home, magnetometer
from hil.drivers.mavlink.setpoints import SetpointReader
from hil.drivers.mavlink.telemetry import DEFAULT_RATES, Telemetry
from hil.drivers.mavlink.wire import Rejected

S = 1_000_000_000
THRUST_MAX = 10.59
HOVER = 0.54 * 9.807


def state(x=0.0, y=0.0, z=0.0, yaw=0.0, **kw) -> dict[str, float]:
    """A level vehicle at rest at (x, y, z) ENU, heading ``yaw``."""
    s = dict.fromkeys(("vx", "vy", "vz", "roll", "pitch", "p", "q", "r", "ax", "ay", "gx", "gy", "gz"), 0.0)
    s.update(x=x, y=y, z=z, yaw=yaw, qw=math.cos(yaw / 2), qx=0.0, qy=0.0, qz=math.sin(yaw / 2), az=9.807,
             thrust=0.0)
    s.update(kw)
    return s


class Parts:
    """The parts wired as the node wires them, around a list of what they sent and said."""

    def __init__(self, mode="hold"):
        self.sent: list = []
        self.said: list[tuple[int, str]] = []
        self.refusals: list[str] = []
        self.counts = {"rejected": 0, "unhandled": 0, "bad_crc": 0, "bad_prefix": 0, "bad_length": 0,
                       "truncated": 0, "bad_signature": 0}
        self.ap = ParamStore(DEFAULT_PARAMS, PARAM_TYPES, PARAM_CHOICES, PARAM_RANGES)
        self.ap.set("MPC_THR_HOVER", HOVER / THRUST_MAX)
        self.home = Home(47.397742, 8.545594, 488.0)
        self.missions = mis.MissionServer(self.send, self.say, lambda: self.nav.changed())
        self.pilot = Autopilot(self.ap, THRUST_MAX, mode, self.missions, self.say, lambda text: None)
        self.nav = Navigator(self.pilot, self.missions, self.home, self.send)
        self.telemetry = Telemetry(self.send, self.counts, self.pilot, Battery(), self.home, self.missions,
                                   dict(DEFAULT_RATES), 0)
        self.commands = Commands(self.pilot, self.telemetry, self.missions, self.home, self.send,
                                 lambda what, reason, t: self.refusals.append(reason), self.counts)

    def send(self, msg, t):
        self.sent.append(msg)

    def say(self, severity, text):
        self.said.append((severity, text))

    def command(self, cmd, *prm, t=0):
        prm = list(prm) + [0.0] * (7 - len(prm))
        self.commands.run(cmd, prm, None, 255, 190, t)
        ack = self.sent[-1]
        assert ack.get_type() == "COMMAND_ACK" and ack.command == cmd
        return ack.result

    def step(self, s, on_ground, t, dt=0.005):
        self.pilot.observe(s, on_ground)
        self.pilot.supervise(t)
        if self.pilot.mode == "mission" and self.pilot.armed:
            self.nav.fly(t)
        return self.pilot.control(t, dt)


# -- the autopilot -------------------------------------------------------------------------------------
def test_arming_takeoff_and_the_climb_command():
    parts = Parts()
    parts.pilot.observe(state(), True)
    assert parts.pilot.control(0, 0.005) == (0.0, 0.0, 0.0, 0.0)  # disarmed: motors off
    assert parts.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert parts.pilot.armed and (M.MAV_SEVERITY_INFO, "armed") in parts.said
    # takeoff below the minimum altitude climbs to MIS_TAKEOFF_ALT, and says so
    assert parts.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 488.5) == M.MAV_RESULT_ACCEPTED
    assert parts.pilot.mode == "takeoff" and parts.pilot.target[2] == DEFAULT_PARAMS["MIS_TAKEOFF_ALT"]
    assert any("minimum takeoff altitude" in text for _, text in parts.said)
    thrust, p, q, r = parts.step(state(), False, 5_000_000)
    assert HOVER < thrust <= THRUST_MAX and abs(p) < 1e-9 and abs(q) < 1e-9  # climbs straight up
    # at the altitude: hold there
    parts.step(state(z=2.5), False, 10_000_000)
    assert parts.pilot.mode == "hold"


def test_disarm_in_the_air_is_denied_unless_forced():
    parts = Parts()
    parts.pilot.observe(state(), True)
    parts.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    parts.pilot.observe(state(z=3.0), False)
    assert parts.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_DENIED and parts.pilot.armed
    assert parts.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196) == M.MAV_RESULT_ACCEPTED
    assert not parts.pilot.armed


@pytest.mark.parametrize("action, mode", [(1, "hold"), (2, "rtl"), (3, "land")])
def test_data_link_failsafe_does_what_nav_dll_act_says(action, mode):
    parts = Parts()
    parts.ap.set("NAV_DLL_ACT", action)
    parts.pilot.observe(state(), True)
    parts.pilot.gcs_heartbeat(0)
    parts.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    parts.pilot.enter("offboard", 0)  # (any mode the failsafe leaves)
    parts.pilot.set_offboard({"kind": "position", "pos": None, "vel": (0.0, 0.0, 0.0), "acc": None, "yaw": None,
                              "yaw_rate": None, "pos_mask": (True, True, True)}, 0)
    for t in range(100_000_000, 3 * S + 1, 100_000_000):  # setpoints keep coming, heartbeats stop
        parts.pilot.set_offboard(parts.pilot.offboard, t)
        parts.step(state(z=5.0), False, t)
    assert not parts.pilot.link_lost and parts.pilot.mode == "offboard"
    parts.step(state(z=5.0), False, t + 100_000_000)
    assert parts.pilot.link_lost and parts.pilot.mode == mode
    assert parts.said[-1][0] == M.MAV_SEVERITY_CRITICAL and "data link lost" in parts.said[-1][1]
    parts.pilot.gcs_heartbeat(t + 200_000_000)
    assert not parts.pilot.link_lost and parts.said[-1][1] == "data link regained"


def test_offboard_loss_holds_and_landing_auto_disarms():
    parts = Parts()
    parts.pilot.observe(state(z=2.0), False)
    parts.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)  # (disarmed: arm in the air needs force too)
    parts.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
    assert parts.pilot.set_mode("offboard", 0) == M.MAV_RESULT_TEMPORARILY_REJECTED  # no setpoints yet
    parts.pilot.set_offboard({"kind": "attitude", "q": None, "rates": None, "thrust": 3.0}, 0)
    assert parts.pilot.set_mode("offboard", 0) == M.MAV_RESULT_ACCEPTED
    assert parts.step(state(z=2.0), False, 5_000_000) == (3.0, 0.0, 0.0, 0.0)  # attitude offboard: as given
    parts.step(state(z=2.0), False, int(1.1 * S))
    assert parts.pilot.mode == "hold"
    parts.pilot.enter("land", int(1.2 * S))
    thrust, *_ = parts.step(state(z=1.0), False, int(1.3 * S))
    assert thrust < HOVER  # descending
    assert parts.pilot.landed_state == M.MAV_LANDED_STATE_LANDING
    parts.step(state(), True, int(1.4 * S))  # touchdown
    assert parts.pilot.armed
    parts.step(state(), True, int(1.95 * S))  # 0.5 s after a landing in land mode
    assert not parts.pilot.armed and parts.pilot.mode == "hold"  # back to the mode before land
    assert parts.pilot.landed_state == M.MAV_LANDED_STATE_ON_GROUND


def test_return_climbs_first_then_flies_home_descends_hovers_then_lands():
    """PX4's return phases: climb where it is, home at RTL_RETURN_ALT, down to RTL_DESCEND_ALT, RTL_LAND_DELAY
    s there, land; the mode is RETURN throughout."""
    parts = Parts()
    parts.ap.set("RTL_LAND_DELAY", 1.0)
    parts.pilot.observe(state(x=30.0, y=40.0, z=10.0), False)
    parts.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
    parts.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    pilot = parts.pilot
    assert pilot.mode == "rtl" and pilot.target == [30.0, 40.0, 60.0] and pilot.rtl_phase == "climb"
    thrust, p, q, r = parts.step(state(x=30.0, y=40.0, z=10.0), False, 5_000_000)
    assert thrust > HOVER and abs(p) < 1e-9 and abs(q) < 1e-9  # straight up first
    parts.step(state(x=30.0, y=40.0, z=59.5), False, 10_000_000)
    assert pilot.rtl_phase == "return" and pilot.target == [0.0, 0.0, 60.0]
    parts.step(state(x=0.1, y=0.1, z=60.0), False, 15_000_000)
    assert pilot.rtl_phase == "descend" and pilot.target == [0.0, 0.0, 30.0]  # RTL_DESCEND_ALT
    thrust, *_ = parts.step(state(z=50.0), False, 20_000_000)
    assert thrust < HOVER and pilot.landed_state == M.MAV_LANDED_STATE_IN_AIR
    parts.step(state(z=30.2), False, 25_000_000)
    assert pilot.rtl_phase == "loiter"
    parts.step(state(z=30.0), False, 1_020_000_000)  # 0.995 s there: still hovering
    assert pilot.rtl_phase == "loiter"
    parts.step(state(z=30.0), False, 1_030_000_000)
    assert pilot.rtl_phase == "land" and pilot.mode == "rtl"
    thrust, *_ = parts.step(state(z=29.0), False, 1_035_000_000)
    assert thrust < HOVER and pilot.landed_state == M.MAV_LANDED_STATE_LANDING


# -- commands ------------------------------------------------------------------------------------------
def test_bad_and_unknown_commands_are_answered_and_counted():
    parts = Parts()
    parts.pilot.observe(state(), True)
    assert parts.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 7) == M.MAV_RESULT_DENIED
    assert parts.counts["rejected"] == 1 and "param1" in parts.refusals[0] and not parts.pilot.armed
    assert parts.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 3) == M.MAV_RESULT_ACCEPTED  # custom, auto.loiter = hold
    assert parts.command(M.MAV_CMD_DO_SET_MODE, 1, 99) == M.MAV_RESULT_UNSUPPORTED
    assert parts.command(M.MAV_CMD_DO_SET_MODE, 1, 1) == M.MAV_RESULT_DENIED  # manual needs a stick
    assert parts.command(M.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, 47.4, 8.55, 500) == \
        M.MAV_RESULT_TEMPORARILY_REJECTED  # on the ground
    assert parts.command(M.MAV_CMD_DO_WINCH) == M.MAV_RESULT_UNSUPPORTED
    assert parts.counts["unhandled"] == 2


def test_mission_mode_flies_the_items_and_reports_each():
    parts = Parts()
    lat, lon = parts.home.latlon(10.0, 0.0)
    parts.missions.lists[mis.MISSION] = [
        mis.Item(0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, 3.0),
        mis.Item(1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT, 1.0, 0, 0, math.nan,
                 int(round(lat * 1e7)), int(round(lon * 1e7)), 3.0)]
    parts.nav.changed()
    parts.pilot.observe(state(), True)
    parts.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert parts.command(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_ACCEPTED and parts.pilot.mode == "mission"
    parts.step(state(), False, 5_000_000)
    assert parts.pilot.target[2] == 3.0
    parts.step(state(z=2.8), False, 10_000_000)
    reached = [m.seq for m in parts.sent if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [0] and parts.missions.current == 1
    parts.step(state(z=2.8), False, 15_000_000)
    assert abs(parts.pilot.target[0] - 10.0) < 0.01 and abs(parts.pilot.target[1]) < 0.01
    parts.step(state(x=9.0, z=3.0), False, 20_000_000)  # within NAV_ACC_RAD: the 1 s hold begins
    parts.step(state(x=9.5, z=3.0), False, 20_000_000 + S)
    reached = [m.seq for m in parts.sent if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [0, 1] and parts.pilot.mission_state == M.MISSION_STATE_COMPLETE
    assert parts.pilot.mode == "hold" and (M.MAV_SEVERITY_INFO, "mission finished") in parts.said


# -- offboard setpoints --------------------------------------------------------------------------------
def test_setpoints_in_body_and_global_frames_and_refusals():
    parts = Parts()
    reader = SetpointReader(parts.ap, parts.home, THRUST_MAX)
    here = state(x=1.0, y=2.0, z=3.0, yaw=math.pi / 2)  # heading north (ENU yaw 90°)
    ignore_vel_acc = 0b111111000 | (1 << 10) | (1 << 11)
    body = M.MAVLink_set_position_target_local_ned_message(0, 1, 1, M.MAV_FRAME_BODY_OFFSET_NED, ignore_vel_acc,
                                                           1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    sp = reader.local(body, here)
    assert sp["kind"] == "position" and all(abs(a - b) < 1e-9 for a, b in zip(sp["pos"], (1.0, 3.0, 3.0)))
    lat, lon = parts.home.latlon(5.0, -4.0)
    glob = M.MAVLink_set_position_target_global_int_message(0, 1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                            ignore_vel_acc, int(round(lat * 1e7)),
                                                            int(round(lon * 1e7)), 7.0, 0, 0, 0, 0, 0, 0, 0, 0)
    sp = reader.global_int(glob, here)
    assert abs(sp["pos"][0] - 5.0) < 0.02 and abs(sp["pos"][1] + 4.0) < 0.02 and sp["pos"][2] == 7.0
    with pytest.raises(Rejected, match="frame GLOBAL_INT is not supported here"):
        reader.local(M.MAVLink_set_position_target_local_ned_message(0, 1, 1, M.MAV_FRAME_GLOBAL_INT, 0,
                                                                     *[0.0] * 11), here)
    with pytest.raises(Rejected, match="ignores every field"):
        reader.attitude(M.MAVLink_set_attitude_target_message(0, 1, 1, 0xFF, [1, 0, 0, 0], 0, 0, 0, 0))
    att = reader.attitude(M.MAVLink_set_attitude_target_message(0, 1, 1, 0b111 | (1 << 7), [1, 0, 0, 0], 0, 0, 0,
                                                                2.0))
    assert att["thrust"] == THRUST_MAX  # normalised, clipped to 1


def test_the_plant_reads_and_writes_its_fmu_blocks_in_place_as_get_and_set_would():
    from hil.drivers.mavlink.plant import COMMAND_VARS, STATE_VARS, X3DPlant, built_x3d

    plant = X3DPlant(built_x3d(), {})
    plant.open("plant", seed=1)
    try:
        plant.initialize(0)
        plant.observe(0)
        fmu = plant.model
        for k in range(1, 60):
            plant.cmd = (6.0 + 0.1 * k, 0.01 * k, -0.02, 0.03)
            state, on_ground, dt = plant.observe(k * 5_000_000)
            assert dt == 0.005 and list(state) == list(STATE_VARS)
            assert list(state.values()) == fmu.block(STATE_VARS).get()  # (the general path: a list a call)
            assert fmu.block(COMMAND_VARS).get() == list(plant.cmd)
            assert on_ground is bool(fmu.block(("on_ground",)).get()[0])
        assert not on_ground and state["z"] > 0.0  # (it took off: the commands reached the FMU)
    finally:
        plant.close()


def test_the_flight_controls_attitude_error_is_frames_qmul_of_the_conjugate():
    import random

    from hil.drivers.mavlink.autopilot import FlightControl
    from hil.drivers.mavlink.frames import qmul

    p = dict(DEFAULT_PARAMS)
    fc, rng = FlightControl(p, THRUST_MAX), random.Random(1)
    for _ in range(500):
        q, q_sp = tuple(rng.uniform(-1, 1) for _ in range(4)), tuple(rng.uniform(-1, 1) for _ in range(4))
        ff = tuple(rng.uniform(-1, 1) for _ in range(3))
        qe = qmul((q[0], -q[1], -q[2], -q[3]), q_sp)
        s = 2.0 if qe[0] >= 0 else -2.0
        assert fc.rates(q, q_sp, ff) == (ff[0] + p["MC_ROLL_P"] * s * qe[1], ff[1] + p["MC_PITCH_P"] * s * qe[2],
                                         ff[2] + p["MC_YAW_P"] * s * qe[3])  # (bit for bit)


# -- telemetry and sensors -----------------------------------------------------------------------------
def test_streams_go_out_at_their_rates_and_on_request():
    parts = Parts()
    parts.pilot.observe(state(z=1.0), False)
    tel = parts.telemetry
    sent = []
    for t in range(0, S + 1, 5_000_000):
        before = len(parts.sent)
        tel.tick(t)
        sent += [m.get_type() for m in parts.sent[before:]]
    assert sent.count("ATTITUDE") == 51 and sent.count("HEARTBEAT") == 2 and sent.count("GPS_RAW_INT") == 2
    assert sent.count("BATTERY_STATUS") == 1 and "AUTOPILOT_VERSION" not in sent
    assert parts.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1) == M.MAV_RESULT_ACCEPTED
    assert parts.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == M.MAV_RESULT_ACCEPTED
    assert parts.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_COMMAND_ACK) == M.MAV_RESULT_DENIED
    before = len(parts.sent)
    for t in range(S + 5_000_000, 2 * S, 5_000_000):
        tel.tick(t)
    later = [m.get_type() for m in parts.sent[before:]]
    assert "ATTITUDE" not in later and later.count("AUTOPILOT_VERSION") == 1
    pos = next(m for m in parts.sent if m.get_type() == "LOCAL_POSITION_NED")
    assert pos.z == -1.0  # NED


def test_sensor_models():
    home = Home(47.397742, 8.545594, 488.0)
    lat, lon = home.latlon(120.0, -80.0)
    x, y = home.enu_of(lat, lon)
    assert abs(x - 120.0) < 1e-6 and abs(y + 80.0) < 1e-6
    assert home.altitude(500.0, None) == 12.0 and home.altitude(12.0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) == 12.0
    with pytest.raises(Rejected, match="terrain"):
        home.altitude(10.0, M.MAV_FRAME_GLOBAL_TERRAIN_ALT)
    mx, my, mz = magnetometer((1.0, 0.0, 0.0, 0.0))  # level, heading east (ENU yaw 0): north is left
    assert abs(mx - 0.015) < 1e-12 and abs(my + 0.21) < 1e-12 and abs(mz - 0.43) < 1e-12
    b = Battery()
    assert b.remaining() == 90
    b.update(5.0, True, 3600.0)  # 10 A for an hour: 10 Ah of a 5 Ah pack
    assert b.current_a == 10.0 and b.remaining() == 0 and b.voltage() == 14.8
