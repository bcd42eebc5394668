"""The emulated vehicle's sensor models beyond the plant's IMU: where home is (GPS, barometer), the earth's
magnetic field as the magnetometer sees it, and the battery's charge. Each is a pure model of the vehicle's
state, so the telemetry (:mod:`drivers.mavlink.telemetry`) only formats what they say.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as M

from .frames import quat_enu_to_ned
from .mission import GLOBAL_FRAMES
from .wire import MAX_ALT, Rejected, within

EARTH_RADIUS = 6_378_137.0
MAG_NED = (0.21, 0.015, 0.43)  # gauss, roughly central Europe
BATTERY_MAH = 5000.0  # 4S pack of the emulated vehicle
BATTERY_START = 0.9


class Home:
    """Home (the ENU origin) on the earth: local metres <-> latitude/longitude, altitudes above it."""

    def __init__(self, lat: float, lon: float, alt: float):
        self.lat, self.lon, self.alt = lat, lon, alt

    def latlon(self, x_east: float, y_north: float) -> tuple[float, float]:
        lat = self.lat + math.degrees(y_north / EARTH_RADIUS)
        lon = self.lon + math.degrees(x_east / (EARTH_RADIUS * math.cos(math.radians(self.lat))))
        return lat, lon

    def enu_of(self, lat: float, lon: float) -> tuple[float, float]:
        """Inverse of :meth:`latlon`: (east, north) metres from home."""
        y_north = math.radians(lat - self.lat) * EARTH_RADIUS
        x_east = math.radians(lon - self.lon) * EARTH_RADIUS * math.cos(math.radians(self.lat))
        return x_east, y_north

    def altitude(self, value: float, frame: int | None) -> float:
        """A command's altitude as metres above home: AMSL (COMMAND_LONG, GLOBAL frames) or relative."""
        relative = frame is not None and GLOBAL_FRAMES.get(frame, False)
        if frame == M.MAV_FRAME_GLOBAL_TERRAIN_ALT or frame == M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT:
            raise Rejected("terrain-relative altitude: the emulated vehicle has no terrain data")
        within("altitude", value, -MAX_ALT, MAX_ALT)
        return value if relative else value - self.alt


def pressure_hpa(alt_amsl: float) -> float:
    """The standard atmosphere's static pressure at an altitude (m AMSL)."""
    return 1013.25 * (1 - 2.25577e-5 * alt_amsl) ** 5.25588


def magnetometer(q_enu: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """The earth field (NED) seen in body FRD at the attitude ``q_enu`` (FLU -> ENU): R_NED/FRDᵀ · m."""
    w, x, y, z = quat_enu_to_ned(q_enu)
    mx, my, mz = MAG_NED
    # rotate world -> body with the conjugate quaternion
    r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)
    r10, r11, r12 = 2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)
    r20, r21, r22 = 2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)
    return (r00 * mx + r01 * my + r02 * mz, r10 * mx + r11 * my + r12 * mz, r20 * mx + r21 * my + r22 * mz)


class Battery:
    """A 4S LiPo pack drained by a current that follows the thrust."""

    def __init__(self) -> None:
        self.consumed_mah = 0.0
        self.current_a = 0.5

    def update(self, thrust: float, armed: bool, dt: float) -> None:
        """The draw at this step's thrust (N), and the charge it took over ``dt`` seconds when armed."""
        self.current_a = thrust * 2.0 if armed else 0.5  # A: a plausible draw for the thrust
        if armed:
            self.consumed_mah += self.current_a * dt / 3.6

    def remaining(self) -> int:
        """Percent left."""
        return max(0, int(round(100 * (BATTERY_START - self.consumed_mah / BATTERY_MAH))))

    def voltage(self) -> float:
        return 14.8 + 2.0 * self.remaining() / 100  # 4S LiPo, roughly linear between 3.7 and 4.2 V a cell
