"""ENU/FLU (the X3D FMU, hil's world frame) <-> NED/FRD (MAVLink, PX4).

Positions and world vectors: x_NED = y_ENU, y_NED = x_ENU, z_NED = -z_ENU (the map is its own inverse).
Body vectors: FRD = (x, -y, -z) of FLU (also its own inverse). Body rates convert like body vectors.
Attitude: R_NED/FRD = T · R_ENU/FLU · F with T the ENU->NED swap (a 180° turn about (1,1,0)/√2) and
F = diag(1,-1,-1) (180° about x), so q_NED = q_T ⊗ q_ENU ⊗ q_F. Euler angles Z-Y-X: roll is unchanged,
pitch changes sign (FLU's positive pitch is nose down, FRD's is nose up) and yaw_NED = π/2 - yaw_ENU.
"""

from __future__ import annotations

import math

_S = math.sqrt(0.5)


def wrap_pi(a: float) -> float:
    """Wrap an angle to (-π, π]."""
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def enu_to_ned(x: float, y: float, z: float) -> tuple[float, float, float]:
    return y, x, -z


ned_to_enu = enu_to_ned


def flu_to_frd(x: float, y: float, z: float) -> tuple[float, float, float]:
    return x, -y, -z


frd_to_flu = flu_to_frd


def qmul(a: tuple[float, float, float, float], b: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


_QT = (0.0, _S, _S, 0.0)  # ENU -> NED (world)
_QF = (0.0, 1.0, 0.0, 0.0)  # FRD -> FLU (body)


def quat_enu_to_ned(q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    """Body FLU -> world ENU quaternion to body FRD -> world NED (w, x, y, z), with w >= 0."""
    r = qmul(qmul(_QT, q), _QF)
    return r if r[0] >= 0 else (-r[0], -r[1], -r[2], -r[3])


def quat_ned_to_enu(q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    """Inverse of :func:`quat_enu_to_ned` (q_T and q_F are their own inverses up to sign)."""
    r = qmul(qmul(_QT, q), _QF)
    return r if r[0] >= 0 else (-r[0], -r[1], -r[2], -r[3])


def euler_enu_to_ned(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    return roll, -pitch, wrap_pi(math.pi / 2 - yaw)


euler_ned_to_enu = euler_enu_to_ned


def quat_to_euler(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """Z-Y-X Euler angles (roll, pitch, yaw) of a body->world quaternion."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    s = max(-1.0, min(1.0, 2 * (w * y - z * x)))
    pitch = math.asin(s)
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def euler_to_quat(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)
