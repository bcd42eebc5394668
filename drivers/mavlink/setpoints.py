"""Offboard setpoints from the wire: SET_POSITION_TARGET_LOCAL_NED (local, offset and body frames),
SET_POSITION_TARGET_GLOBAL_INT and SET_ATTITUDE_TARGET, each checked field by field (a bad one is
:class:`~drivers.mavlink.wire.Rejected`) and turned into the autopilot's setpoint in ENU/FLU.

A position setpoint is ``{"kind": "position", "pos", "vel", "acc", "yaw", "yaw_rate", "pos_mask"}`` (None for
what the type_mask ignores), an attitude one ``{"kind": "attitude", "q", "rates", "thrust"}`` (thrust in N).
"""

from __future__ import annotations

import math
from math import isfinite
from typing import Any

from pymavlink.dialects.v20 import common as M

from .frames import enu_to_ned, euler_enu_to_ned, flu_to_frd, quat_ned_to_enu, wrap_pi
from .mission import GLOBAL_FRAMES
from .sensors import Home
from .wire import MAX_ACCEL, MAX_DISTANCE, MAX_SPEED, Rejected, finite, within

#: SET_POSITION_TARGET_LOCAL_NED frames: frame -> (positions are offsets from the vehicle, rotated by its heading)
LOCAL_FRAMES = {M.MAV_FRAME_LOCAL_NED: (False, False), M.MAV_FRAME_LOCAL_OFFSET_NED: (True, False),
                M.MAV_FRAME_BODY_NED: (True, True), M.MAV_FRAME_BODY_OFFSET_NED: (True, True),
                M.MAV_FRAME_BODY_FRD: (True, True)}


def frame_name(frame: int) -> str:
    e = M.enums["MAV_FRAME"].get(frame)
    return e.name.replace("MAV_FRAME_", "") if e is not None else str(frame)


def _axes(what: str, type_mask: int, bit: int, values: tuple[float, float, float], limit: float):
    """The used axes of a setpoint vector (None where the type_mask ignores them; None if all are)."""
    used = (not type_mask & (1 << bit), not type_mask & (2 << bit), not type_mask & (4 << bit))
    if not (used[0] or used[1] or used[2]):
        return None
    for i in range(3):
        v = values[i]
        if used[i] and not (isfinite(v) and -limit <= v <= limit):
            within(f"{what}[{i}]", v, -limit, limit)  # (raises, naming the axis: formatted only then)
    return (values[0] if used[0] else None, values[1] if used[1] else None, values[2] if used[2] else None)


def _turned(v: tuple[float, float, float], s: dict[str, float], body: bool) -> tuple[float, float, float]:
    """``v`` of a local frame in NED: a body frame's turned by the vehicle's heading (``s``, its state)."""
    return _heading_rotation(s["yaw"], v) if body else v


def _heading_rotation(yaw_enu: float, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """Forward/right/down (a body frame turned by the heading only, as PX4 reads BODY_NED) -> NED."""
    psi = euler_enu_to_ned(0.0, 0.0, yaw_enu)[2]
    c, s = math.cos(psi), math.sin(psi)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


class SetpointReader:
    """Reads offboard setpoints against the vehicle's ``state`` (ENU), its autopilot parameters ``ap`` (rate
    limits), its ``home`` and ``thrust_max`` (N, what a normalised thrust of 1 is)."""

    def __init__(self, ap: Any, home: Home, thrust_max: float):
        self.ap, self.home, self.thrust_max = ap, home, thrust_max

    def local(self, m: Any, s: dict[str, float]) -> dict[str, Any]:
        frame = m.coordinate_frame
        if frame not in LOCAL_FRAMES:
            raise Rejected(f"frame {frame_name(frame)} is not supported here (LOCAL_NED, LOCAL_OFFSET_NED, "
                           "BODY_NED, BODY_OFFSET_NED, BODY_FRD; global ones: SET_POSITION_TARGET_GLOBAL_INT)")
        offset, body = LOCAL_FRAMES[frame]
        tm = m.type_mask
        pos = _axes("position", tm, 0, (m.x, m.y, m.z), MAX_DISTANCE)
        vel = _axes("velocity", tm, 3, (m.vx, m.vy, m.vz), MAX_SPEED)
        acc = _axes("acceleration", tm, 6, (m.afx, m.afy, m.afz), MAX_ACCEL)
        mask = None
        if pos is not None:
            mask = (not tm & 2, not tm & 1, not tm & 4)  # ENU x is NED y
            p = _turned(tuple([v if v is not None else 0.0 for v in pos]), s, body)
            if offset:
                here = enu_to_ned(s["x"], s["y"], s["z"])
                p = (here[0] + p[0], here[1] + p[1], here[2] + p[2])
            pos = enu_to_ned(*p)  # NED -> ENU is the same swap
        # (the ignored axes 0.0, and so is -0.0: ``or``)
        if vel is not None:
            vel = enu_to_ned(*_turned((vel[0] or 0.0, vel[1] or 0.0, vel[2] or 0.0), s, body))
        if acc is not None:
            acc = enu_to_ned(*_turned((acc[0] or 0.0, acc[1] or 0.0, acc[2] or 0.0), s, body))
        return self._position(pos, vel, acc, mask, tm, m.yaw, m.yaw_rate)

    def global_int(self, m: Any, s: dict[str, float]) -> dict[str, Any]:
        frame = m.coordinate_frame
        if frame not in GLOBAL_FRAMES:
            raise Rejected(f"frame {frame_name(frame)} is not supported (GLOBAL_INT, GLOBAL_RELATIVE_ALT_INT)")
        tm = m.type_mask
        pos = mask = None
        if tm & 0b111 != 0b111:
            lat = within("lat_int", m.lat_int / 1e7, -90, 90)
            lon = within("lon_int", m.lon_int / 1e7, -180, 180)
            alt = self.home.altitude(m.alt, frame) if not tm & 4 else s["z"]
            x, y = self.home.enu_of(lat, lon)
            if math.hypot(x, y) > MAX_DISTANCE:
                raise Rejected(f"target {math.hypot(x, y):.0f} m from home")
            pos = (x, y, alt)
            mask = (not tm & 2, not tm & 1, not tm & 4)  # lon is east (ENU x), lat north
        vel = _axes("velocity", tm, 3, (m.vx, m.vy, m.vz), MAX_SPEED)
        acc = _axes("acceleration", tm, 6, (m.afx, m.afy, m.afz), MAX_ACCEL)
        vel = enu_to_ned(*(v or 0.0 for v in vel)) if vel is not None else None
        acc = enu_to_ned(*(v or 0.0 for v in acc)) if acc is not None else None
        return self._position(pos, vel, acc, mask, tm, m.yaw, m.yaw_rate)

    def _position(self, pos, vel, acc, mask, tm: int, yaw: float, yaw_rate: float) -> dict[str, Any]:
        yaw_sp = None if tm & (1 << 10) else wrap_pi(math.pi / 2 - within("yaw", yaw, -100, 100))
        yaw_max = math.radians(self.ap["MC_YAWRATE_MAX"])
        rate_sp = None if tm & (1 << 11) else -min(max(within("yaw_rate", yaw_rate, -1e3, 1e3), -yaw_max), yaw_max)
        if pos is None and vel is None and acc is None and yaw_sp is None and rate_sp is None:
            raise Rejected("type_mask ignores every field")
        return {"kind": "position", "pos": pos, "vel": vel, "acc": acc, "yaw": yaw_sp, "yaw_rate": rate_sp,
                "pos_mask": mask or (True, True, True)}

    def attitude(self, m: Any) -> dict[str, Any]:
        tm = m.type_mask
        q = None
        if not tm & (1 << 7):
            finite("q", *m.q)
            n = math.sqrt(sum(c * c for c in m.q))
            if not 0.5 < n < 2.0:
                raise Rejected(f"q has norm {n:g}, not a rotation")
            q = quat_ned_to_enu(tuple(c / n for c in m.q))
        rates = None
        if (tm & 0b111) != 0b111:
            for v in (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate):
                within("body rate", v, -1e3, 1e3)
            lim = [math.radians(self.ap[k]) for k in ("MC_ROLLRATE_MAX", "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX")]
            r = [0.0 if tm & (1 << i) else min(max(v, -lim[i]), lim[i])
                 for i, v in enumerate((m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate))]
            rates = flu_to_frd(*r)
        thrust = None
        if not tm & (1 << 6):
            thrust = min(max(within("thrust", m.thrust, -1e3, 1e3), 0.0), 1.0) * self.thrust_max
        if q is None and rates is None and thrust is None:
            raise Rejected("type_mask ignores every field")
        return {"kind": "attitude", "q": q, "rates": rates, "thrust": thrust}
