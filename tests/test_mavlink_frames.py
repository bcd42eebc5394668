"""ENU/FLU <-> NED/FRD conversions of the MAVLink drivers."""

import math

import numpy as np
import pytest

from drivers.mavlink import frames  # noqa: F401  (import path check)
from hil.drivers.mavlink.frames import (enu_to_ned, euler_enu_to_ned, euler_to_quat, flu_to_frd, quat_enu_to_ned,
                                        quat_ned_to_enu, quat_to_euler)


def _rot(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


T = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]])  # ENU -> NED
F = np.diag([1, -1, -1])  # FRD <-> FLU


@pytest.mark.parametrize("rpy", [(0, 0, 0), (0.3, -0.2, 1.0), (-0.5, 0.4, -2.5), (0.1, 0.2, 3.0)])
def test_attitude_conversion_matches_rotation_matrices(rpy):
    q_enu = euler_to_quat(*rpy)
    q_ned = quat_enu_to_ned(q_enu)
    assert np.allclose(_rot(q_ned), T @ _rot(q_enu) @ F, atol=1e-12)
    # Euler shortcut agrees with the quaternion route
    assert np.allclose(quat_to_euler(q_ned), euler_enu_to_ned(*rpy), atol=1e-9)
    # and the inverse gets back
    back = quat_ned_to_enu(q_ned)
    assert np.allclose(_rot(back), _rot(q_enu), atol=1e-12)


def test_vectors_and_signs():
    assert enu_to_ned(1, 2, 3) == (2, 1, -3)  # east 1, north 2, up 3 -> north 2, east 1, down -3
    assert flu_to_frd(1, 2, 3) == (1, -2, -3)
    # facing east in ENU (yaw 0) is yaw +90° in NED
    assert math.isclose(euler_enu_to_ned(0, 0, 0)[2], math.pi / 2)
    # a nose-down pitch (positive in FLU) is negative in FRD
    assert euler_enu_to_ned(0, 0.1, 0)[1] == -0.1
    # accelerometer at rest: +g up in FLU -> -g on z in FRD (MAVLink HIGHRES_IMU convention)
    assert flu_to_frd(0, 0, 9.807)[2] == -9.807
