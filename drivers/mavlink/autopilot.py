"""The emulated X3D's onboard flight control, in the FMU's frames (world ENU, body FLU): a PX4-style
cascade position (P) -> velocity (PI) -> acceleration -> thrust vector and attitude -> attitude (P on
the quaternion error) -> body-rate commands, which the FMU's profile 0 (rate command) executes.

Gains and limits are the autopilot parameters (PX4 names) in :data:`DEFAULT_PARAMS`; the parameter
protocol reads and writes them.
"""

from __future__ import annotations

import math
from math import cos, hypot, radians, sin, sqrt, tan  # (module names: compiled, a cheaper look-up than math's)

from .frames import wrap_pi
from .params import INT32, ParamError, ParamStore

#: The autopilot's parameter set: name -> default (REAL32 on the wire unless in :data:`PARAM_TYPES`).
DEFAULT_PARAMS: dict[str, float] = {
    "MPC_XY_P": 0.95,
    "MPC_XY_VEL_P_ACC": 1.8,
    "MPC_XY_VEL_I_ACC": 0.4,
    "MPC_XY_VEL_MAX": 5.0,
    "MPC_Z_P": 1.0,
    "MPC_Z_VEL_P_ACC": 4.0,
    "MPC_Z_VEL_I_ACC": 2.0,
    "MPC_Z_VEL_MAX_UP": 3.0,
    "MPC_Z_VEL_MAX_DN": 1.5,
    "MPC_TKO_SPEED": 1.5,
    "MPC_LAND_SPEED": 0.7,
    "MPC_TILTMAX_AIR": 45.0,  # degrees
    "MPC_THR_HOVER": 0.5,  # normalised hover thrust (set from the FMU's mass and thrust_max at start)
    "MC_ROLL_P": 6.5,
    "MC_PITCH_P": 6.5,
    "MC_YAW_P": 2.8,
    "MC_ROLLRATE_MAX": 220.0,  # deg/s: offboard body-rate setpoints are limited to these
    "MC_PITCHRATE_MAX": 220.0,
    "MC_YAWRATE_MAX": 200.0,
    "MPC_XY_CRUISE": 5.0,  # m/s: missions and reposition
    "NAV_ACC_RAD": 2.0,  # m: a waypoint is reached within this radius (unless the item says)
    "MIS_TAKEOFF_ALT": 2.5,  # m above home
    "RTL_RETURN_ALT": 60.0,  # m above home: return climbs to it first (if lower), then flies home (PX4's default)
    "RTL_DESCEND_ALT": 30.0,  # m above home: over home, return descends to it (if higher) before landing
    "RTL_LAND_DELAY": 0.0,  # s hovering at RTL_DESCEND_ALT before landing (-1: hover there, never land)
    "COM_DL_LOSS_T": 3.0,  # s without a GCS heartbeat before the data-link failsafe (land)
    "COM_OF_LOSS_T": 1.0,  # s without offboard setpoints before falling back to hold
    "COM_DISARM_LAND": 2.0,  # s on the ground after landing before auto-disarm (<0: never)
    "COM_DISARM_PRFLT": 10.0,  # s armed on the ground without taking off before auto-disarm (<0: never)
    "NAV_DLL_ACT": 3.0,  # data-link loss action (PX4): 0 none, 1 hold, 2 return, 3 land, 5 terminate, 6 lockdown
    "SYS_AUTOSTART": 4001.0,
}

#: The INT32 parameters (as in PX4); the others are REAL32.
PARAM_TYPES: dict[str, int] = {"COM_DL_LOSS_T": INT32, "NAV_DLL_ACT": INT32, "SYS_AUTOSTART": INT32}
#: Parameters that take only some values (PX4's enum parameters).
PARAM_CHOICES: dict[str, tuple[float, ...]] = {"NAV_DLL_ACT": (0, 1, 2, 3, 5, 6)}
#: Valid ranges (PX4's parameter metadata, widened where the emulated vehicle still flies); a set outside
#: is refused, as QGroundControl refuses it before sending.
PARAM_RANGES: dict[str, tuple[float, float]] = {
    "MPC_XY_P": (0.0, 2.0), "MPC_XY_VEL_P_ACC": (0.0, 10.0), "MPC_XY_VEL_I_ACC": (0.0, 60.0),
    "MPC_XY_VEL_MAX": (0.0, 20.0), "MPC_Z_P": (0.0, 1.5), "MPC_Z_VEL_P_ACC": (0.0, 15.0),
    "MPC_Z_VEL_I_ACC": (0.0, 10.0), "MPC_Z_VEL_MAX_UP": (0.5, 8.0), "MPC_Z_VEL_MAX_DN": (0.5, 4.0),
    "MPC_TKO_SPEED": (0.5, 5.0), "MPC_LAND_SPEED": (0.2, 5.0), "MPC_TILTMAX_AIR": (20.0, 89.0),
    "MPC_THR_HOVER": (0.05, 0.95), "MC_ROLL_P": (0.0, 12.0), "MC_PITCH_P": (0.0, 12.0), "MC_YAW_P": (0.0, 5.0),
    "MC_ROLLRATE_MAX": (0.0, 1800.0), "MC_PITCHRATE_MAX": (0.0, 1800.0), "MC_YAWRATE_MAX": (0.0, 1800.0),
    "MPC_XY_CRUISE": (0.5, 20.0), "NAV_ACC_RAD": (0.05, 200.0), "MIS_TAKEOFF_ALT": (0.0, 80.0),
    "RTL_RETURN_ALT": (0.0, 150.0), "RTL_DESCEND_ALT": (2.0, 100.0), "RTL_LAND_DELAY": (-1.0, 300.0),
    "COM_DL_LOSS_T": (1, 300), "COM_OF_LOSS_T": (0.0, 60.0), "COM_DISARM_LAND": (-1.0, 20.0),
    "COM_DISARM_PRFLT": (-1.0, 60.0), "SYS_AUTOSTART": (0, 9_999_999),
}

G = 9.807


def airframe_params(hover_thrust: float, thrust_max: float, overrides: dict[str, float]) -> ParamStore:
    """PX4's parameters with this airframe's hover thrust, then a scenario's overrides (ValueError names the
    one that is unknown or out of range)."""
    ap = ParamStore(DEFAULT_PARAMS, PARAM_TYPES, PARAM_CHOICES, PARAM_RANGES)
    ap.set("MPC_THR_HOVER", hover_thrust / thrust_max)
    for k, v in overrides.items():
        if k not in ap:
            raise ValueError(f"unknown autopilot parameter {k!r}; known: {', '.join(ap.names)}")
        try:
            ap.set(k, v)
        except ParamError as exc:
            raise ValueError(f"autopilot.{k}: {exc}") from None
    return ap


# (The vectors as components: compiled, autopilot.pxd makes them C doubles and the helpers' results C tuples; the
# same operations in the same order either way.)
def _norm(x, y, z):
    n = sqrt(x * x + y * y + z * z)
    return (x / n, y / n, z / n) if n > 1e-9 else (0.0, 0.0, 1.0)


def _cross(a0, a1, a2, b0, b1, b2):
    return (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


def _square(x):
    """x ** 2 as a Python float (glibc's pow: gcc would fold a C double's into x * x, which rounds otherwise)."""
    return x ** 2


def _error(qw, qx, qy, qz, bw, bx, by, bz):
    """The attitude error q⁻¹ ⊗ q_sp: frames.qmul of q's conjugate, its operations in C doubles."""
    aw, ax, ay, az = qw, -qx, -qy, -qz
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def rot_to_quat(m00, m10, m20, m01, m11, m21, m02, m12, m22) -> tuple[float, float, float, float]:
    """Quaternion of the rotation matrix with columns (m00, m10, m20), (m01, m11, m21), (m02, m12, m22)."""
    tr = m00 + m11 + m22
    if tr > 0:
        s = sqrt(tr + 1.0) * 2
        return (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    if m00 > m11 and m00 > m22:
        s = sqrt(1.0 + m00 - m11 - m22) * 2
        return ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    if m11 > m22:
        s = sqrt(1.0 + m11 - m00 - m22) * 2
        return ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    s = sqrt(1.0 + m22 - m00 - m11) * 2
    return ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)


class FlightControl:
    """Position/velocity/attitude control for a rate-commanded quadrotor (ENU/FLU)."""

    def __init__(self, params: dict[str, float], thrust_max: float):
        self.p = params
        self.thrust_max = thrust_max
        self.reset()

    def reset(self) -> None:
        self.vel_int = [0.0, 0.0, 0.0]

    def velocity_setpoint(self, pos, pos_sp, vel_ff=(0.0, 0.0, 0.0), mask=(True, True, True)):
        """P on the position error (axes in ``mask``) plus feed-forward, limited like PX4."""
        p = self.p
        kxy, kz = p["MPC_XY_P"], p["MPC_Z_P"]
        return self.limit_velocity([vel_ff[0] + (kxy * (pos_sp[0] - pos[0]) if mask[0] else 0.0),
                                    vel_ff[1] + (kxy * (pos_sp[1] - pos[1]) if mask[1] else 0.0),
                                    vel_ff[2] + (kz * (pos_sp[2] - pos[2]) if mask[2] else 0.0)])

    def limit_velocity(self, v):
        p = self.p
        vmax = p["MPC_XY_VEL_MAX"]
        h = hypot(v[0], v[1])
        if h > vmax:
            v = [v[0] * vmax / h, v[1] * vmax / h, v[2]]
        vz = min(max(v[2], -p["MPC_Z_VEL_MAX_DN"]), p["MPC_Z_VEL_MAX_UP"])
        return [v[0], v[1], vz]

    def thrust_and_attitude(self, vel, vel_sp, yaw_sp: float, dt: float, acc_ff=(0.0, 0.0, 0.0),
                            integrate: bool = True):
        """Velocity PI -> (thrust in N, desired attitude quaternion FLU->ENU)."""
        p, vi = self.p, self.vel_int
        vx, vy, vz = vel
        sx, sy, sz = vel_sp
        afx, afy, afz = acc_ff
        i0, i1, i2 = vi
        kxy, kz = p["MPC_XY_VEL_P_ACC"], p["MPC_Z_VEL_P_ACC"]
        ex, ey, ez = sx - vx, sy - vy, sz - vz
        # specific thrust direction: acceleration (PI on the velocity error) plus gravity compensation, tilt
        # limited (written out per axis: this runs every step)
        fx = afx + kxy * ex + i0
        fy = afy + kxy * ey + i1
        fz = max(afz + kz * ez + i2 + G, 0.1 * G)
        tilt_max = radians(p["MPC_TILTMAX_AIR"])
        h = hypot(fx, fy)
        hmax = fz * tan(tilt_max)
        saturated = h > hmax
        if saturated:
            fx, fy = fx * hmax / h, fy * hmax / h
        thrust_norm = p["MPC_THR_HOVER"] * sqrt(_square(fx) + _square(fy) + _square(fz)) / G
        thrust_norm = min(max(thrust_norm, 0.0), 1.0)
        # integrate (anti-windup: freeze on the ground and when the thrust or the tilt saturates)
        if integrate and dt > 0 and not saturated and 0.0 < thrust_norm < 1.0:
            kixy, kiz = p["MPC_XY_VEL_I_ACC"], p["MPC_Z_VEL_I_ACC"]
            vi[0] = min(max(i0 + kixy * ex * dt, -5.0), 5.0)
            vi[1] = min(max(i1 + kixy * ey * dt, -5.0), 5.0)
            vi[2] = min(max(i2 + kiz * ez * dt, -5.0), 5.0)
        # the attitude's columns: b3 along the thrust, b2 = b3 x (the yaw's heading), b1 = b2 x b3
        b3x, b3y, b3z = _norm(fx, fy, fz)
        cx, cy, cz = _cross(b3x, b3y, b3z, cos(yaw_sp), sin(yaw_sp), 0.0)
        b2x, b2y, b2z = _norm(cx, cy, cz)
        b1x, b1y, b1z = _cross(b2x, b2y, b2z, b3x, b3y, b3z)
        return thrust_norm * self.thrust_max, rot_to_quat(b1x, b1y, b1z, b2x, b2y, b2z, b3x, b3y, b3z)

    def rates(self, q, q_sp, rate_ff=(0.0, 0.0, 0.0)):
        """Body-rate commands (FLU) from the attitude error q⁻¹ ⊗ q_sp."""
        p = self.p
        qw, qx, qy, qz = q
        bw, bx, by, bz = q_sp
        rx, ry, rz = rate_ff
        ew, ex, ey, ez = _error(qw, qx, qy, qz, bw, bx, by, bz)
        s = 2.0 if ew >= 0 else -2.0
        return (rx + p["MC_ROLL_P"] * s * ex, ry + p["MC_PITCH_P"] * s * ey, rz + p["MC_YAW_P"] * s * ez)


def yaw_of(q) -> float:
    w, x, y, z = q
    return wrap_pi(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
