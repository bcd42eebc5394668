"""The emulated vehicle's telemetry streams: which messages go out when (rates a ground station may change
with SET_MESSAGE_INTERVAL, one-off requests), and each message built from the autopilot's state and the
sensor models (:mod:`drivers.mavlink.sensors`), converted to MAVLink's NED/FRD frames.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from pymavlink.dialects.v20 import common as M

from . import modes
from .frames import enu_to_ned, euler_enu_to_ned, flu_to_frd, quat_enu_to_ned
from .pilot import Autopilot
from .sensors import Battery, Home, magnetometer, pressure_hpa

#: PROTOCOL_VERSION (id 300) is not in every pymavlink build of the common dialect: answer it only if present.
PROTOCOL_VERSION_ID = 300
HAS_PROTOCOL_VERSION = hasattr(M, "MAVLink_protocol_version_message")
#: SYSTEM_TIME's clock (the emulated GPS time): 2024-01-01T00:00:00Z at the start of the run, in µs.
UNIX_EPOCH_US = 1_704_067_200_000_000
#: message name -> default rate (Hz), as PX4 streams them on a GCS link. 0 = off until requested.
DEFAULT_RATES: dict[str, float] = {
    "HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "EXTENDED_SYS_STATE": 2.0, "ATTITUDE": 50.0,
    "ATTITUDE_QUATERNION": 10.0, "LOCAL_POSITION_NED": 50.0, "GLOBAL_POSITION_INT": 10.0,
    "HIGHRES_IMU": 50.0, "HOME_POSITION": 0.5, "GPS_RAW_INT": 1.0, "SYSTEM_TIME": 1.0, "BATTERY_STATUS": 0.5,
    "MISSION_CURRENT": 1.0,
}
_GUIDED = frozenset({"offboard", "takeoff", "hold", "land", "rtl", "mission"})
_AUTO = frozenset({"takeoff", "hold", "land", "rtl", "mission"})
_SENSORS = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL | M.MAV_SYS_STATUS_SENSOR_3D_MAG |
            M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | M.MAV_SYS_STATUS_SENSOR_GPS |
            M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION |
            M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL |
            M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | M.MAV_SYS_STATUS_SENSOR_BATTERY)
_CAPABILITIES = (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE |
                 M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET |
                 M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED |
                 M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT |
                 M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE |
                 M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
_LINK_ERRORS = ("bad_crc", "bad_prefix", "bad_length", "truncated", "bad_signature")


def _i16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))


class Telemetry:
    """Streams at their rates (:attr:`rates`, Hz by message name) and on request, sent with ``send(msg, t)``.

    ``counts`` are the link's counters (SYS_STATUS reports their errors); ``missions`` the mission server.
    ``send_fields(cls, fields, t)``, if given, sends ``cls(*fields)`` without making it (an endpoint's
    :meth:`~drivers.mavlink.endpoint.MavEndpoint.send_fields`: the streams' messages are made for nobody).
    """

    def __init__(self, send: Callable[[Any, int], Any], counts: dict[str, int], pilot: Autopilot,
                 battery: Battery, home: Home, missions: Any, rates: dict[str, float], t0: int,
                 send_fields: Callable[[type, tuple, int], Any] | None = None):
        self.send, self.counts, self.pilot, self.battery, self.home, self.missions = \
            send, counts, pilot, battery, home, missions
        self.send_fields = send_fields if send_fields is not None else \
            (lambda cls, fields, t: send(cls(*fields), t))
        self.rates = rates
        self.t0 = t0
        self.due: dict[str, int] = {n: t0 for n in rates}
        self.next_stream = t0  # the earliest due time of a stream: telemetry looks at them only then
        self._order: list[tuple[str, int]] | None = None  # (name, period ns) of the streams on, in rates' order
        self.pending_once: list[str] = []
        self.builders: dict[str, Callable[[dict[str, float], int], None]] = {
            "HEARTBEAT": self._heartbeat, "ATTITUDE": self._attitude, "ATTITUDE_QUATERNION": self._quaternion,
            "LOCAL_POSITION_NED": self._local_position, "GLOBAL_POSITION_INT": self._global_position,
            "HIGHRES_IMU": self._highres_imu, "SYS_STATUS": self._sys_status, "BATTERY_STATUS": self._battery,
            "GPS_RAW_INT": self._gps, "SYSTEM_TIME": self._system_time, "MISSION_CURRENT": self._mission_current,
            "EXTENDED_SYS_STATE": self._extended_sys_state, "HOME_POSITION": self._home_position,
            str(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION): self._autopilot_version,
        }
        if HAS_PROTOCOL_VERSION:
            self.builders[str(PROTOCOL_VERSION_ID)] = self._protocol_version

    # -- when ----------------------------------------------------------------------------------------
    def tick(self, t: int) -> None:
        """Send what was requested once, then every stream that is due."""
        if self.pending_once:
            once, self.pending_once = self.pending_once, []
            for name in once:
                self.stream(name, t)
        if t < self.next_stream:
            return
        order = self._order
        if order is None:  # (the streams that are on, in the rates' order, their periods and builders: once a change)
            builders = self.builders
            order = self._order = [(name, int(round(1e9 / hz)), builders.get(name))
                                   for name, hz in self.rates.items() if hz > 0]
        due, soonest, s = self.due, 1 << 62, self.pilot.s
        for name, step, build in order:
            d = due[name]
            if t >= d:
                d = due[name] = d + step if d + step > t else t + step
                if build is not None:  # (stream's, without its call)
                    build(s, t)
            if d < soonest:
                soonest = d
        self.next_stream = soonest

    def set_interval(self, name: str, us: float, t: int) -> None:
        """SET_MESSAGE_INTERVAL: -1 off, 0 the default rate, else the interval in µs; the next one goes now."""
        self.rates[name] = DEFAULT_RATES[name] if us == 0 else (0.0 if us < 0 else 1e6 / max(us, 1.0))
        self.due[name] = self.next_stream = t
        self._order = None

    def request(self, mid: int) -> bool:
        """REQUEST_MESSAGE: send it once at the next tick, if it is a message this vehicle sends."""
        if mid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION or (mid == PROTOCOL_VERSION_ID and HAS_PROTOCOL_VERSION) or \
                self.msg_name(mid) is not None:
            self.pending_once.append(self.msg_name(mid) or str(mid))
            return True
        return False

    def msg_name(self, mid: int) -> str | None:
        """The stream of message id ``mid`` (None: no stream)."""
        for name in self.rates:
            if getattr(M, f"MAVLINK_MSG_ID_{name}", None) == mid:
                return name
        return None

    def stream(self, name: str, t: int) -> None:
        build = self.builders.get(name)
        if build is not None:
            build(self.pilot.s, t)

    # -- what ----------------------------------------------------------------------------------------
    def _heartbeat(self, s: dict[str, float], t: int) -> None:
        pilot = self.pilot
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        if pilot.mode in _GUIDED:
            base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
        if pilot.mode in _AUTO:
            base |= M.MAV_MODE_FLAG_AUTO_ENABLED
        if pilot.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        status = M.MAV_STATE_ACTIVE if pilot.armed else M.MAV_STATE_STANDBY
        if pilot.link_lost and pilot.armed:
            status = M.MAV_STATE_CRITICAL
        self.send_fields(M.MAVLink_heartbeat_message, (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, base,
                                                       modes.custom_mode(pilot.mode), status, 3), t)

    def _attitude(self, s: dict[str, float], t: int) -> None:
        r, pi, y = euler_enu_to_ned(s["roll"], s["pitch"], s["yaw"])
        pr, qr, rr = flu_to_frd(s["p"], s["q"], s["r"])
        self.send_fields(M.MAVLink_attitude_message, (t // 1_000_000, r, pi, y, pr, qr, rr), t)

    def _quaternion(self, s: dict[str, float], t: int) -> None:
        qn = quat_enu_to_ned((s["qw"], s["qx"], s["qy"], s["qz"]))
        pr, qr, rr = flu_to_frd(s["p"], s["q"], s["r"])
        self.send_fields(M.MAVLink_attitude_quaternion_message,
                         (t // 1_000_000, *qn, pr, qr, rr, [0.0, 0.0, 0.0, 0.0]), t)

    def _local_position(self, s: dict[str, float], t: int) -> None:
        x, y, z = enu_to_ned(s["x"], s["y"], s["z"])
        vx, vy, vz = enu_to_ned(s["vx"], s["vy"], s["vz"])
        self.send_fields(M.MAVLink_local_position_ned_message, (t // 1_000_000, x, y, z, vx, vy, vz), t)

    def _global_position(self, s: dict[str, float], t: int) -> None:
        lat, lon = self.home.latlon(s["x"], s["y"])
        vx, vy, vz = enu_to_ned(s["vx"], s["vy"], s["vz"])
        hdg = int(round(math.degrees(euler_enu_to_ned(0, 0, s["yaw"])[2]) * 100)) % 36000
        self.send_fields(M.MAVLink_global_position_int_message, (
            t // 1_000_000, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round((self.home.alt + s["z"]) * 1000)),
            int(round(s["z"] * 1000)), _i16(vx * 100), _i16(vy * 100), _i16(vz * 100), hdg), t)

    def _highres_imu(self, s: dict[str, float], t: int) -> None:
        ax, ay, az = flu_to_frd(s["ax"], s["ay"], s["az"])
        gx, gy, gz = flu_to_frd(s["gx"], s["gy"], s["gz"])
        mx, my, mz = magnetometer((s["qw"], s["qx"], s["qy"], s["qz"]))
        alt = self.home.alt + s["z"]
        self.send_fields(M.MAVLink_highres_imu_message, (t // 1000, ax, ay, az, gx, gy, gz, mx, my, mz,
                                                         pressure_hpa(alt), 0.0, alt, 25.0, 0x1FFF, 0), t)

    def _sys_status(self, s: dict[str, float], t: int) -> None:
        # PX4 reports its pre-arm checks as a sensor: healthy when the vehicle could arm. The emulated
        # sensors never fail, so it is healthy whenever the vehicle is armed or on the ground.
        present = _SENSORS | M.MAV_SYS_STATUS_PREARM_CHECK
        health = present if (self.pilot.armed or self.pilot.on_ground) else _SENSORS
        health |= M.MAV_SYS_STATUS_GEOFENCE  # no fence, never breached (MAVProxy says "fence breach" else)
        errors = sum(self.counts[k] for k in _LINK_ERRORS)
        b = self.battery
        self.send_fields(M.MAVLink_sys_status_message, (present, present, health, 150, int(b.voltage() * 1000),
                                                        int(b.current_a * 100), b.remaining(), 0, min(errors, 65535),
                                                        0, 0, 0, 0), t)

    def _battery(self, s: dict[str, float], t: int) -> None:
        b = self.battery
        cells = [int(b.voltage() / 4 * 1000)] * 4 + [65535] * 6
        self.send_fields(M.MAVLink_battery_status_message, (
            0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 2500, cells, int(b.current_a * 100),
            int(b.consumed_mah), -1, b.remaining(), 0, M.MAV_BATTERY_CHARGE_STATE_OK, [0, 0, 0, 0], 0, 0), t)

    def _gps(self, s: dict[str, float], t: int) -> None:
        lat, lon = self.home.latlon(s["x"], s["y"])
        ground = math.hypot(s["vx"], s["vy"])
        cog = int(round(math.degrees(math.atan2(s["vx"], s["vy"])) * 100)) % 36000 if ground > 0.1 else 65535
        alt_mm = int(round((self.home.alt + s["z"]) * 1000))
        self.send_fields(M.MAVLink_gps_raw_int_message, (
            t // 1000, M.GPS_FIX_TYPE_3D_FIX, int(round(lat * 1e7)), int(round(lon * 1e7)), alt_mm, 70, 100,
            int(round(ground * 100)), cog, 12, alt_mm + 47_000, 500, 800, 200, 0, 0), t)

    def _system_time(self, s: dict[str, float], t: int) -> None:
        self.send_fields(M.MAVLink_system_time_message, (UNIX_EPOCH_US + (t - self.t0) // 1000, t // 1_000_000), t)

    def _mission_current(self, s: dict[str, float], t: int) -> None:
        self.missions.send_current(t, self.pilot.mission_state, self.pilot.mode == "mission")

    def _extended_sys_state(self, s: dict[str, float], t: int) -> None:
        self.send_fields(M.MAVLink_extended_sys_state_message, (M.MAV_VTOL_STATE_UNDEFINED, self.pilot.landed_state), t)

    def _home_position(self, s: dict[str, float], t: int) -> None:
        h = self.home
        self.send_fields(M.MAVLink_home_position_message, (int(round(h.lat * 1e7)), int(round(h.lon * 1e7)),
                                                           int(round(h.alt * 1000)), 0.0, 0.0, 0.0,
                                                           [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, t // 1000), t)

    def _autopilot_version(self, s: dict[str, float], t: int) -> None:
        self.send_fields(M.MAVLink_autopilot_version_message, (
            _CAPABILITIES, (1 << 24) | (15 << 16) | (0 << 8) | 255, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
            0x1209, 0x5741, 0x48494C5833440001 & 0xFFFFFFFFFFFFFFFF, [0] * 18), t)

    def _protocol_version(self, s: dict[str, float], t: int) -> None:
        self.send_fields(M.MAVLink_protocol_version_message, (200, 100, 200, [0] * 8, [0] * 8), t)
