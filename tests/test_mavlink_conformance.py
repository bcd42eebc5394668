"""A raw pymavlink ground station against the emulated X3D, as PX4 answers one: typed parameters, every
field of every message the vehicle accepts set to NaN, Inf and out-of-range values, the mission protocol,
setpoints in every frame, reposition, MAVProxy's takeoff, the telemetry PX4 streams and loopback mirrors.
The vehicle is stepped by hand (real UDP on 127.0.0.1, see tests/test_mavlink_gcs.py)."""

from __future__ import annotations

import math
import struct
import time

import pytest
from pymavlink.dialects.v20 import common as M

from hil.drivers.mavlink.x3d import EmulatedX3D
from hil.drivers.mavlink.link import open_link
from hil.node import NodeError
from tests.conftest import free_udp_port
from tests.test_mavlink_gcs import Sim, _ack, _harness

HOME = (47.397742, 8.545594, 488.0)


def _int_bytes(v: int) -> float:
    """PX4's bytewise encoding of an INT32 in PARAM_SET / PARAM_VALUE."""
    return struct.unpack("<f", struct.pack("<i", v))[0]


def _int_of(f: float) -> int:
    return struct.unpack("<i", struct.pack("<f", f))[0]


def _latlon(north: float, east: float) -> tuple[int, int]:
    lat = HOME[0] + math.degrees(north / 6_378_137.0)
    lon = HOME[1] + math.degrees(east / (6_378_137.0 * math.cos(math.radians(HOME[0]))))
    return int(round(lat * 1e7)), int(round(lon * 1e7))


@pytest.fixture
def sim(request):
    s = Sim(f"conf-{request.node.name}-{time.monotonic_ns()}")
    s.until(lambda m: m.get_type() == "HEARTBEAT")
    s.heartbeat()
    yield s
    s.close()


def _fly(sim, alt=2.0):
    """Armed and hovering at ``alt`` m (MIS_TAKEOFF_ALT set to it first, as MAVSDK does)."""
    sim.gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", alt, M.MAV_PARAM_TYPE_REAL32)
    sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    sim.until(_ack(M.MAV_CMD_COMPONENT_ARM_DISARM))
    sim.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
    assert sim.until(_ack(M.MAV_CMD_NAV_TAKEOFF)).result == M.MAV_RESULT_ACCEPTED
    _wait(sim, lambda: sim.veh.pilot.mode == "hold" and abs(sim.veh.pilot.s["z"] - alt) < 0.1, 8)


def _wait(sim, cond, max_s):
    """Step (sending a GCS heartbeat every second) until ``cond()``; the seen messages are kept."""
    for i in range(int(max_s / 0.005)):
        if i % 200 == 0:
            sim.heartbeat()
        sim.step()
        if cond():
            return
    raise AssertionError(f"not reached in {max_s} s: mode {sim.veh.pilot.mode}, z {sim.veh.pilot.s['z']:.2f}")


def _param(sim, name):
    sim.seen.clear()
    sim.gcs.mav.param_request_read_send(1, 1, name.encode(), -1)
    return sim.until(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name)


# -- 1. typed parameters -----------------------------------------------------------------------------
def test_int_parameters_are_bytewise_and_the_link_loss_failsafe_acts_as_set(sim):
    sim.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    av = sim.until(lambda m: m.get_type() == "AUTOPILOT_VERSION")
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    pv = _param(sim, "NAV_DLL_ACT")
    assert pv.param_type == M.MAV_PARAM_TYPE_INT32 and _int_of(pv.param_value) == 3
    assert _param(sim, "MPC_XY_P").param_type == M.MAV_PARAM_TYPE_REAL32
    # set as MAVSDK's set_param_int does: INT32, the int's bytes in the float
    sim.gcs.mav.param_set_send(1, 1, b"NAV_DLL_ACT", _int_bytes(2), M.MAV_PARAM_TYPE_INT32)
    pv = sim.until(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "NAV_DLL_ACT")
    assert _int_of(pv.param_value) == 2 and sim.veh.ap["NAV_DLL_ACT"] == 2
    # the wrong type, a value that is no choice of the enum, NaN for a float: refused, the value unchanged
    before = sim.veh.ep.counts["rejected"]
    sim.gcs.mav.param_set_send(1, 1, b"NAV_DLL_ACT", 1.0, M.MAV_PARAM_TYPE_REAL32)
    sim.gcs.mav.param_set_send(1, 1, b"NAV_DLL_ACT", _int_bytes(4), M.MAV_PARAM_TYPE_INT32)
    sim.gcs.mav.param_set_send(1, 1, b"MPC_XY_P", math.nan, M.MAV_PARAM_TYPE_REAL32)
    sim.gcs.mav.param_set_send(1, 1, b"MPC_XY_P", 1.0, M.MAV_PARAM_TYPE_INT32)
    sim.step(3)
    assert sim.veh.ep.counts["rejected"] == before + 4
    assert sim.veh.ap["NAV_DLL_ACT"] == 2 and sim.veh.ap["MPC_XY_P"] == 0.95
    echoes = [m for m in sim.seen if m.get_type() == "PARAM_VALUE" and m.param_id == "NAV_DLL_ACT"]
    assert echoes and all(_int_of(m.param_value) == 2 for m in echoes)  # the refusal answers the old value
    # NAV_DLL_ACT 2: the ground station goes silent, the vehicle returns (and lands at home)
    _fly(sim, 1.5)
    sim.command(M.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, *[v / 1e7 for v in _latlon(3.0, 0.0)], HOME[2] + 1.5)
    assert sim.until(_ack(M.MAV_CMD_DO_REPOSITION)).result == M.MAV_RESULT_ACCEPTED
    for _ in range(700):  # 3.5 s without heartbeats
        sim.step()
    assert sim.veh.pilot.mode in ("rtl", "land"), sim.veh.pilot.mode
    assert any(m.get_type() == "STATUSTEXT" and "returning" in m.text for m in sim.seen)


def test_undefined_enum_values_are_answered_not_left_to_time_out(sim):
    """PARAM_SET with param_type 99 and mission messages with mission_type 7 get their answer: the unchanged
    value (the parameter protocol: "in the case of error, with the current/unchanged parameter value") and
    MISSION_ACK MAV_MISSION_UNSUPPORTED. A refused set sends its warning once (STATUSTEXT and log)."""
    sim.seen.clear()
    sim.gcs.mav.param_set_send(1, 1, b"MPC_XY_P", 1.5, 99)
    pv = sim.until(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "MPC_XY_P")
    assert pv.param_value == pytest.approx(0.95) and pv.param_type == M.MAV_PARAM_TYPE_REAL32
    sim.step(3)
    texts = [m.text for m in sim.seen if m.get_type() == "STATUSTEXT"]
    assert len(texts) == 1 and "MPC_XY_P" in texts[0], texts
    logs = [msg.text for _, msg in sim.h.published("x3d/log") if "MPC_XY_P" in msg.text]
    assert len(logs) == 1, logs
    assert sim.veh.ap["MPC_XY_P"] == 0.95
    for send in (lambda: sim.gcs.mav.mission_count_send(1, 1, 2, 7),
                 lambda: sim.gcs.mav.mission_request_list_send(1, 1, 7),
                 lambda: sim.gcs.mav.mission_request_int_send(1, 1, 0, 7),
                 lambda: sim.gcs.mav.mission_clear_all_send(1, 1, 7)):
        sim.seen.clear()
        send()
        ack = sim.until(lambda m: m.get_type() == "MISSION_ACK")
        assert (ack.type, ack.mission_type) == (M.MAV_MISSION_UNSUPPORTED, 7)
    # an item with an undefined frame during an upload: refused with its result, not dropped
    sim.seen.clear()
    sim.gcs.mav.mission_count_send(1, 1, 1, M.MAV_MISSION_TYPE_MISSION)
    sim.until(lambda m: m.get_type() == "MISSION_REQUEST_INT")
    sim.seen.clear()
    sim.gcs.mav.mission_item_int_send(1, 1, 0, 99, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, math.nan,
                                      *_latlon(1, 1), 2.0, M.MAV_MISSION_TYPE_MISSION)
    assert sim.until(lambda m: m.get_type() == "MISSION_ACK").type == M.MAV_MISSION_UNSUPPORTED_FRAME


# -- 2. every field from the wire --------------------------------------------------------------------
_BAD_FLOATS = (math.nan, math.inf, -math.inf, 3e38)
_INT_MAX = {"uint8_t": 255, "int8_t": 127, "uint16_t": 65535, "int16_t": 32767, "uint32_t": 2 ** 32 - 1,
            "int32_t": 2 ** 31 - 1, "uint64_t": 2 ** 64 - 1, "int64_t": 2 ** 63 - 1}


def _baselines(sim):
    """A valid message of every type the vehicle accepts (commands: several), for the vehicle in the air."""
    here = _latlon(sim.veh.pilot.s["y"], sim.veh.pilot.s["x"])
    alt = HOME[2] + sim.veh.pilot.s["z"]
    q = [1.0, 0.0, 0.0, 0.0]
    long = [  # command, params
        (M.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0]),
        (M.MAV_CMD_SET_MESSAGE_INTERVAL, [M.MAVLINK_MSG_ID_ATTITUDE, 20000, 0, 0, 0, 0, 0]),
        (M.MAV_CMD_REQUEST_MESSAGE, [M.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0]),
        (M.MAV_CMD_DO_SET_MODE, [M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3, 0, 0, 0, 0]),
        (M.MAV_CMD_DO_CHANGE_SPEED, [1, 3, -1, 0, 0, 0, 0]),
        (M.MAV_CMD_DO_REPOSITION, [-1, 0, 0, math.nan, here[0] / 1e7, here[1] / 1e7, alt]),
        (M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, math.nan, math.nan, math.nan, alt]),
    ]
    out = [M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)]
    for cmd, p in long:
        out.append(M.MAVLink_command_long_message(1, 1, cmd, 0, *p))
        out.append(M.MAVLink_command_int_message(1, 1, M.MAV_FRAME_GLOBAL_INT, cmd, 0, 0, *p[:4],
                                                 int(p[4] * 1e7) if cmd == M.MAV_CMD_DO_REPOSITION else 0,
                                                 int(p[5] * 1e7) if cmd == M.MAV_CMD_DO_REPOSITION else 0, p[6]))
    x, y, z = sim.veh.pilot.s["y"], sim.veh.pilot.s["x"], -sim.veh.pilot.s["z"]
    out += [
        M.MAVLink_set_position_target_local_ned_message(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0, x, y, z, 0, 0, 0,
                                                        0, 0, 0, 0, 0),
        M.MAVLink_set_position_target_global_int_message(0, 1, 1, M.MAV_FRAME_GLOBAL_INT, 0, *here, alt, 0, 0, 0,
                                                          0, 0, 0, 0, 0),
        M.MAVLink_set_attitude_target_message(0, 1, 1, 0, q, 0, 0, 0, 0.5),
        M.MAVLink_param_request_list_message(1, 1),
        M.MAVLink_param_request_read_message(1, 1, b"MPC_XY_P", -1),
        M.MAVLink_param_set_message(1, 1, b"MPC_XY_P", 0.95, M.MAV_PARAM_TYPE_REAL32),
        M.MAVLink_set_mode_message(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, (4 << 16) | (3 << 24)),
        M.MAVLink_mission_count_message(1, 1, 0, M.MAV_MISSION_TYPE_MISSION),
        M.MAVLink_mission_request_list_message(1, 1, M.MAV_MISSION_TYPE_FENCE),
        M.MAVLink_mission_request_int_message(1, 1, 0, M.MAV_MISSION_TYPE_MISSION),
        M.MAVLink_mission_request_message(1, 1, 0, M.MAV_MISSION_TYPE_MISSION),
        M.MAVLink_mission_item_int_message(1, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT,
                                           0, 1, 0, 0, 0, math.nan, *here, 2.0, M.MAV_MISSION_TYPE_MISSION),
        M.MAVLink_mission_item_message(1, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_WAYPOINT,
                                       0, 1, 0, 0, 0, math.nan, here[0] / 1e7, here[1] / 1e7, 2.0,
                                       M.MAV_MISSION_TYPE_MISSION),
        M.MAVLink_mission_clear_all_message(1, 1, M.MAV_MISSION_TYPE_RALLY),
        M.MAVLink_mission_set_current_message(1, 1, 0),
        M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_TYPE_MISSION),
    ]
    return out


def _mutations(msg):
    """(field, value) for every field: NaN, ±Inf and 3e38 for floats, the largest value for integers."""
    for name, ftype in zip(msg.fieldnames, msg.fieldtypes):
        if name in ("target_system", "target_component"):
            continue  # another vehicle's message is not ours to count
        value = getattr(msg, name)
        if ftype == "float":
            for bad in _BAD_FLOATS:
                yield name, ([bad] + list(value[1:]) if isinstance(value, list) else bad)
        elif ftype in _INT_MAX and not isinstance(value, (list, bytes, str)):
            yield name, _INT_MAX[ftype]


def test_every_field_nan_inf_and_out_of_range_is_counted_never_fatal(sim):
    _fly(sim, 2.0)
    kinds = {m.get_msgId() for m in _baselines(sim)}
    assert kinds == set(sim.veh.server.handlers)  # every type the vehicle accepts
    sent = refused = 0
    for base in _baselines(sim):
        for field, bad in _mutations(base):
            msg = type(base)(*[bad if f == field else getattr(base, f"_{f}_raw", getattr(base, f))
                               for f in base.fieldnames])
            c0 = dict(sim.veh.ep.counts)
            sim.seen.clear()
            sim.gcs.mav.send(msg)
            sim.step()
            sent += 1
            c = sim.veh.ep.counts
            counted = (c["rejected"] - c0["rejected"]) + (c["unhandled"] - c0["unhandled"])
            acks = [m for m in sim.seen if m.get_type() == "COMMAND_ACK"]
            if acks:  # a command: refused (DENIED, UNSUPPORTED ...) exactly when counted
                assert len(acks) == 1 and (acks[0].result != M.MAV_RESULT_ACCEPTED) == (counted == 1), (
                    base.get_type(), field, bad, acks[0].result, counted)
            assert counted in (0, 1), (base.get_type(), field, bad, counted)
            if isinstance(bad, float) and not math.isnan(bad) and base.get_type().startswith(("SET_", "PARAM_SET")):
                assert counted == 1, (base.get_type(), field, bad)  # Inf and 3e38 are never a setpoint
            if bad != bad and base.get_type().startswith("SET_"):
                assert counted == 1, (base.get_type(), field)  # every field is used in these baselines
            refused += counted
            if sent % 50 == 0:
                sim.heartbeat()
    # the vehicle flew on, its state finite; every refusal is in the statistics it publishes
    assert sim.veh.pilot.armed and all(math.isfinite(v) for v in sim.veh.pilot.s.values())
    assert sim.veh.pilot.s["z"] > 1.0, sim.veh.pilot.s["z"]
    stats = sim.veh.ep.stats()
    assert sent > 400 and refused > 200 and stats.rejected + stats.unhandled >= refused
    # the original report: NaN interval, NaN thrust, NaN position (each once ended the run with exit 3)
    before = sim.veh.ep.counts["rejected"]
    sim.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, math.nan)
    assert sim.until(_ack(M.MAV_CMD_SET_MESSAGE_INTERVAL)).result == M.MAV_RESULT_DENIED
    sim.gcs.mav.set_attitude_target_send(0, 1, 1, 0, [1, 0, 0, 0], 0, 0, 0, math.nan)
    sim.gcs.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000, math.nan, 0, -2,
                                                   0, 0, 0, 0, 0, 0, 0, 0)
    sim.step(20)
    assert sim.veh.ep.counts["rejected"] == before + 3
    assert sim.veh.rates["ATTITUDE"] == 50.0 and all(math.isfinite(v) for v in sim.veh.pilot.s.values())


# -- 3. missions --------------------------------------------------------------------------------------
def _upload(sim, items, mtype=M.MAV_MISSION_TYPE_MISSION):
    """The upload handshake; returns the MISSION_ACK (and checks every request asked for the next item)."""
    sim.seen.clear()
    sim.gcs.mav.mission_count_send(1, 1, len(items), mtype)
    for i, it in enumerate(items):
        m = sim.until(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"))
        if m.get_type() == "MISSION_ACK":
            return m
        assert m.seq == i and m.mission_type == mtype
        sim.seen.clear()
        frame, cmd, p, north, east, alt = it
        lat, lon = _latlon(north, east) if cmd != M.MAV_CMD_NAV_RETURN_TO_LAUNCH else (0, 0)
        sim.gcs.mav.mission_item_int_send(1, 1, i, frame, cmd, int(i == 0), 1, *p, lat, lon, alt, mtype)
    return sim.until(lambda m: m.get_type() == "MISSION_ACK")


REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
MISSION = [(REL, M.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan), 0, 0, 2.0),
           (REL, M.MAV_CMD_NAV_WAYPOINT, (0, 0.5, 0, math.nan), 4.0, 0, 2.0),
           (M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, (1, 2.0, -1, 0), 0, 0, 0),
           (REL, M.MAV_CMD_NAV_LOITER_TIME, (1.0, 0, 0, math.nan), 4.0, 3.0, 2.5),
           (M.MAV_FRAME_MISSION, M.MAV_CMD_NAV_DELAY, (0.5, -1, -1, -1), 0, 0, 0),  # MAVSDK's loiter_time_s
           (REL, M.MAV_CMD_NAV_LAND, (0, 0, 0, math.nan), 4.0, 3.0, 0.0)]


def test_mission_protocol_upload_download_clear_and_fly(sim):
    # nothing yet: empty lists of every type, mission mode refused
    for mtype in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY):
        sim.seen.clear()
        sim.gcs.mav.mission_request_list_send(1, 1, mtype)
        c = sim.until(lambda m: m.get_type() == "MISSION_COUNT")
        assert c.count == 0 and c.mission_type == mtype
    sim.seen.clear()
    sim.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 4)
    assert sim.until(_ack(M.MAV_CMD_DO_SET_MODE)).result == M.MAV_RESULT_DENIED
    # refusals name their reason
    bad_frame = [(M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, (0, 0, 0, 0), 1, 1, 1)]
    assert _upload(sim, bad_frame).type == M.MAV_MISSION_UNSUPPORTED_FRAME
    assert _upload(sim, [(REL, M.MAV_CMD_NAV_LOITER_UNLIM, (0, 0, 0, 0), 1, 1, 1)]).type == M.MAV_MISSION_UNSUPPORTED
    assert _upload(sim, MISSION[:1], M.MAV_MISSION_TYPE_FENCE).type == M.MAV_MISSION_UNSUPPORTED
    assert _upload(sim, [], M.MAV_MISSION_TYPE_RALLY).type == M.MAV_MISSION_ACCEPTED  # empty is valid
    # upload, download the same items back
    assert _upload(sim, MISSION).type == M.MAV_MISSION_ACCEPTED
    sim.seen.clear()
    sim.gcs.mav.mission_request_list_send(1, 1, M.MAV_MISSION_TYPE_MISSION)
    assert sim.until(lambda m: m.get_type() == "MISSION_COUNT").count == len(MISSION)
    for i, (frame, cmd, p, north, east, alt) in enumerate(MISSION):
        sim.seen.clear()
        sim.gcs.mav.mission_request_int_send(1, 1, i, M.MAV_MISSION_TYPE_MISSION)
        it = sim.until(lambda m: m.get_type() == "MISSION_ITEM_INT")
        assert (it.seq, it.frame, it.command, it.z) == (i, frame, cmd, alt)
        if cmd != M.MAV_CMD_DO_CHANGE_SPEED:
            assert (it.x, it.y) == _latlon(north, east)
    sim.gcs.mav.mission_ack_send(1, 1, M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_TYPE_MISSION)
    # set current, MISSION_CURRENT answers
    sim.seen.clear()
    sim.gcs.mav.mission_set_current_send(1, 1, 1)
    assert sim.until(lambda m: m.get_type() == "MISSION_CURRENT").seq == 1
    sim.seen.clear()
    sim.gcs.mav.mission_set_current_send(1, 1, 0)
    assert sim.until(lambda m: m.get_type() == "MISSION_CURRENT" and m.seq == 0).total == len(MISSION)
    # fly it: MISSION_START (QGroundControl's way; MAVSDK switches the mode), then arm (as PX4 allows); every
    # item reached in order, landed and disarmed at the last one
    sim.seen.clear()
    sim.command(M.MAV_CMD_MISSION_START, 0, 0)
    assert sim.until(_ack(M.MAV_CMD_MISSION_START)).result == M.MAV_RESULT_ACCEPTED
    sim.seen.clear()
    sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    sim.until(_ack(M.MAV_CMD_COMPONENT_ARM_DISARM))
    took_off_at = []  # the altitude when the takeoff item is reported reached

    def landed():
        if not took_off_at and any(m.get_type() == "MISSION_ITEM_REACHED" for m in sim.seen):
            took_off_at.append(sim.veh.pilot.s["z"])
        return not sim.veh.pilot.armed
    _wait(sim, landed, 30)
    assert took_off_at[0] > 1.5
    reached = [m.seq for m in sim.seen if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == list(range(len(MISSION)))
    hb = [m for m in sim.seen if m.get_type() == "HEARTBEAT"]
    assert any(m.custom_mode == (4 << 16) | (4 << 24) for m in hb)
    assert abs(sim.veh.pilot.s["y"] - 4.0) < 0.3 and abs(sim.veh.pilot.s["x"] - 3.0) < 0.3 and sim.veh.pilot.s["z"] == 0.0
    # clear
    sim.seen.clear()
    sim.gcs.mav.mission_clear_all_send(1, 1, M.MAV_MISSION_TYPE_MISSION)
    assert sim.until(lambda m: m.get_type() == "MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    assert sim.veh.missions.items == []


# -- 4. setpoints in every frame, reposition, MAVProxy's takeoff -------------------------------------
def _offboard(sim, send, seconds):
    for i in range(int(seconds / 0.005)):
        if i % 4 == 0:
            send()
        if i % 200 == 0:
            sim.heartbeat()
        sim.step()


def test_body_frame_velocity_global_setpoints_and_reposition(sim):
    _fly(sim, 2.0)
    mav = sim.gcs.mav
    vel_only = 0b110111000111
    # heading east (NED yaw 90°), then 1 m/s forward in BODY_NED: the vehicle moves east, not north
    mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b100111111000,
                                           sim.veh.pilot.s["y"], sim.veh.pilot.s["x"], -2, 0, 0, 0, 0, 0, 0, math.pi / 2, 0)
    sim.step()
    sim.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
    _offboard(sim, lambda: mav.set_position_target_local_ned_send(
        0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b100111111000, 0, 0, -2, 0, 0, 0, 0, 0, 0, math.pi / 2, 0), 3)
    assert sim.veh.pilot.mode == "offboard"
    x0, y0 = sim.veh.pilot.s["x"], sim.veh.pilot.s["y"]
    for frame in (M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_FRD):
        _offboard(sim, lambda: mav.set_position_target_local_ned_send(0, 1, 1, frame, vel_only | (1 << 10), 0, 0, 0,
                                                                      1.0, 0, 0, 0, 0, 0, 0, 0), 1.5)
    assert sim.veh.pilot.mode == "offboard"
    assert sim.veh.pilot.s["x"] - x0 > 2.0 and abs(sim.veh.pilot.s["y"] - y0) < 0.3, (sim.veh.pilot.s["x"] - x0, sim.veh.pilot.s["y"] - y0)
    # LOCAL_OFFSET_NED: 1 m north of where the vehicle is
    here = sim.veh.pilot.s["y"]
    mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_OFFSET_NED, 0b101111111000, 1.0, 0, 0,
                                           0, 0, 0, 0, 0, 0, 0, 0)
    sim.step()
    assert abs(sim.veh.pilot.offboard["pos"][1] - (here + 1.0)) < 0.05
    # SET_POSITION_TARGET_GLOBAL_INT: 2 m above home, 5 m north 1 m east of it
    lat, lon = _latlon(5.0, 1.0)
    _offboard(sim, lambda: mav.set_position_target_global_int_send(
        0, 1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0b101111111000, lat, lon, 2.5, 0, 0, 0, 0, 0, 0, 0, 0), 6)
    s = sim.veh.pilot.s
    assert sim.veh.pilot.mode == "offboard" and abs(s["y"] - 5) < 0.2 and abs(s["x"] - 1) < 0.2 and abs(s["z"] - 2.5) < 0.2
    # an unsupported frame is refused and said so, never silently
    c0 = sim.veh.ep.counts["rejected"]
    sim.seen.clear()
    mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_GLOBAL, vel_only, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0)
    sim.step(3)
    assert sim.veh.ep.counts["rejected"] == c0 + 1
    assert any(m.get_type() == "STATUSTEXT" and "frame GLOBAL" in m.text for m in sim.seen)
    # DO_REPOSITION (MAVSDK goto_location) as COMMAND_INT, AMSL: hold mode, flies there
    lat, lon = _latlon(-2.0, -3.0)
    mav.command_int_send(1, 1, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_DO_REPOSITION, 0, 0, -1,
                         M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan, lat, lon, HOME[2] + 3.0)
    assert sim.until(_ack(M.MAV_CMD_DO_REPOSITION)).result == M.MAV_RESULT_ACCEPTED
    _wait(sim, lambda: math.hypot(sim.veh.pilot.s["y"] + 2, sim.veh.pilot.s["x"] + 3) < 0.2 and abs(sim.veh.pilot.s["z"] - 3) < 0.2, 8)
    assert sim.veh.pilot.mode == "hold"


def test_takeoff_as_mavproxy_sends_it_is_accepted_like_px4(sim):
    # MAVProxy `takeoff 3`: COMMAND_LONG, param7 = 3 (PX4 reads AMSL: below home, so the minimum altitude)
    sim.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0)  # disarmed: PX4 changes mode, arming takes off
    assert sim.until(_ack(M.MAV_CMD_NAV_TAKEOFF)).result == M.MAV_RESULT_ACCEPTED
    assert sim.until(lambda m: m.get_type() == "STATUSTEXT").text.startswith("Using minimum takeoff altitude")
    sim.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert sim.until(_ack(M.MAV_CMD_COMPONENT_ARM_DISARM)).result == M.MAV_RESULT_ACCEPTED
    _wait(sim, lambda: sim.veh.pilot.mode == "hold", 6)
    assert abs(sim.veh.pilot.s["z"] - sim.veh.ap["MIS_TAKEOFF_ALT"]) < 0.1
    # a command the vehicle does not know is answered UNSUPPORTED and counted
    sim.command(M.MAV_CMD_DO_SET_SERVO, 1, 1500)
    assert sim.until(_ack(M.MAV_CMD_DO_SET_SERVO)).result == M.MAV_RESULT_UNSUPPORTED


def _set(sim, name, value):
    sim.seen.clear()
    sim.gcs.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
    assert sim.until(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name).param_value == value


def test_return_climbs_flies_home_descends_hovers_and_lands_as_px4(sim):
    """PX4's return (docs.px4.io, Return Mode (Multicopter); rtl_params.c: RTL_DESCEND_ALT 30 m in 2..100,
    RTL_LAND_DELAY 0 s in -1..300): climb to RTL_RETURN_ALT where it is, fly home at it, descend to
    RTL_DESCEND_ALT, hover RTL_LAND_DELAY s, land, disarm; the mode is RETURN all along, as PX4's."""
    for name, value in (("RTL_RETURN_ALT", 6.0), ("RTL_DESCEND_ALT", 3.0), ("RTL_LAND_DELAY", 2.0)):
        _set(sim, name, value)
    _fly(sim, 2.0)
    lat, lon = _latlon(4.0, 0.0)
    sim.command(M.MAV_CMD_DO_REPOSITION, -1, M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan,
                lat / 1e7, lon / 1e7, HOME[2] + 2.0)
    pilot = sim.veh.pilot
    _wait(sim, lambda: math.hypot(pilot.s["y"] - 4, pilot.s["x"]) < 0.1 and pilot.mode == "hold", 10)
    sim.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    assert sim.until(_ack(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)).result == M.MAV_RESULT_ACCEPTED
    track = []  # (t s, north, east, up, mode, landed state)
    _wait(sim, lambda: track.append((sim.t / 1e9, pilot.s["y"], pilot.s["x"], pilot.s["z"], pilot.mode,
                                     pilot.landed_state)) or not pilot.armed, 40)
    assert {m for *_, m, _ in track[:-1]} == {"rtl"}  # RETURN until disarmed, no LAND mode on the way
    up_there = next(i for i, r in enumerate(track) if r[3] >= 5.2)
    assert all(math.hypot(n - 4, e) < 0.3 for _, n, e, *_ in track[:up_there]), "it climbs where it is first"
    home = next(r for r in track if math.hypot(r[1], r[2]) < 0.3)
    assert 5.2 < home[3] < 6.5, home  # home at the return altitude
    assert max(r[3] for r in track) < 6.5
    down = next(r[0] for r in track if r[0] > home[0] and r[3] <= 3.8)  # descended to RTL_DESCEND_ALT
    land = next(r[0] for r in track if r[0] > down and r[3] < 2.7)  # landing started
    assert land - down >= 2.0, (down, land)  # RTL_LAND_DELAY s over home first
    assert any(r[5] == M.MAV_LANDED_STATE_LANDING for r in track if r[0] > land)
    s = pilot.s
    assert math.hypot(s["x"], s["y"]) < 0.3 and s["z"] == 0.0 and pilot.mode == "hold"  # the mode before


def test_return_with_land_delay_minus_one_hovers_over_home(sim):
    """RTL_LAND_DELAY -1 (PX4): "the system will not land but loiter at RTL_DESCEND_ALT"."""
    for name, value in (("RTL_RETURN_ALT", 4.0), ("RTL_DESCEND_ALT", 3.0), ("RTL_LAND_DELAY", -1.0)):
        _set(sim, name, value)
    _fly(sim, 2.0)
    sim.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    assert sim.until(_ack(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)).result == M.MAV_RESULT_ACCEPTED
    pilot = sim.veh.pilot
    _wait(sim, lambda: pilot.rtl_phase == "loiter", 15)
    said = [m.text for m in sim.seen if m.get_type() == "STATUSTEXT"]
    assert any("not landing" in t for t in said), said
    for _ in range(3):  # 15 s more: still there, armed, in RETURN
        with pytest.raises(AssertionError):
            _wait(sim, lambda: not pilot.armed or pilot.s["z"] < 2.7, 5)
    assert pilot.mode == "rtl" and abs(pilot.s["z"] - 3.0) < 0.2 and pilot.landed_state == M.MAV_LANDED_STATE_IN_AIR
    # out of range or typed wrong: refused as PX4's metadata says
    c0 = sim.veh.ep.counts["rejected"]
    sim.gcs.mav.param_set_send(1, 1, b"RTL_DESCEND_ALT", 1.0, M.MAV_PARAM_TYPE_REAL32)
    sim.step(3)
    assert sim.veh.ep.counts["rejected"] == c0 + 1 and sim.veh.ap["RTL_DESCEND_ALT"] == 3.0


# -- 5. telemetry ------------------------------------------------------------------------------------
def test_telemetry_px4_streams(sim):
    sim.step(2000)  # 10 s
    kinds = {}
    for m in sim.seen:
        kinds.setdefault(m.get_type(), []).append(m)
    assert 4 <= len(kinds["HOME_POSITION"]) <= 6  # 0.5 Hz, without asking
    home = kinds["HOME_POSITION"][-1]
    assert (home.latitude, home.longitude, home.altitude) == (473977420, 85455940, 488000)
    gps = kinds["GPS_RAW_INT"][-1]
    assert gps.fix_type == M.GPS_FIX_TYPE_3D_FIX and gps.satellites_visible >= 6 and abs(gps.lat - 473977420) < 5
    assert len(kinds["SYSTEM_TIME"]) >= 9 and kinds["SYSTEM_TIME"][-1].time_unix_usec > 1.7e15
    bat = kinds["BATTERY_STATUS"][-1]
    assert 0 < bat.battery_remaining <= 100 and 14_000 < sum(bat.voltages[:4]) < 17_000
    st = kinds["SYS_STATUS"][-1]
    pre = M.MAV_SYS_STATUS_PREARM_CHECK
    assert st.onboard_control_sensors_present & pre and st.onboard_control_sensors_enabled & pre
    assert st.onboard_control_sensors_health & pre  # armable
    assert kinds["MISSION_CURRENT"][-1].mission_state == M.MISSION_STATE_NO_MISSION


# -- 6. mirrors bind loopback ---------------------------------------------------------------------------
def test_links_and_mirrors_bind_loopback_unless_told():
    port = free_udp_port()  # datagrams go to a port the OS chose, not a GCS's 14550 on a shared machine
    out = open_link(f"udpout:127.0.0.1:{port}")
    listen = open_link("udpin::0")  # no host: loopback, not every interface
    try:
        assert out.sock.getsockname()[0] == "127.0.0.1" and listen.sock.getsockname()[0] == "127.0.0.1"
    finally:
        out.close()
        listen.close()
    veh = EmulatedX3D("x3d", EmulatedX3D.Params(mirrors=[f"udpout:192.0.2.10:{port}"]))
    with pytest.raises(NodeError, match="leaves this machine.*mirror_bind"):
        _harness(veh, f"mirror-{time.monotonic_ns()}", "5ms")
    veh = EmulatedX3D("x3d", EmulatedX3D.Params(mirrors=[f"udpout:127.0.0.1:{port}"]))
    h = _harness(veh, f"mirror-{time.monotonic_ns()}", "5ms")
    try:
        h.run(until=1)
        assert [m.sock.getsockname()[0] for m in veh.ep.extra] == ["127.0.0.1"]
    finally:
        h.close()


def test_the_driver_skips_and_counts_telemetry_with_nan():
    """PX4 sends NaN for what it does not know; the driver must not publish it (its consumers would fault)."""
    from tests.test_mavlink_gcs import FakeVehicle, _driver, _step

    run = f"drvnan-{time.monotonic_ns()}"
    drv = _driver(run, tlog=False)
    fake = FakeVehicle(drv)
    try:
        fake.heartbeat()
        fake.send(M.MAVLink_local_position_ned_message(1, math.nan, 2.0, -3.0, 0, 0, 0))
        fake.send(M.MAVLink_attitude_message(1, 0.1, math.inf, 0, 0, 0, 0))
        fake.send(M.MAVLink_local_position_ned_message(2, 1.0, 2.0, -3.0, 0, 0, 0))
        time.sleep(0.05)
        _step(drv, 10_000_000)
        assert drv.ep.counts["rejected"] == 2
        assert drv.harness.values("fc/x") == [1.0] and drv.harness.published("fc/roll") == []
    finally:
        drv.harness.close()
        fake.sock.close()
