"""``mavlink.vehicle``: the driver node between the hil bus and any MAVLink autopilot (PX4, ArduPilot,
the emulated X3D).

It connects with a connection string (``udpin:``, ``udpout:``, ``tcp:``, ``tcpin:``, ``serial:DEV:BAUD``),
or to the emulated vehicle on loopback; speaks MAVLink 2 (signed when a key is configured: unsigned or
badly signed incoming messages are then rejected and counted); sends a GCS heartbeat at 1 Hz and watches
the vehicle's (``link_ok`` drops to 0 after ``link_timeout`` without one, and ``fail_on_link_loss`` makes
that a run-time fault); publishes telemetry as typed messages (NED/FRD, SI) plus Scalar convenience
ports; streams setpoints from its inputs; and sends commands (arm, disarm, takeoff, land, mode) when
their parameters change — from the scenario or the timeline's ``param:`` events — waiting for
COMMAND_ACK with retries. Every message in and out goes to a tlog in the run folder.
"""

from __future__ import annotations

import math
import operator
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from hil.bus.schemas import Log
from hil.node import Node, NodeError, Params
from hil.time.duration import Duration, to_ns

from . import codec, modes
from .endpoint import MavEndpoint, signing_key
from .frames import euler_to_quat
from .link import LinkError
from .schemas import (Attitude, AttitudeQuaternion, CommandAck, ExtendedSysState, GlobalPositionInt, Heartbeat,
                      HighresImu, LocalPositionNed, MavlinkStats, SysStatus)

M = mavlink
_RESULTS = {v.name: k for k, v in M.enums["MAV_RESULT"].items()}
_RESULT_NAMES = {k: v.name.replace("MAV_RESULT_", "") for k, v in M.enums["MAV_RESULT"].items()}
#: A queued "command" that is PARAM_SET MIS_TAKEOFF_ALT (answered by PARAM_VALUE), not a MAV_CMD.
_SET_TAKEOFF_ALT = -1


def _getter(cls: type, *names: str) -> Any:
    """The fields ``names`` of a message of ``cls`` from its values in wire order (:func:`codec.values`)."""
    at = codec.field_index(cls)
    return operator.itemgetter(*[at[n] for n in names])


#: The fields each handler reads, from the message's values (the endpoint unpacks these ids: no objects).
_HB = _getter(M.MAVLink_heartbeat_message, "type", "autopilot", "base_mode", "custom_mode", "system_status")
_LPOS = _getter(M.MAVLink_local_position_ned_message, "time_boot_ms", "x", "y", "z", "vx", "vy", "vz")
_ATT = _getter(M.MAVLink_attitude_message, "time_boot_ms", "roll", "pitch", "yaw", "rollspeed", "pitchspeed",
               "yawspeed")
_ATTQ = _getter(M.MAVLink_attitude_quaternion_message, "time_boot_ms", "q1", "q2", "q3", "q4", "rollspeed",
                "pitchspeed", "yawspeed")
_GPOS = _getter(M.MAVLink_global_position_int_message, "time_boot_ms", "lat", "lon", "alt", "relative_alt", "vx",
                "vy", "vz", "hdg")
_IMU = _getter(M.MAVLink_highres_imu_message, "time_usec", "xacc", "yacc", "zacc", "xgyro", "ygyro", "zgyro",
               "abs_pressure", "temperature")
_SYS = _getter(M.MAVLink_sys_status_message, "voltage_battery", "current_battery", "battery_remaining", "load",
               "drop_rate_comm", "errors_comm", "onboard_control_sensors_health")
_EXT = _getter(M.MAVLink_extended_sys_state_message, "landed_state", "vtol_state")
_ACK = _getter(M.MAVLink_command_ack_message, "command", "result", "target_system")
#: Telemetry whose float fields the driver publishes: a message with a non-finite one is skipped and counted.
_FLOAT_TELEMETRY = {
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _getter(M.MAVLink_local_position_ned_message, "x", "y", "z", "vx", "vy",
                                                 "vz"),
    M.MAVLINK_MSG_ID_ATTITUDE: _getter(M.MAVLink_attitude_message, "roll", "pitch", "yaw", "rollspeed",
                                       "pitchspeed", "yawspeed"),
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: _getter(M.MAVLink_attitude_quaternion_message, "q1", "q2", "q3", "q4",
                                                  "rollspeed", "pitchspeed", "yawspeed"),
    M.MAVLINK_MSG_ID_HIGHRES_IMU: _getter(M.MAVLink_highres_imu_message, "xacc", "yacc", "zacc", "xgyro", "ygyro",
                                          "zgyro", "abs_pressure", "temperature"),
}
_HEARTBEAT = M.MAVLINK_MSG_ID_HEARTBEAT
_POS_IN = ("x_sp", "y_sp", "z_sp")
_VEL_IN = ("vx_sp", "vy_sp", "vz_sp")
_ATT_IN = ("roll_sp", "pitch_sp", "p_sp", "q_sp", "r_sp", "thrust_sp")


class MavlinkVehicleParams(Params):
    #: The MAVLink device (``rig.devices``) this driver talks to.
    device: str = "x3d"
    #: Our identity: a ground station (255) / companion (MAV_COMP_ID_MISSIONPLANNER).
    system_id: int = 255
    component_id: int = 190
    #: The vehicle (0: the first one that sends a heartbeat).
    target_system: int = 0
    target_component: int = 1
    heartbeat_period: Duration = "1s"
    #: No vehicle heartbeat for this long (simulated time) and the link is lost.
    link_timeout: Duration = "3s"
    fail_on_link_loss: bool = False
    #: MAVLink 2 signing: 64 hex digits or a passphrase (SHA-256); default the device option ``signing_key``.
    signing_key: str | None = None
    #: With signing on, accept unsigned incoming messages anyway (default: reject them).
    accept_unsigned: bool = False
    #: Commands: changing one sends it (COMMAND_LONG) and waits for COMMAND_ACK.
    arm: bool | None = None
    mode: str | None = None
    takeoff: bool = False
    #: Metres above home for ``takeoff``.
    takeoff_altitude: float = 1.0
    land: bool = False
    command_timeout: Duration = "300ms"
    command_retries: int = 3
    #: A command that is denied or never acknowledged fails the run (else it is logged and published on ``ack``).
    fail_on_command_error: bool = False
    #: Period of setpoint messages while setpoint inputs carry data (PX4 wants > 2 Hz in offboard).
    setpoint_period: Duration = "20ms"
    #: Telemetry rates to request (MAV_CMD_SET_MESSAGE_INTERVAL) by message name, in Hz.
    stream_rates: dict[str, float] = {}
    #: Baud rate of a serial connection that does not name one.
    baud: int = 57600
    tlog: bool = True


def _arm(on: bool) -> tuple[str, int, list[float]]:
    """The queued command that arms (or disarms) the vehicle."""
    return ("arm" if on else "disarm", M.MAV_CMD_COMPONENT_ARM_DISARM, [1.0 if on else 0.0] + [0.0] * 6)


def _takeoff() -> list[tuple[str, int, list[float]]]:
    """The queued commands of a take-off. PX4 climbs at least to MIS_TAKEOFF_ALT whatever param7 says: set it
    first, as MAVSDK's set_takeoff_altitude does (only when the vehicle is a PX4 one, see ``_commands``); param7 is
    AMSL (PX4), the NaN filled in at send time once the home altitude is known."""
    return [("takeoff altitude", _SET_TAKEOFF_ALT, [0.0] * 7),
            ("takeoff", M.MAV_CMD_NAV_TAKEOFF, [0.0, 0, 0, math.nan, math.nan, math.nan, math.nan])]


class MavlinkVehicle(Node):
    """The driver between the hil bus and a MAVLink autopilot (PX4, ArduPilot, the emulated X3D)."""

    Params = MavlinkVehicleParams
    period = "10ms"
    device_kind = "mavlink"

    def setup(self) -> None:
        p = self.params
        self.virtual = self.ctx.clock == "virtual"
        self.link = self.device(p.device, "mavlink", role="driver", baud=p.baud)
        # setpoints in (NED / FRD, SI)
        self.sp = {n: self.input(n, unit="m") for n in _POS_IN}
        self.sp.update({n: self.input(n, unit="m/s") for n in _VEL_IN})
        self.sp["yaw_sp"] = self.input("yaw_sp", unit="rad")
        self.sp["yaw_rate_sp"] = self.input("yaw_rate_sp", unit="rad/s")
        for n in ("roll_sp", "pitch_sp"):
            self.sp[n] = self.input(n, unit="rad")
        for n in ("p_sp", "q_sp", "r_sp"):
            self.sp[n] = self.input(n, unit="rad/s")
        self.sp["thrust_sp"] = self.input("thrust_sp", unit="1")
        self._att_ports = [self.sp[n] for n in _ATT_IN]
        self._pos_ports = [self.sp[n] for n in _POS_IN + _VEL_IN]
        # telemetry out
        self.o_hb = self.output("heartbeat", Heartbeat)
        self.o_att = self.output("attitude", Attitude)
        self.o_attq = self.output("attitude_quaternion", AttitudeQuaternion)
        self.o_lpos = self.output("local_position_ned", LocalPositionNed)
        self.o_gpos = self.output("global_position", GlobalPositionInt)
        self.o_imu = self.output("imu", HighresImu)
        self.o_sys = self.output("sys_status", SysStatus)
        self.o_ext = self.output("extended_sys_state", ExtendedSysState)
        self.o_ack = self.output("ack", CommandAck)
        self.o_stats = self.output("stats", MavlinkStats)
        self.scalars = {n: self.output(n, unit=u) for n, u in (
            ("x", "m"), ("y", "m"), ("z", "m"), ("vx", "m/s"), ("vy", "m/s"), ("vz", "m/s"),
            ("roll", "rad"), ("pitch", "rad"), ("yaw", "rad"), ("altitude", "m"),
            ("ax", "m/s^2"), ("ay", "m/s^2"), ("az", "m/s^2"))}
        self.o_link = self.output("link_ok")
        self.output("log", Log)  # declared up front so every layout records it
        self.o_armed = self.output("armed")

    def _durations(self) -> None:
        p = self.params
        self.link_timeout_ns = to_ns(p.link_timeout)
        self.hb_ns = to_ns(p.heartbeat_period)
        self.sp_ns = to_ns(p.setpoint_period)
        self.cmd_timeout_ns = to_ns(p.command_timeout)

    def start(self, t_ns: int) -> None:
        self._durations()
        self.t0 = t_ns
        self.target_sys = self.params.target_system
        self.last_hb_rx: int | None = None
        self.link_ok = True
        self.next_hb = t_ns
        self.next_sp = t_ns
        self.next_stats = t_ns
        self.next_link = t_ns
        self.queue: list[tuple[str, int, list[float]]] = []
        self.inflight: dict[str, Any] | None = None
        self.vehicle_armed = False
        self.vehicle_autopilot: int | None = None
        self.home_amsl: float | None = None
        self._handlers = self._handler_table()
        self._objects = {M.MAVLINK_MSG_ID_PARAM_VALUE: self._param_value, M.MAVLINK_MSG_ID_STATUSTEXT: self._statustext}
        p = self.params
        if p.arm is not None:
            self.queue.append(_arm(p.arm))
        if p.mode is not None:
            self._cmd_mode(p.mode)
        if p.takeoff:
            self.queue += _takeoff()
        if p.land:
            self.queue.append(("land", M.MAV_CMD_NAV_LAND, [0.0] * 7))
        for name, hz in p.stream_rates.items():
            mid = getattr(M, f"MAVLINK_MSG_ID_{name.upper()}", None)
            if mid is None:
                raise NodeError(f"{self.name}: stream_rates: unknown MAVLink message {name!r}")
            self.queue.append((f"interval {name}", M.MAV_CMD_SET_MESSAGE_INTERVAL,
                               [float(mid), 1e6 / hz if hz > 0 else -1.0, 0, 0, 0, 0, 0]))

    # -- commands from parameters ------------------------------------------------------------------
    def set_param(self, name: str, value: Any) -> None:
        old = getattr(self.params, name, None)
        super().set_param(name, value)
        new = getattr(self.params, name)
        self._durations()
        if name == "arm" and new is not None and new != old:
            self.queue.append(_arm(new))
        elif name == "mode" and new is not None and new != old:
            self._cmd_mode(new)
        elif name == "takeoff" and new and not old:
            self.queue += _takeoff()
        elif name == "land" and new and not old:
            self.queue.append(("land", M.MAV_CMD_NAV_LAND, [0.0, 0, 0, math.nan, math.nan, math.nan, math.nan]))

    def _cmd_mode(self, name: str) -> None:
        try:
            main, sub = modes.resolve(name)
        except ValueError as exc:
            raise NodeError(f"{self.name}: {exc}") from None
        self.queue.append((f"mode {name}", M.MAV_CMD_DO_SET_MODE,
                           [float(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub), 0, 0, 0, 0]))

    # -- the step ------------------------------------------------------------------------------------
    def step(self, t_ns: int) -> None:
        p = self.params
        if not self.virtual:
            try:
                self.ep.poll()
            except LinkError as exc:
                raise NodeError(f"{self.name}: MAVLink link failed: {exc}") from None
        for m in self.ep.take(t_ns):
            try:
                self._handle(m, t_ns)
            except (AttributeError, TypeError, ValueError, KeyError, IndexError, OverflowError):
                self.ep.counts["unhandled"] += 1  # an autopilot's odd message is counted, never fatal
        # link supervision
        since = self.last_hb_rx if self.last_hb_rx is not None else self.t0
        ok = t_ns - since <= self.link_timeout_ns
        if ok != self.link_ok:
            self.link_ok = ok
            self.log(f"link to {p.device!r} {'regained' if ok else 'lost'}", "info" if ok else "error")
            if not ok and p.fail_on_link_loss:
                raise NodeError(f"{self.name}: MAVLink link to {p.device!r} lost: no heartbeat for "
                                f"{to_ns(p.link_timeout) / 1e9:g} s")
            self.next_link = t_ns
        if t_ns >= self.next_link:
            self.next_link = t_ns + 100_000_000
            self.o_link.publish_value(1.0 if self.link_ok else 0.0)
        if t_ns >= self.next_hb:
            self.next_hb = t_ns + self.hb_ns
            self._send_fields(M.MAVLink_heartbeat_message, (M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0,
                                                            M.MAV_STATE_ACTIVE, 3), t_ns)
        self._commands(t_ns)
        if t_ns >= self.next_sp and self.target_sys:
            if self._setpoints(t_ns):
                self.next_sp = t_ns + self.sp_ns
        if t_ns >= self.next_stats:
            self.next_stats = t_ns + 1_000_000_000
            self.o_stats.publish(self.ep.stats())

    def _send(self, msg: Any, t_ns: int) -> None:
        try:
            self.ep.send(msg, t_ns)
        except LinkError as exc:
            raise NodeError(f"{self.name}: MAVLink write failed: {exc}") from None

    def _send_fields(self, cls: type, fields: tuple, t_ns: int) -> None:
        """``_send(cls(*fields), t_ns)``, without the message object (the endpoint frames the fields)."""
        try:
            self.ep.send_fields(cls, fields, t_ns)
        except LinkError as exc:
            raise NodeError(f"{self.name}: MAVLink write failed: {exc}") from None

    # -- telemetry in --------------------------------------------------------------------------------
    def _handle(self, m: Any, t: int) -> None:
        """One message the endpoint took: ``(id, system id, values)`` for the ids of :meth:`_handler_table`
        (:attr:`MavEndpoint.unpacked`), else pymavlink's object (then a handled id's values are read from it)."""
        if type(m) is tuple:
            mid, src, v = m
        else:
            mid, src = m.get_msgId(), m.get_srcSystem()
            if mid not in self._handlers:
                handler = self._objects.get(mid)
                if handler is not None and (not self.target_sys or src == self.target_sys):
                    handler(m, t)
                return
            v = codec.values(m)
        if mid == _HEARTBEAT:
            self._heartbeat(src, v, t)
            return
        if self.target_sys and src != self.target_sys:
            return
        finite = _FLOAT_TELEMETRY.get(mid)
        if finite is not None and not all(map(math.isfinite, finite(v))):
            # PX4 sends NaN for a value it does not have; a NaN sample would fault the nodes it feeds
            self.ep.counts["rejected"] += 1
            return
        self._handlers[mid](v, t)

    def _handler_table(self) -> dict[int, Any]:
        """Message id -> what publishes it (or answers a command in flight), from the message's values."""
        return {
            M.MAVLINK_MSG_ID_HEARTBEAT: None,  # (_handle's own first case)
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self._local_position,
            M.MAVLINK_MSG_ID_ATTITUDE: self._attitude,
            M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self._attitude_quaternion,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._global_position,
            M.MAVLINK_MSG_ID_HIGHRES_IMU: self._imu,
            M.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._extended_sys_state,
            M.MAVLINK_MSG_ID_COMMAND_ACK: self._command_ack,
        }

    def _heartbeat(self, src: int, v: tuple, t: int) -> None:
        kind, autopilot, base_mode, custom_mode, system_status = _HB(v)
        if kind == M.MAV_TYPE_GCS or autopilot == M.MAV_AUTOPILOT_INVALID:
            return
        if not self.target_sys:
            self.target_sys = src
            self.log(f"vehicle {src} found")
        if src != self.target_sys:
            return
        self.last_hb_rx = t
        armed = bool(base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        self.vehicle_armed = armed
        self.vehicle_autopilot = autopilot
        self.o_hb.publish(Heartbeat(system_id=src, type=kind, autopilot=autopilot, base_mode=base_mode,
                                    custom_mode=custom_mode, system_status=system_status, armed=armed,
                                    mode=modes.name_of(custom_mode)))
        self.o_armed.publish_value(1.0 if armed else 0.0)

    def _local_position(self, v: tuple, t: int) -> None:
        time_boot_ms, x, y, z, vx, vy, vz = _LPOS(v)
        self.o_lpos.publish(LocalPositionNed(time_boot_s=time_boot_ms / 1e3, x_ned=x, y_ned=y, z_ned=z,
                                             vx_ned=vx, vy_ned=vy, vz_ned=vz))
        sc = self.scalars
        sc["x"].publish_value(x)
        sc["y"].publish_value(y)
        sc["z"].publish_value(z)
        sc["vx"].publish_value(vx)
        sc["vy"].publish_value(vy)
        sc["vz"].publish_value(vz)
        sc["altitude"].publish_value(-z)

    def _attitude(self, v: tuple, t: int) -> None:
        time_boot_ms, roll, pitch, yaw, rollspeed, pitchspeed, yawspeed = _ATT(v)
        self.o_att.publish(Attitude(time_boot_s=time_boot_ms / 1e3, roll_ned=roll, pitch_ned=pitch, yaw_ned=yaw,
                                    rollspeed_frd=rollspeed, pitchspeed_frd=pitchspeed, yawspeed_frd=yawspeed))
        sc = self.scalars
        sc["roll"].publish_value(roll)
        sc["pitch"].publish_value(pitch)
        sc["yaw"].publish_value(yaw)

    def _attitude_quaternion(self, v: tuple, t: int) -> None:
        time_boot_ms, q1, q2, q3, q4, rollspeed, pitchspeed, yawspeed = _ATTQ(v)
        self.o_attq.publish(AttitudeQuaternion(time_boot_s=time_boot_ms / 1e3, qw_ned=q1, qx_ned=q2, qy_ned=q3,
                                               qz_ned=q4, rollspeed_frd=rollspeed, pitchspeed_frd=pitchspeed,
                                               yawspeed_frd=yawspeed))

    def _global_position(self, v: tuple, t: int) -> None:
        time_boot_ms, lat, lon, alt, relative_alt, vx, vy, vz, hdg = _GPOS(v)
        self.home_amsl = (alt - relative_alt) / 1e3
        heading = math.radians(hdg / 100) if hdg != 65535 else math.nan
        self.o_gpos.publish(GlobalPositionInt(time_boot_s=time_boot_ms / 1e3, lat_deg=lat / 1e7, lon_deg=lon / 1e7,
                                              alt_amsl_m=alt / 1e3, relative_alt_m=relative_alt / 1e3,
                                              vx_ned=vx / 100, vy_ned=vy / 100, vz_ned=vz / 100, heading_ned=heading))

    def _imu(self, v: tuple, t: int) -> None:
        time_usec, xacc, yacc, zacc, xgyro, ygyro, zgyro, abs_pressure, temperature = _IMU(v)
        self.o_imu.publish(HighresImu(time_s=time_usec / 1e6, xacc_frd=xacc, yacc_frd=yacc, zacc_frd=zacc,
                                      xgyro_frd=xgyro, ygyro_frd=ygyro, zgyro_frd=zgyro,
                                      abs_pressure_hpa=abs_pressure, temperature_c=temperature))
        sc = self.scalars  # the accelerometer (body FRD) as Scalars, for estimators
        sc["ax"].publish_value(xacc)
        sc["ay"].publish_value(yacc)
        sc["az"].publish_value(zacc)

    def _sys_status(self, v: tuple, t: int) -> None:
        voltage, current, remaining, load, drop_rate, errors, health = _SYS(v)
        self.o_sys.publish(SysStatus(voltage_v=voltage / 1e3, current_a=current / 100,
                                     battery_remaining=remaining / 100, load=load / 1000,
                                     drop_rate_comm=drop_rate / 10000, errors_comm=errors, sensors_health=health))

    def _extended_sys_state(self, v: tuple, t: int) -> None:
        landed_state, vtol_state = _EXT(v)
        self.o_ext.publish(ExtendedSysState(landed_state=landed_state, vtol_state=vtol_state))

    def _command_ack(self, v: tuple, t: int) -> None:
        command, result, target_system = _ACK(v)
        f = self.inflight
        if f is not None and command == f["command"] and target_system in (0, self.params.system_id):
            if result == M.MAV_RESULT_IN_PROGRESS:
                f["sent_t"] = t  # keep waiting
                return
            self._finish(result, t)

    def _param_value(self, m: Any, t: int) -> None:
        f = self.inflight
        pid = m.param_id if isinstance(m.param_id, str) else m.param_id.decode(errors="replace")
        if f is not None and f["command"] == _SET_TAKEOFF_ALT and pid.rstrip("\x00") == "MIS_TAKEOFF_ALT":
            ok = abs(m.param_value - self.params.takeoff_altitude) < 1e-3
            self._finish(M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_DENIED, t)

    def _statustext(self, m: Any, t: int) -> None:
        text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
        self.log(f"vehicle: {text.rstrip(chr(0))}", "warning" if m.severity <= M.MAV_SEVERITY_WARNING else "info")

    # -- commands ------------------------------------------------------------------------------------
    def _commands(self, t: int) -> None:
        p = self.params
        f = self.inflight
        if f is not None:
            if t - f["sent_t"] < self.cmd_timeout_ns:
                return
            if f["attempts"] > p.command_retries:
                self._finish(-1, t)
            else:
                self._send_command(t)
            return
        if self.queue and self.target_sys and self.last_hb_rx is not None:
            name, cmd, prm = self.queue.pop(0)
            if cmd == _SET_TAKEOFF_ALT and self.vehicle_autopilot != M.MAV_AUTOPILOT_PX4:
                return
            if cmd == M.MAV_CMD_NAV_TAKEOFF:
                prm = list(prm)
                prm[6] = (self.home_amsl + p.takeoff_altitude) if self.home_amsl is not None else math.nan
            self.inflight = {"name": name, "command": cmd, "params": prm, "attempts": 0, "sent_t": t}
            self._send_command(t)

    def _send_command(self, t: int) -> None:
        f = self.inflight
        assert f is not None
        if f["command"] == _SET_TAKEOFF_ALT:
            self._send(M.MAVLink_param_set_message(self.target_sys, self.params.target_component, b"MIS_TAKEOFF_ALT",
                                                   self.params.takeoff_altitude, M.MAV_PARAM_TYPE_REAL32), t)
        else:
            self._send(M.MAVLink_command_long_message(self.target_sys, self.params.target_component, f["command"],
                                                      f["attempts"], *f["params"]), t)
        f["attempts"] += 1
        f["sent_t"] = t

    def _finish(self, result: int, t: int) -> None:
        f = self.inflight
        assert f is not None
        self.inflight = None
        rname = "TIMEOUT" if result < 0 else _RESULT_NAMES.get(result, str(result))
        self.o_ack.publish(CommandAck(command=f["command"], name=f["name"], result=result, result_name=rname,
                                      attempts=f["attempts"]))
        if result != M.MAV_RESULT_ACCEPTED:
            msg = f"command {f['name']} failed: {rname} after {f['attempts']} attempt(s)"
            self.log(msg, "error")
            if self.params.fail_on_command_error:
                raise NodeError(f"{self.name}: {msg}")
        else:
            self.log(f"command {f['name']}: accepted")

    # -- setpoints out ---------------------------------------------------------------------------------
    def _setpoints(self, t: int) -> bool:
        """SET_ATTITUDE_TARGET and/or SET_POSITION_TARGET_LOCAL_NED from the setpoint inputs with data."""
        sent = False
        if _given(self._att_ports):
            self._send_fields(M.MAVLink_set_attitude_target_message, self._attitude_target(t), t)
            sent = True
        if _given(self._pos_ports):
            self._send_fields(M.MAVLink_set_position_target_local_ned_message, self._position_target(t), t)
            sent = True
        return sent

    def _attitude_target(self, t: int) -> tuple:
        """SET_ATTITUDE_TARGET's fields."""
        sp = self.sp
        mask = 0
        rates = [sp[n].msg.value if sp[n].msg is not None else 0.0 for n in ("p_sp", "q_sp", "r_sp")]
        if all(sp[n].msg is None for n in ("p_sp", "q_sp", "r_sp")):
            mask |= 0b111
        if sp["roll_sp"].msg is not None or sp["pitch_sp"].msg is not None:
            yaw = sp["yaw_sp"].msg.value if sp["yaw_sp"].msg is not None else 0.0
            q = list(euler_to_quat(sp["roll_sp"].get(_Zero).value, sp["pitch_sp"].get(_Zero).value, yaw))
        else:
            mask |= 1 << 7
            q = [1.0, 0.0, 0.0, 0.0]
        thrust = sp["thrust_sp"].msg.value if sp["thrust_sp"].msg is not None else 0.0
        if sp["thrust_sp"].msg is None:
            mask |= 1 << 6
        return (t // 1_000_000, self.target_sys, self.params.target_component, mask, q, *rates, thrust)

    def _position_target(self, t: int) -> tuple:
        """SET_POSITION_TARGET_LOCAL_NED's fields."""
        sp = self.sp
        given = [port.msg for port in self._pos_ports]
        mask = 0b111 << 6  # no acceleration
        for i in range(6):
            if given[i] is None:
                mask |= 1 << i
        yaw = yaw_rate = 0.0
        if sp["yaw_sp"].msg is not None:
            yaw = sp["yaw_sp"].msg.value
        else:
            mask |= 1 << 10
        if sp["yaw_rate_sp"].msg is not None:
            yaw_rate = sp["yaw_rate_sp"].msg.value
        else:
            mask |= 1 << 11
        val = [v.value if v is not None else 0.0 for v in given]
        return (t // 1_000_000, self.target_sys, self.params.target_component, M.MAV_FRAME_LOCAL_NED, mask,
                *val, 0.0, 0.0, 0.0, yaw, yaw_rate)

    def open(self) -> None:
        """The link is open: put the endpoint (codec, signing, tlog, statistics) on it."""
        p = self.params
        options = dict(self.link.options)
        key = signing_key(p.signing_key or options.pop("signing_key", None))
        tlog = self.ctx.output_path("mavlink", f"{self.name}.tlog") if p.tlog else None
        self.ep = MavEndpoint(self.link.transport, device=p.device, system_id=p.system_id,
                              component_id=p.component_id, key=key, accept_unsigned=p.accept_unsigned or key is None,
                              virtual=self.virtual, tlog_path=tlog, exchange=self.link)
        self.ep.unpacked = frozenset(self._handler_table())  # (telemetry read by its values: no objects made)


def _given(ports: list) -> bool:
    """Whether any of the input ports has data."""
    for port in ports:
        if port.msg is not None:
            return True
    return False


class _ZeroT:
    value = 0.0


_Zero = _ZeroT()
