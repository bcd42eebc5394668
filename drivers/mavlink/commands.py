"""The emulated vehicle's commands (COMMAND_LONG, COMMAND_INT), as PX4 answers them: arm, disarm, kill,
takeoff, land, return, reposition, speed, set mode (PX4 custom modes incl. offboard and mission), mission
start and current item, SET_MESSAGE_INTERVAL, REQUEST_MESSAGE. Each parameter is checked
(:mod:`drivers.mavlink.wire`); a bad one is DENIED, counted and logged once, and every command is answered
with COMMAND_ACK.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from pymavlink.dialects.v20 import common as M

from . import mission as mis
from . import modes
from .pilot import Autopilot
from .sensors import Home
from .setpoints import frame_name
from .telemetry import Telemetry
from .wire import MAX_DISTANCE, Rejected, optional, within

_FORCE = 21196.0  # PX4's magic "force" value for arm/disarm


def command_name(cmd: int) -> str:
    e = M.enums["MAV_CMD"].get(cmd)
    return e.name.replace("MAV_CMD_", "") if e is not None else str(cmd)


class Commands:
    """Acts on commands with ``pilot``; ``send(msg, t)`` answers, ``refused(what, reason, t)`` logs a refusal,
    ``counts`` are the link's counters (``rejected``, ``unhandled``)."""

    def __init__(self, pilot: Autopilot, telemetry: Telemetry, missions: Any, home: Home,
                 send: Callable[[Any, int], Any], refused: Callable[[str, str, int], None], counts: dict[str, int]):
        self.pilot, self.telemetry, self.missions, self.home = pilot, telemetry, missions, home
        self.send, self.refused, self.counts = send, refused, counts
        self.actions: dict[int, Callable[[list[float], int | None, int], int]] = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            M.MAV_CMD_DO_FLIGHTTERMINATION: self._terminate,
            M.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            M.MAV_CMD_NAV_LAND: self._land,
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._rtl,
            M.MAV_CMD_DO_REPOSITION: self._reposition,
            M.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
            M.MAV_CMD_DO_SET_MODE: self._set_mode,
            M.MAV_CMD_DO_SET_MISSION_CURRENT: self._mission_current,
            M.MAV_CMD_MISSION_START: self._mission_start,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._message_interval,
            M.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._request_capabilities,
            M.MAV_CMD_GET_HOME_POSITION: self._request_home,
        }

    # -- the wire ------------------------------------------------------------------------------------
    def command_long(self, m: Any, t: int) -> None:
        self.run(m.command, [m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7], None,
                 m.get_srcSystem(), m.get_srcComponent(), t)

    def command_int(self, m: Any, t: int) -> None:
        # x, y: degE7 in global frames, metres * 1e4 in local ones
        scale = 1e-7 if m.frame in mis.GLOBAL_FRAMES or m.frame == M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT else 1e-4
        x = math.nan if m.x == 0x7FFFFFFF else m.x * scale  # INT32_MAX: "unchanged", as NaN in COMMAND_LONG
        y = math.nan if m.y == 0x7FFFFFFF else m.y * scale
        self.run(m.command, [m.param1, m.param2, m.param3, m.param4, x, y, m.z], m.frame,
                 m.get_srcSystem(), m.get_srcComponent(), t)

    def run(self, cmd: int, prm: list[float], frame: int | None, src_sys: int, src_comp: int, t: int) -> None:
        """Act on a command and answer COMMAND_ACK; invalid parameters are DENIED and counted."""
        result = self.result(cmd, prm, frame, t)
        self.send(M.MAVLink_command_ack_message(cmd, result, 0, 0, src_sys, src_comp), t)

    def result(self, cmd: int, prm: list[float], frame: int | None, t: int) -> int:
        """Act on a command: its MAV_RESULT (a refusal and an unsupported command counted)."""
        action = self.actions.get(cmd)
        try:
            result = action(prm, frame, t) if action is not None else M.MAV_RESULT_UNSUPPORTED
        except Rejected as exc:
            result = exc.result
            self.counts["rejected"] += 1
            self.refused(f"command {command_name(cmd)} refused", str(exc), t)
        if result == M.MAV_RESULT_UNSUPPORTED:
            self.counts["unhandled"] += 1
        return result

    def set_mode_custom(self, custom: int, t: int) -> int:
        name = modes.name_of(custom)
        if name.startswith("unknown"):
            raise Rejected(f"custom mode {custom:#x} is no PX4 mode", M.MAV_RESULT_UNSUPPORTED)
        return self.pilot.set_mode(name, t)

    # -- flight ----------------------------------------------------------------------------------------
    def _arm_disarm(self, prm: list[float], frame: int | None, t: int) -> int:
        want = round(within("param1 (arm: 0 or 1)", prm[0], -0.5, 1.49)) == 1  # PX4 rounds it
        return self.pilot.arm_command(want, abs(prm[1] - _FORCE) < 0.5, t)

    def _terminate(self, prm: list[float], frame: int | None, t: int) -> int:
        if within("param1 (terminate)", prm[0], 0, 1) >= 0.5:
            self.pilot.terminate(t)
        return M.MAV_RESULT_ACCEPTED

    def _takeoff(self, prm: list[float], frame: int | None, t: int) -> int:
        """PX4: param7 is the altitude (AMSL for COMMAND_LONG), NaN the minimum takeoff altitude."""
        yaw = optional("param4 (yaw)", prm[3], -360, 360)
        alt = None if math.isnan(prm[6]) else self.home.altitude(prm[6], frame)
        self.pilot.takeoff(alt, yaw, t)
        return M.MAV_RESULT_ACCEPTED

    def _land(self, prm: list[float], frame: int | None, t: int) -> int:
        for i in (3, 4, 5, 6):  # yaw, latitude, longitude, altitude: NaN = here
            if math.isinf(prm[i]):
                raise Rejected(f"param{i + 1} is {prm[i]}")
        self.pilot.enter("land", t)
        return M.MAV_RESULT_ACCEPTED

    def _rtl(self, prm: list[float], frame: int | None, t: int) -> int:
        self.pilot.enter("rtl", t)
        return M.MAV_RESULT_ACCEPTED

    def _reposition(self, prm: list[float], frame: int | None, t: int) -> int:
        """DO_REPOSITION (MAVSDK ``goto_location``): fly to lat/lon/alt in hold mode (NaN keeps an axis)."""
        speed = optional("param1 (speed)", prm[0], -1, 100)
        yaw = optional("param4 (yaw)", prm[3], -360, 360)
        lat = optional("param5 (latitude)", prm[4], -90, 90)
        lon = optional("param6 (longitude)", prm[5], -180, 180)
        alt = None if math.isnan(prm[6]) else self.home.altitude(prm[6], frame)
        if (lat is None) != (lon is None):
            raise Rejected("latitude and longitude: both or neither")
        if frame is not None and frame not in mis.GLOBAL_FRAMES:
            raise Rejected(f"frame {frame_name(frame)}: DO_REPOSITION needs a global frame")
        pilot, s = self.pilot, self.pilot.s
        if not pilot.flying:
            return M.MAV_RESULT_TEMPORARILY_REJECTED  # PX4: reposition needs a flying vehicle
        x, y = (s["x"], s["y"]) if lat is None else self.home.enu_of(lat, lon)
        if math.hypot(x, y) > MAX_DISTANCE:
            raise Rejected(f"target {math.hypot(x, y):.0f} m from home")
        pilot.reposition(x, y, s["z"] if alt is None else max(alt, 0.5), yaw, speed, t)
        return M.MAV_RESULT_ACCEPTED

    def _change_speed(self, prm: list[float], frame: int | None, t: int) -> int:
        speed = within("param2 (speed)", prm[1], -1, 100)
        self.pilot.speed = None if speed < 0 else speed
        return M.MAV_RESULT_ACCEPTED

    # -- modes and missions ----------------------------------------------------------------------------
    def _set_mode(self, prm: list[float], frame: int | None, t: int) -> int:
        flags = int(within("param1 (base mode)", prm[0], 0, 255))
        main = int(within("param2 (main mode)", prm[1], 0, 255))
        sub = int(within("param3 (sub mode)", prm[2], 0, 255))
        if not flags & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            raise Rejected("DO_SET_MODE without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (PX4 custom modes only)")
        return self.set_mode_custom((main << 16) | (sub << 24), t)

    def _mission_current(self, prm: list[float], frame: int | None, t: int) -> int:
        seq = int(within("param1 (item)", prm[0], -1, mis.MAX_ITEMS))
        if seq >= 0 and not self.missions.set_current(seq):
            raise Rejected(f"no mission item {seq}")
        self.pilot.item_started = None
        self.missions.send_current(t, self.pilot.mission_state, self.pilot.mode == "mission")
        return M.MAV_RESULT_ACCEPTED

    def _mission_start(self, prm: list[float], frame: int | None, t: int) -> int:
        first = optional("param1 (first item)", prm[0], 0, mis.MAX_ITEMS)
        if first is not None and self.missions.items and not self.missions.set_current(int(first)):
            raise Rejected(f"no mission item {int(first)}")
        return self.set_mode_custom(modes.custom_mode("mission"), t)

    # -- telemetry -------------------------------------------------------------------------------------
    def _message_interval(self, prm: list[float], frame: int | None, t: int) -> int:
        name = self.telemetry.msg_name(int(within("param1 (message id)", prm[0], 0, 2 ** 24 - 1)))
        us = within("param2 (interval)", prm[1], -1, 1e9)
        if name is None:
            return M.MAV_RESULT_DENIED
        if -1 < us < 0:
            raise Rejected(f"interval {us} us: -1 (off), 0 (default) or > 0")
        self.telemetry.set_interval(name, us, t)
        return M.MAV_RESULT_ACCEPTED

    def _request_message(self, prm: list[float], frame: int | None, t: int) -> int:
        mid = int(within("param1 (message id)", prm[0], 0, 2 ** 24 - 1))
        return M.MAV_RESULT_ACCEPTED if self.telemetry.request(mid) else M.MAV_RESULT_DENIED

    def _request_capabilities(self, prm: list[float], frame: int | None, t: int) -> int:
        self.telemetry.pending_once.append(str(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
        return M.MAV_RESULT_ACCEPTED

    def _request_home(self, prm: list[float], frame: int | None, t: int) -> int:
        self.telemetry.pending_once.append("HOME_POSITION")
        return M.MAV_RESULT_ACCEPTED
