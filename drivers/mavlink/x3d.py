"""``mavlink.x3d``: the X3D quadrotor FMU behind a MAVLink endpoint that behaves like a PX4 autopilot.

It speaks MAVLink 2 over UDP on 127.0.0.1 (ports from :func:`drivers.mavlink.device.emulated_ports`; in memory
when its driver runs in the same process in virtual time, see :mod:`drivers.mavlink.device`; on a serial line
or a TCP port of its own when the device says ``serve:``, in real time):
HEARTBEAT as MAV_TYPE_QUADROTOR / MAV_AUTOPILOT_PX4 with PX4 custom modes, AUTOPILOT_VERSION, the
parameter protocol over a small real parameter set with PX4's types and bytewise encoding
(:mod:`drivers.mavlink.params`, :data:`drivers.mavlink.autopilot.DEFAULT_PARAMS`), COMMAND_LONG/COMMAND_INT
with COMMAND_ACK (arm, disarm, kill, takeoff, land, RTL, reposition, set mode incl. offboard and mission,
SET_MESSAGE_INTERVAL, REQUEST_MESSAGE), the mission protocol (:mod:`drivers.mavlink.mission`) flown in
MISSION mode, offboard flight from SET_POSITION_TARGET_LOCAL_NED (local, offset and body frames: position,
velocity, acceleration), SET_POSITION_TARGET_GLOBAL_INT and SET_ATTITUDE_TARGET (attitude or body rates with
thrust), position hold without setpoints, the data-link failsafe (NAV_DLL_ACT) and telemetry streams at
configurable rates. Every field from the wire is checked (:mod:`drivers.mavlink.wire`): what cannot be acted
on is ignored or refused with its MAV_RESULT and counted in ``stats.rejected``, never fatal. Ground truth goes
on the hil bus in ENU (``x_enu`` ... ``yaw_enu``).

The FMU state at step ``t`` is the result of stepping from the previous step with the commands computed
there; so the node needs no period of its own and works at any rate.
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from hil.bus.schemas import Log
from hil.devices import counters_path, write_counters
from hil.node import Node, NodeError, Params
from hil.time.duration import Duration, to_ns

from . import mission as mis
from . import modes
from .autopilot import DEFAULT_PARAMS, PARAM_CHOICES, PARAM_RANGES, PARAM_TYPES, FlightControl
from .endpoint import MavEndpoint, signing_key
from .frames import enu_to_ned, euler_enu_to_ned, flu_to_frd, quat_enu_to_ned, quat_ned_to_enu, wrap_pi
from .link import LinkError, UdpTransport, is_loopback, open_link
from .params import ParamError, ParamStore
from .schemas import MavlinkStats
from .wire import MAX_ACCEL, MAX_ALT, MAX_DISTANCE, MAX_SPEED, Rejected, check_enums, finite, optional, within

M = mavlink
#: PROTOCOL_VERSION (id 300) is not in every pymavlink build of the common dialect: answer it only if present.
PROTOCOL_VERSION_ID = 300
_HAS_PROTOCOL_VERSION = hasattr(M, "MAVLink_protocol_version_message")
EARTH_RADIUS = 6_378_137.0
MAG_NED = (0.21, 0.015, 0.43)  # gauss, roughly central Europe
#: SYSTEM_TIME's clock (the emulated GPS time): 2024-01-01T00:00:00Z at the start of the run, in µs.
UNIX_EPOCH_US = 1_704_067_200_000_000
BATTERY_MAH = 5000.0  # 4S pack of the emulated vehicle
BATTERY_START = 0.9

#: message name -> default rate (Hz), as PX4 streams them on a GCS link. 0 = off until requested.
DEFAULT_RATES: dict[str, float] = {
    "HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "EXTENDED_SYS_STATE": 2.0, "ATTITUDE": 50.0,
    "ATTITUDE_QUATERNION": 10.0, "LOCAL_POSITION_NED": 50.0, "GLOBAL_POSITION_INT": 10.0,
    "HIGHRES_IMU": 50.0, "HOME_POSITION": 0.5, "GPS_RAW_INT": 1.0, "SYSTEM_TIME": 1.0, "BATTERY_STATUS": 0.5,
    "MISSION_CURRENT": 1.0,
}
_STATE_VARS = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "qw", "qx", "qy", "qz",
               "p", "q", "r", "ax", "ay", "az", "gx", "gy", "gz", "thrust")
_TRUTH = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw")
_FORCE = 21196.0  # PX4's magic "force" value for arm/disarm
#: SET_POSITION_TARGET_LOCAL_NED frames: frame -> (positions are offsets from the vehicle, rotated by its heading)
LOCAL_FRAMES = {M.MAV_FRAME_LOCAL_NED: (False, False), M.MAV_FRAME_LOCAL_OFFSET_NED: (True, False),
                M.MAV_FRAME_BODY_NED: (True, True), M.MAV_FRAME_BODY_OFFSET_NED: (True, True),
                M.MAV_FRAME_BODY_FRD: (True, True)}
#: NAV_DLL_ACT -> what the data-link failsafe does
DLL_ACTIONS = {0: None, 1: "hold", 2: "rtl", 3: "land", 5: "terminate", 6: "terminate"}
#: Modes a disarm does not stay in: it returns to the last mode selected before them (PX4's UserModeIntention:
#: modes that prevent arming -- return, land -- and, since PX4 PR 25735, takeoff, so that the next arm after a
#: kill or a landing during a takeoff does not take off at once).
NOT_AFTER_DISARM = frozenset({"takeoff", "land", "rtl"})
#: Return mode: the climb to RTL_RETURN_ALT counts as done this close below it (PX4's NAV_MC_ALT_RAD default).
RTL_ALT_RADIUS = 0.8


#: The mission protocol's messages (handled by :class:`drivers.mavlink.mission.MissionServer`).
ACCEPTED_MISSION = (M.MAVLINK_MSG_ID_MISSION_COUNT, M.MAVLINK_MSG_ID_MISSION_ITEM_INT, M.MAVLINK_MSG_ID_MISSION_ITEM,
                    M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST, M.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
                    M.MAVLINK_MSG_ID_MISSION_REQUEST, M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL,
                    M.MAVLINK_MSG_ID_MISSION_SET_CURRENT, M.MAVLINK_MSG_ID_MISSION_ACK)


def _frame_name(frame: int) -> str:
    e = M.enums["MAV_FRAME"].get(frame)
    return e.name.replace("MAV_FRAME_", "") if e is not None else str(frame)


class EmulatedX3DParams(Params):
    #: The MAVLink device this vehicle stands in for (``rig.devices``).
    device: str = "x3d"
    #: The FMU (default: the built ``x3d`` FMU of this repository).
    fmu: str | None = None
    #: FMU start values (physical and IMU parameters: ``mass``, ``tau_rate``, ``gyro_noise_std``, ``z0``...).
    fmu_params: dict[str, float] = {}
    system_id: int = 1
    component_id: int = 1
    home_lat: float = 47.397742  # PX4 SITL's default home
    home_lon: float = 8.545594
    home_alt: float = 488.0
    #: Telemetry rates in Hz by message name (HEARTBEAT, ATTITUDE, ...), over the defaults.
    rates: dict[str, float] = {}
    #: Autopilot parameter overrides (PX4 names, see DEFAULT_PARAMS).
    autopilot: dict[str, float] = {}
    #: MAVLink 2 signing key (64 hex digits or a passphrase); default: the device option ``signing_key``.
    signing_key: str | None = None
    #: Real time only: extra links that get every message and may command the vehicle, e.g.
    #: ``udpout:127.0.0.1:14550`` for QGroundControl and ``udpout:127.0.0.1:14540`` for MAVSDK.
    mirrors: list[str] = []
    #: The local address ``udpout:`` mirrors send from (and hear answers on). Loopback by default; a mirror to
    #: another host needs an interface address here (or ``0.0.0.0``, every interface).
    mirror_bind: str = "127.0.0.1"
    #: Write the vehicle's own tlog (``<out>/mavlink/<node>.tlog``: every message in and out, mirrors too).
    tlog: bool = False
    #: Initial flight mode.
    mode: str = "hold"
    #: Period of the ground-truth outputs (0: every step).
    truth_period: Duration = "20ms"


class EmulatedX3D(Node):
    """The X3D quadrotor FMU behind a MAVLink endpoint that behaves like a PX4 autopilot."""

    Params = EmulatedX3DParams
    period = "5ms"

    # -- setup -------------------------------------------------------------------------------------
    @classmethod
    def devices_for(cls, params) -> dict[str, str]:
        return {params.device: "mavlink"}

    def setup(self) -> None:
        p = self.params
        self.virtual = self.ctx.clock == "virtual"
        self.link = self.device(p.device, "mavlink", role="vehicle")
        self.truth = {n: self.output(f"{n}_enu", unit=u) for n, u in zip(
            _TRUTH, ("m", "m", "m", "m/s", "m/s", "m/s", "rad", "rad", "rad"))}
        self.armed_out = self.output("armed")
        self.output("log", Log)  # declared up front so every layout records it
        self.stats_out = self.output("stats", MavlinkStats)
        from hil.drivers.fmu.model import load_model_description, read_variables

        path = p.fmu
        if path is None:
            from hil.drivers.fmu.build import fmu_path

            path = str(fmu_path("x3d"))
        else:
            path = self.ctx.path(path)
        self.fmu_file = path
        self.fmu = None  # instantiated in open()
        self.fmu_variables = read_variables(load_model_description(path))
        start = self.fmu_start = {"profile": 0, **p.fmu_params}
        self.fmu_params = {n: start.get(n, self._fmu_default(n)) for n in ("mass", "g", "thrust_max")}
        self.ap = ParamStore(DEFAULT_PARAMS, PARAM_TYPES, PARAM_CHOICES, PARAM_RANGES)
        self.ap.set("MPC_THR_HOVER", self.fmu_params["mass"] * self.fmu_params["g"] / self.fmu_params["thrust_max"])
        for k, v in p.autopilot.items():
            if k not in self.ap:
                raise NodeError(f"{self.name}: unknown autopilot parameter {k!r}; known: {', '.join(self.ap.names)}")
            try:
                self.ap.set(k, v)
            except ParamError as exc:
                raise NodeError(f"{self.name}: autopilot.{k}: {exc}") from None
        self.rates = dict(DEFAULT_RATES)
        for k, v in p.rates.items():
            if k not in self.rates:
                raise NodeError(f"{self.name}: no telemetry stream {k!r}; known: {', '.join(self.rates)}")
            self.rates[k] = float(v)

    def open(self) -> None:
        """The link is open: the endpoint on it, real-time mirrors (a GCS port), the plant FMU."""
        from hil.drivers.fmu.model import FmuModel

        p = self.params
        key = signing_key(p.signing_key or self.link.options.get("signing_key"))
        extra = []
        try:
            for c in (p.mirrors if not self.virtual else []):
                extra.append(self._open_mirror(c))
        except (LinkError, NodeError) as exc:
            for link in extra:
                link.close()
            raise NodeError(f"{self.name}: {exc}") from None
        tlog = self.ctx.output_path("mavlink", f"{self.name}.tlog") if p.tlog else None
        self.ep = MavEndpoint(self.link.transport, device=p.device, system_id=p.system_id,
                              component_id=p.component_id, key=key, accept_unsigned=key is None,
                              virtual=self.virtual, extra=extra, exchange=self.link, tlog_path=tlog)
        self.fmu = FmuModel(self.fmu_file, instance_name=self.name, start_values=self.fmu_start)

    def _open_mirror(self, connection: str):
        """A mirror link, sending from ``mirror_bind`` (loopback unless the rig says otherwise)."""
        bind = self.params.mirror_bind
        link = open_link(connection, options={"source_address": bind})
        if isinstance(link, UdpTransport) and link.peer is not None and is_loopback(bind) and \
                not is_loopback(link.peer[0]):
            link.close()
            raise NodeError(f"mirror {connection!r} leaves this machine but mirrors bind 127.0.0.1; set "
                            "mirror_bind to the interface address to send from (or 0.0.0.0)")
        return link

    def _fmu_default(self, name: str) -> float:
        v = self.fmu_variables.get(name)
        return float(getattr(v, "start", None) or {"mass": 0.54, "g": 9.807, "thrust_max": 10.59}[name])

    def start(self, t_ns: int) -> None:
        self.fmu.initialize(t_ns / 1e9)
        self.state_block = self.fmu.block(_STATE_VARS)
        self.input_block = self.fmu.block(("thrust_cmd", "p_cmd", "q_cmd", "r_cmd"))
        self.ground_block = self.fmu.block(("on_ground",))
        self.cmd = (0.0, 0.0, 0.0, 0.0)
        self.last_t: int | None = None
        self.t0 = t_ns
        self.fc = FlightControl(self.ap.values, self.fmu_params["thrust_max"])  # the live values, read every step
        self.armed = False
        self.mode = modes.ALIASES.get(self.params.mode, self.params.mode)
        modes.resolve(self.mode)
        self.mode_after_disarm = self.mode if self.mode not in NOT_AFTER_DISARM else "hold"
        self.target: list[float] | None = None  # hold/takeoff target position (ENU)
        self.target_yaw = 0.0
        self.speed: float | None = None  # horizontal speed limit of missions and reposition (m/s)
        self.offboard: dict[str, Any] | None = None  # latest offboard setpoint
        self.offboard_t: int | None = None
        self.gcs_seen_t: int | None = None
        self.link_lost = False
        self.armed_t = 0
        self.landed_t: int | None = None
        self.in_air = False
        self.landed_state = M.MAV_LANDED_STATE_ON_GROUND
        self.due: dict[str, int] = {n: t_ns for n in self.rates}
        self.next_stream = t_ns  # the earliest due time of a stream: telemetry looks at them only then
        self.pending_once: list[str] = []
        self.statustext: list[tuple[int, str]] = []
        self.truth_ns = to_ns(self.params.truth_period)
        if self.virtual and self.params.mirrors:
            self.log("mirrors are ignored in virtual time (they would break determinism)", "warning")
        self.consumed_mah = 0.0
        self.reject_log_t: int | None = None
        self.refusals: dict[str, list] = {}  # what was refused -> [how often, the first reason]
        self.missions = mis.MissionServer(lambda msg, t: self.ep.send(msg, t), self._text, self._mission_changed)
        self.mission_state = M.MISSION_STATE_NO_MISSION
        self.item_started: int | None = None  # when the current mission item's hold began
        self.descending = False  # a mission's land item
        self.rtl_climbing = False  # return mode, first phase: climbing to the return altitude where it was
        self.handlers = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            M.MAVLINK_MSG_ID_COMMAND_LONG: self._command_long,
            M.MAVLINK_MSG_ID_COMMAND_INT: self._command_int,
            M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: self._position_target,
            M.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT: self._global_target,
            M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: self._attitude_target,
            M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: self._param_list,
            M.MAVLINK_MSG_ID_PARAM_REQUEST_READ: self._param_read,
            M.MAVLINK_MSG_ID_PARAM_SET: self._param_set,
            M.MAVLINK_MSG_ID_SET_MODE: self._set_mode,
            **{mid: self._mission_message for mid in ACCEPTED_MISSION},
        }

    # -- the step ------------------------------------------------------------------------------------
    def step(self, t_ns: int) -> None:
        try:
            self._step(t_ns)
        except LinkError as exc:  # its own link went away (a serial line unplugged): said so, not a traceback
            raise NodeError(f"{self.name}: MAVLink link of device {self.params.device!r} failed: {exc}") from None

    def _step(self, t_ns: int) -> None:
        if self.last_t is not None and t_ns > self.last_t:
            self.input_block.set(self.cmd)
            self.fmu.do_step(self.last_t / 1e9, (t_ns - self.last_t) / 1e9)
        dt = (t_ns - self.last_t) / 1e9 if self.last_t is not None else 0.0
        self.last_t = t_ns
        s = self.s = dict(zip(_STATE_VARS, self.state_block.get()))
        self.on_ground = bool(self.ground_block.get()[0])
        if not self.virtual:
            self.ep.poll()
        for msg in self.ep.take(t_ns):
            self._receive(msg, t_ns)
        self.missions.poll(t_ns)
        self._supervise(t_ns)
        if self.mode == "mission" and self.armed:
            self._fly_mission(t_ns)
        self.cmd = self._control(t_ns, dt)
        if self.armed:
            self.consumed_mah += self._current_a() * dt / 3.6
        self._telemetry(t_ns)
        if t_ns >= self.due.get("_truth", 0):
            self.due["_truth"] = t_ns + self.truth_ns
            for n, port in self.truth.items():
                port.publish(value=s[n])
            self.armed_out.publish(value=1.0 if self.armed else 0.0)
        if t_ns >= self.due.get("_stats", 0):
            self.due["_stats"] = t_ns + 1_000_000_000
            self.stats_out.publish(self.ep.stats())

    # -- messages in -------------------------------------------------------------------------------
    def _receive(self, m: Any, t: int) -> None:
        """One message: handled, refused for its contents (counted in ``rejected``), or not understood
        (counted in ``unhandled``) — never fatal to the vehicle."""
        handler = self.handlers.get(m.get_msgId())
        if handler is None:
            return  # a message a PX4 autopilot ignores too (another GCS's telemetry, TIMESYNC ...)
        before = self.missions.rejects
        try:
            if m.get_msgId() not in ACCEPTED_MISSION:  # (the mission protocol answers each bad field itself)
                check_enums(m)
            handler(m, t)
        except Rejected as exc:
            self._rejected(m, str(exc), t)
            if m.get_msgId() in (M.MAVLINK_MSG_ID_COMMAND_LONG, M.MAVLINK_MSG_ID_COMMAND_INT) and self._for_me(m):
                self.ep.send(M.MAVLink_command_ack_message(m.command, exc.result, 0, 0, m.get_srcSystem(),
                                                           m.get_srcComponent()), t)
        except (AttributeError, TypeError, ValueError, KeyError, IndexError, OverflowError) as exc:
            self.ep.counts["unhandled"] += 1
            self._log_reject(f"{m.get_type()} not understood", str(exc), t)
        self.ep.counts["rejected"] += self.missions.rejects - before

    def _rejected(self, m: Any, reason: str, t: int) -> None:
        self.ep.counts["rejected"] += 1
        self._log_reject(f"{m.get_type()} refused", reason, t)

    def _log_reject(self, what: str, reason: str, t: int) -> None:
        """The first refusal of each second goes to the log and, as STATUSTEXT, to the ground station (a
        flood of bad messages must flood neither); every one counts in :attr:`refusals`, one console line a kind."""
        seen = self.refusals.setdefault(what, [0, reason])
        seen[0] += 1
        if self.reject_log_t is None or t - self.reject_log_t >= 1_000_000_000:
            self.reject_log_t = t
            self.log(f"{what}: {reason}", "warning")
            self.statustext.append((M.MAV_SEVERITY_WARNING, reason))  # 50 characters: the reason first

    def _heartbeat(self, m: Any, t: int) -> None:
        if m.type == M.MAV_TYPE_GCS or m.get_srcSystem() != self.params.system_id:
            self.gcs_seen_t = t
            if self.link_lost:
                self.link_lost = False
                self._text(M.MAV_SEVERITY_INFO, "data link regained")

    def _command_long(self, m: Any, t: int) -> None:
        if self._for_me(m):
            self._command(m.command, [m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7], None,
                          m.get_srcSystem(), m.get_srcComponent(), t)

    def _command_int(self, m: Any, t: int) -> None:
        if self._for_me(m):
            # x, y: degE7 in global frames, metres * 1e4 in local ones
            scale = 1e-7 if m.frame in mis.GLOBAL_FRAMES or m.frame == M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT else 1e-4
            x = math.nan if m.x == 0x7FFFFFFF else m.x * scale  # INT32_MAX: "unchanged", as NaN in COMMAND_LONG
            y = math.nan if m.y == 0x7FFFFFFF else m.y * scale
            self._command(m.command, [m.param1, m.param2, m.param3, m.param4, x, y, m.z], m.frame,
                          m.get_srcSystem(), m.get_srcComponent(), t)

    def _set_mode(self, m: Any, t: int) -> None:
        if m.target_system == self.params.system_id:
            if not m.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                raise Rejected(f"base_mode {m.base_mode} without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED")
            self._set_mode_custom(m.custom_mode, t)

    def _mission_message(self, m: Any, t: int) -> None:
        if self._for_me(m):
            self.missions.handle(m, t)

    def _for_me(self, m: Any) -> bool:
        ts = getattr(m, "target_system", 0)
        tc = getattr(m, "target_component", 0)
        return ts in (0, self.params.system_id) and tc in (0, self.params.component_id)

    # -- parameters ----------------------------------------------------------------------------------
    def _param_list(self, m: Any, t: int) -> None:
        if self._for_me(m):
            for i in range(len(self.ap)):
                self._send_param(i, t)

    def _param_read(self, m: Any, t: int) -> None:
        if self._for_me(m):
            i = m.param_index if m.param_index >= 0 else self._param_index(m.param_id)
            if not 0 <= i < len(self.ap):
                raise Rejected(f"no parameter {_param_name(m.param_id)!r} (index {m.param_index})")
            self._send_param(i, t)

    def _param_set(self, m: Any, t: int) -> None:
        if not self._for_me(m):
            return
        name = _param_name(m.param_id)
        i = self.ap.index(name)
        if i < 0:
            raise Rejected(f"no parameter {name!r}")
        try:
            self.ap.set_from_wire(name, m.param_value, m.param_type)
        except ParamError as exc:
            # The parameter protocol answers a refused set of a known parameter with the unchanged value, so
            # the client sees at once that it did not take (PX4 itself only logs it on its console, and the
            # client times out); the warning goes out once, as every refusal's (_rejected).
            self._send_param(i, t)
            raise Rejected(str(exc)) from None
        self._send_param(i, t)

    def _param_index(self, pid: Any) -> int:
        return self.ap.index(_param_name(pid))

    def _send_param(self, i: int, t: int) -> None:
        name = self.ap.names[i]
        value, ptype = self.ap.wire(name)
        self.ep.send(M.MAVLink_param_value_message(name.encode(), value, ptype, len(self.ap), i), t)

    def _text(self, severity: int, text: str) -> None:
        self.statustext.append((severity, text))
        self.log(text, "warning" if severity <= M.MAV_SEVERITY_WARNING else "info")

    # -- commands ----------------------------------------------------------------------------------
    def _command(self, cmd: int, prm: list[float], frame: int | None, src_sys: int, src_comp: int, t: int) -> None:
        """Act on a command and answer COMMAND_ACK; invalid parameters are DENIED and counted."""
        try:
            result = self._do_command(cmd, prm, frame, t)
        except Rejected as exc:
            result = exc.result
            self.ep.counts["rejected"] += 1
            self._log_reject(f"command {_cmd_name(cmd)} refused", str(exc), t)
        if result == M.MAV_RESULT_UNSUPPORTED:
            self.ep.counts["unhandled"] += 1
        self.ep.send(M.MAVLink_command_ack_message(cmd, result, 0, 0, src_sys, src_comp), t)

    def _do_command(self, cmd: int, prm: list[float], frame: int | None, t: int) -> int:
        R = M
        if cmd == R.MAV_CMD_COMPONENT_ARM_DISARM:
            want = round(within("param1 (arm: 0 or 1)", prm[0], -0.5, 1.49)) == 1  # PX4 rounds it
            force = abs(prm[1] - _FORCE) < 0.5
            if self.armed == want:
                return R.MAV_RESULT_ACCEPTED
            if self.on_ground or force:  # arming and disarming change state only on the ground, unless forced
                self._arm(want, t)
                return R.MAV_RESULT_ACCEPTED
            return R.MAV_RESULT_DENIED
        if cmd == R.MAV_CMD_DO_FLIGHTTERMINATION:
            if within("param1 (terminate)", prm[0], 0, 1) >= 0.5:
                self._terminate(t)
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_NAV_TAKEOFF:
            return self._takeoff(prm, frame, t)
        if cmd == R.MAV_CMD_NAV_LAND:
            for i in (3, 4, 5, 6):  # yaw, latitude, longitude, altitude: NaN = here
                if math.isinf(prm[i]):
                    raise Rejected(f"param{i + 1} is {prm[i]}")
            self._enter("land", t)
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._enter("rtl", t)
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_DO_REPOSITION:
            return self._reposition(prm, frame, t)
        if cmd == R.MAV_CMD_DO_CHANGE_SPEED:
            speed = within("param2 (speed)", prm[1], -1, 100)
            self.speed = None if speed < 0 else speed
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_DO_SET_MODE:
            flags = int(within("param1 (base mode)", prm[0], 0, 255))
            main = int(within("param2 (main mode)", prm[1], 0, 255))
            sub = int(within("param3 (sub mode)", prm[2], 0, 255))
            if not flags & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                raise Rejected("DO_SET_MODE without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (PX4 custom modes only)")
            return self._set_mode_custom((main << 16) | (sub << 24), t)
        if cmd == R.MAV_CMD_DO_SET_MISSION_CURRENT:
            seq = int(within("param1 (item)", prm[0], -1, mis.MAX_ITEMS))
            if seq >= 0 and not self.missions.set_current(seq):
                raise Rejected(f"no mission item {seq}")
            self.item_started = None
            self.missions.send_current(t, self.mission_state, self.mode == "mission")
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_MISSION_START:
            first = optional("param1 (first item)", prm[0], 0, mis.MAX_ITEMS)
            if first is not None and self.missions.items and not self.missions.set_current(int(first)):
                raise Rejected(f"no mission item {int(first)}")
            return self._set_mode_custom(modes.custom_mode("mission"), t)
        if cmd == R.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = self._msg_name(int(within("param1 (message id)", prm[0], 0, 2 ** 24 - 1)))
            us = within("param2 (interval)", prm[1], -1, 1e9)
            if name is None:
                return R.MAV_RESULT_DENIED
            if -1 < us < 0:
                raise Rejected(f"interval {us} us: -1 (off), 0 (default) or > 0")
            self.rates[name] = DEFAULT_RATES[name] if us == 0 else (0.0 if us < 0 else 1e6 / max(us, 1.0))
            self.due[name] = self.next_stream = t
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_REQUEST_MESSAGE:
            mid = int(within("param1 (message id)", prm[0], 0, 2 ** 24 - 1))
            if mid == R.MAVLINK_MSG_ID_AUTOPILOT_VERSION or (mid == PROTOCOL_VERSION_ID and _HAS_PROTOCOL_VERSION) or \
                    self._msg_name(mid) is not None:
                self.pending_once.append(self._msg_name(mid) or str(mid))
                return R.MAV_RESULT_ACCEPTED
            return R.MAV_RESULT_DENIED
        if cmd == R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.pending_once.append(str(R.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_GET_HOME_POSITION:
            self.pending_once.append("HOME_POSITION")
            return R.MAV_RESULT_ACCEPTED
        return R.MAV_RESULT_UNSUPPORTED

    def _altitude(self, value: float, frame: int | None) -> float:
        """A command's altitude as metres above home: AMSL (COMMAND_LONG, GLOBAL frames) or relative."""
        relative = frame is not None and mis.GLOBAL_FRAMES.get(frame, False)
        if frame == M.MAV_FRAME_GLOBAL_TERRAIN_ALT or frame == M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT:
            raise Rejected("terrain-relative altitude: the emulated vehicle has no terrain data")
        within("altitude", value, -MAX_ALT, MAX_ALT)
        return value if relative else value - self.params.home_alt

    def _takeoff(self, prm: list[float], frame: int | None, t: int) -> int:
        """PX4: param7 is the altitude (AMSL for COMMAND_LONG); below home + MIS_TAKEOFF_ALT it climbs to that
        minimum ("Using minimum takeoff altitude"), NaN uses it too. Disarmed, the mode changes and arming
        then takes off."""
        yaw = optional("param4 (yaw)", prm[3], -360, 360)
        minimum = self.ap["MIS_TAKEOFF_ALT"]
        if math.isnan(prm[6]):
            alt = minimum
        else:
            alt = self._altitude(prm[6], frame)
            if alt < minimum:
                if alt < minimum - 0.1:
                    self._text(M.MAV_SEVERITY_CRITICAL, f"Using minimum takeoff altitude: {minimum:.2f} m")
                alt = minimum
        if not self.on_ground and self.armed and self.s["z"] >= alt:
            alt = self.s["z"]
        self.target = [self.s["x"], self.s["y"], alt]
        self.target_yaw = self.s["yaw"] if yaw is None else wrap_pi(math.pi / 2 - math.radians(yaw))
        self._enter("takeoff", t, keep_target=True)
        return M.MAV_RESULT_ACCEPTED

    def _reposition(self, prm: list[float], frame: int | None, t: int) -> int:
        """DO_REPOSITION (MAVSDK ``goto_location``): fly to lat/lon/alt in hold mode (NaN keeps an axis)."""
        speed = optional("param1 (speed)", prm[0], -1, 100)
        yaw = optional("param4 (yaw)", prm[3], -360, 360)
        lat = optional("param5 (latitude)", prm[4], -90, 90)
        lon = optional("param6 (longitude)", prm[5], -180, 180)
        alt = None if math.isnan(prm[6]) else self._altitude(prm[6], frame)
        if (lat is None) != (lon is None):
            raise Rejected("latitude and longitude: both or neither")
        if frame is not None and frame not in mis.GLOBAL_FRAMES:
            raise Rejected(f"frame {_frame_name(frame)}: DO_REPOSITION needs a global frame")
        if not self.armed or self.on_ground:
            return M.MAV_RESULT_TEMPORARILY_REJECTED  # PX4: reposition needs a flying vehicle
        x, y = (self.s["x"], self.s["y"]) if lat is None else self._enu_of(lat, lon)
        if math.hypot(x, y) > MAX_DISTANCE:
            raise Rejected(f"target {math.hypot(x, y):.0f} m from home")
        z = self.s["z"] if alt is None else max(alt, 0.5)
        self._enter("hold", t)
        self.target = [x, y, z]
        if yaw is not None:
            self.target_yaw = wrap_pi(math.pi / 2 - math.radians(yaw))
        if speed is not None and speed > 0:
            self.speed = speed
        return M.MAV_RESULT_ACCEPTED

    def _msg_name(self, mid: int) -> str | None:
        for name in self.rates:
            if getattr(M, f"MAVLINK_MSG_ID_{name}", None) == mid:
                return name
        return None

    def _set_mode_custom(self, custom: int, t: int) -> int:
        name = modes.name_of(custom)
        if name.startswith("unknown"):
            raise Rejected(f"custom mode {custom:#x} is no PX4 mode", M.MAV_RESULT_UNSUPPORTED)
        if name in ("acro", "manual", "stabilized", "altitude", "position"):
            return M.MAV_RESULT_DENIED  # manual modes need a stick (RC or MANUAL_CONTROL), which is not emulated
        if name == "offboard" and not self._offboard_fresh(t):
            return M.MAV_RESULT_TEMPORARILY_REJECTED  # PX4: stream setpoints before switching to offboard
        if name == "mission":
            if not self.missions.items:
                self._text(M.MAV_SEVERITY_CRITICAL, "mode mission refused: no mission")
                return M.MAV_RESULT_DENIED
            if self.mode != "mission":
                if self.mission_state == M.MISSION_STATE_COMPLETE:
                    self.missions.current = 0
                self.item_started = None
                self.descending = False
            self._enter("mission", t)
            self.mission_state = M.MISSION_STATE_ACTIVE
            self.missions.send_current(t, self.mission_state, True)
            return M.MAV_RESULT_ACCEPTED
        if name == "takeoff":
            self.target = [self.s["x"], self.s["y"], self.ap["MIS_TAKEOFF_ALT"]]
            self.target_yaw = self.s["yaw"]
            self._enter("takeoff", t, keep_target=True)
        else:
            self._enter(name, t)
        return M.MAV_RESULT_ACCEPTED

    def _offboard_fresh(self, t: int) -> bool:
        return self.offboard_t is not None and t - self.offboard_t <= self.ap["COM_OF_LOSS_T"] * 1e9

    def _arm(self, on: bool, t: int) -> None:
        self.armed = on
        self.armed_t = t
        self.descending = False
        self.fc.reset()
        self.landed_t = None
        if on and self.mode != "takeoff":
            self.target = [self.s["x"], self.s["y"], max(self.s["z"], 0.0)]
            self.target_yaw = self.s["yaw"]
            self.item_started = None  # armed in MISSION mode: its current item starts now
        self._text(M.MAV_SEVERITY_INFO, "armed" if on else "disarmed")
        if not on and self.mode != self.mode_after_disarm:
            self._enter(self.mode_after_disarm, t)

    def _terminate(self, t: int) -> None:
        """Flight termination / kill: motors off wherever the vehicle is."""
        if self.armed:
            self._text(M.MAV_SEVERITY_CRITICAL, "flight termination: motors off")
            self._arm(False, t)

    def _enter(self, mode: str, t: int, keep_target: bool = False) -> None:
        if not keep_target or self.target is None:
            self.target = [self.s["x"], self.s["y"], self.s["z"]]
            self.target_yaw = self.s["yaw"]
        if mode != self.mode:
            self.log(f"mode {self.mode} -> {mode}")
            if self.mode == "mission" and self.mission_state == M.MISSION_STATE_ACTIVE:
                self.mission_state = M.MISSION_STATE_PAUSED
        if mode not in ("mission", "hold"):
            self.speed = None
        if mode not in NOT_AFTER_DISARM:
            self.mode_after_disarm = mode
        if mode == "rtl" and self.mode != "rtl" and not self.on_ground:
            # PX4: climb to RTL_RETURN_ALT where it is (if lower), then fly home at that altitude, then land
            # (landed, PX4 does not return: it lands where it is)
            self.target = [self.s["x"], self.s["y"], max(self.s["z"], self.ap["RTL_RETURN_ALT"])]
            self.rtl_climbing = True
        self.mode = mode

    # -- offboard setpoints ----------------------------------------------------------------------------
    def _heading_rotation(self, v: tuple[float, float, float]) -> tuple[float, float, float]:
        """Forward/right/down (a body frame turned by the heading only, as PX4 reads BODY_NED) -> NED."""
        psi = euler_enu_to_ned(0.0, 0.0, self.s["yaw"])[2]
        c, s = math.cos(psi), math.sin(psi)
        return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])

    def _position_target(self, m: Any, t: int) -> None:
        if not self._for_me(m):
            return
        frame = m.coordinate_frame
        if frame not in LOCAL_FRAMES:
            raise Rejected(f"frame {_frame_name(frame)} is not supported here (LOCAL_NED, LOCAL_OFFSET_NED, "
                           "BODY_NED, BODY_OFFSET_NED, BODY_FRD; global ones: SET_POSITION_TARGET_GLOBAL_INT)")
        offset, body = LOCAL_FRAMES[frame]
        pos = self._axes("position", m.type_mask, 0, (m.x, m.y, m.z), MAX_DISTANCE)
        vel = self._axes("velocity", m.type_mask, 3, (m.vx, m.vy, m.vz), MAX_SPEED)
        acc = self._axes("acceleration", m.type_mask, 6, (m.afx, m.afy, m.afz), MAX_ACCEL)
        rot = self._heading_rotation if body else (lambda v: v)
        mask = None
        if pos is not None:
            mask = tuple(not m.type_mask & (1 << i) for i in (1, 0, 2))  # ENU x is NED y
            p = rot(tuple(v if v is not None else 0.0 for v in pos))
            if offset:
                here = enu_to_ned(self.s["x"], self.s["y"], self.s["z"])
                p = tuple(here[i] + p[i] for i in range(3))
            pos = enu_to_ned(*p)  # NED -> ENU is the same swap
        if vel is not None:
            vel = enu_to_ned(*rot(tuple(v or 0.0 for v in vel)))
        if acc is not None:
            acc = enu_to_ned(*rot(tuple(v or 0.0 for v in acc)))
        self._set_offboard(pos, vel, acc, mask, m.type_mask, m.yaw, m.yaw_rate, t)

    def _global_target(self, m: Any, t: int) -> None:
        if not self._for_me(m):
            return
        frame = m.coordinate_frame
        if frame not in mis.GLOBAL_FRAMES:
            raise Rejected(f"frame {_frame_name(frame)} is not supported (GLOBAL_INT, GLOBAL_RELATIVE_ALT_INT)")
        tm = m.type_mask
        pos = mask = None
        if tm & 0b111 != 0b111:
            lat = within("lat_int", m.lat_int / 1e7, -90, 90)
            lon = within("lon_int", m.lon_int / 1e7, -180, 180)
            alt = self._altitude(m.alt, frame) if not tm & 4 else self.s["z"]
            x, y = self._enu_of(lat, lon)
            if math.hypot(x, y) > MAX_DISTANCE:
                raise Rejected(f"target {math.hypot(x, y):.0f} m from home")
            pos = (x, y, alt)
            mask = (not tm & 2, not tm & 1, not tm & 4)  # lon is east (ENU x), lat north
        vel = self._axes("velocity", tm, 3, (m.vx, m.vy, m.vz), MAX_SPEED)
        acc = self._axes("acceleration", tm, 6, (m.afx, m.afy, m.afz), MAX_ACCEL)
        vel = enu_to_ned(*(v or 0.0 for v in vel)) if vel is not None else None
        acc = enu_to_ned(*(v or 0.0 for v in acc)) if acc is not None else None
        self._set_offboard(pos, vel, acc, mask, tm, m.yaw, m.yaw_rate, t)

    @staticmethod
    def _axes(what: str, type_mask: int, bit: int, values: tuple[float, float, float], limit: float):
        """The used axes of a setpoint vector (None where the type_mask ignores them; None if all are)."""
        used = [not type_mask & (1 << (bit + i)) for i in range(3)]
        if not any(used):
            return None
        for i, v in enumerate(values):
            if used[i] and not (math.isfinite(v) and -limit <= v <= limit):
                within(f"{what}[{i}]", v, -limit, limit)  # (raises, naming the axis: formatted only then)
        return tuple(v if u else None for v, u in zip(values, used))

    def _set_offboard(self, pos, vel, acc, mask, tm: int, yaw: float, yaw_rate: float, t: int) -> None:
        yaw_sp = None if tm & (1 << 10) else wrap_pi(math.pi / 2 - within("yaw", yaw, -100, 100))
        yaw_max = math.radians(self.ap["MC_YAWRATE_MAX"])
        rate_sp = None if tm & (1 << 11) else -min(max(within("yaw_rate", yaw_rate, -1e3, 1e3), -yaw_max), yaw_max)
        if pos is None and vel is None and acc is None and yaw_sp is None and rate_sp is None:
            raise Rejected("type_mask ignores every field")
        self.offboard = {"kind": "position", "pos": pos, "vel": vel, "acc": acc, "yaw": yaw_sp,
                         "yaw_rate": rate_sp, "pos_mask": mask or (True, True, True)}
        self.offboard_t = t

    def _attitude_target(self, m: Any, t: int) -> None:
        if not self._for_me(m):
            return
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
            thrust = min(max(within("thrust", m.thrust, -1e3, 1e3), 0.0), 1.0) * self.fmu_params["thrust_max"]
        if q is None and rates is None and thrust is None:
            raise Rejected("type_mask ignores every field")
        self.offboard = {"kind": "attitude", "q": q, "rates": rates, "thrust": thrust}
        self.offboard_t = t

    # -- missions --------------------------------------------------------------------------------------
    def _mission_changed(self) -> None:
        self.item_started = None
        self.descending = False
        self.mission_state = M.MISSION_STATE_NOT_STARTED if self.missions.items else M.MISSION_STATE_NO_MISSION

    def _fly_mission(self, t: int) -> None:
        """Fly the current item; on completion send MISSION_ITEM_REACHED and go on (hold at the end)."""
        ms = self.missions
        items = ms.items
        if self.mission_state == M.MISSION_STATE_COMPLETE:
            return  # landed by its last item: stays on the ground until auto-disarm
        if ms.current >= len(items):
            self._mission_done(t)
            return
        it = items[ms.current]
        s = self.s
        if it.command == M.MAV_CMD_DO_CHANGE_SPEED:
            self.speed = None if it.param2 < 0 else it.param2
            return self._item_reached(t)
        if it.command == M.MAV_CMD_NAV_DELAY:  # PX4: hold the position reached for max(param1, 0) s
            if self.item_started is None:
                self.item_started = t
                self.target = self.target or [s["x"], s["y"], s["z"]]
            delay = it.param1 if it.param1 > 0 else 0.0  # (NaN: none)
            if t - self.item_started >= delay * 1e9:
                self._item_reached(t)
            return
        if it.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._item_reached(t, advance=False)
            self.mission_state = M.MISSION_STATE_COMPLETE
            self._enter("rtl", t)
            return
        alt = it.z if it.relative_alt else it.z - self.params.home_alt
        if it.command == M.MAV_CMD_NAV_TAKEOFF:
            alt = max(alt, self.ap["MIS_TAKEOFF_ALT"])
            if self.item_started is None:
                self.item_started = t
                self.target = [s["x"], s["y"], max(alt, s["z"])]
            if s["z"] >= self.target[2] - 0.3:
                self._item_reached(t)
            return
        if it.x == 0 and it.y == 0 and it.command == M.MAV_CMD_NAV_LAND:
            x, y = (self.target or [s["x"], s["y"]])[:2]
        else:
            x, y = self._enu_of(it.x / 1e7, it.y / 1e7)
        if it.command == M.MAV_CMD_NAV_LAND:
            self.target = [x, y, self.target[2] if self.target else s["z"]]
            if math.hypot(s["x"] - x, s["y"] - y) < 0.5:
                self.descending = True
            if self.descending and (self.on_ground or not self.armed):
                self._item_reached(t)
            return
        self.target = [x, y, alt]
        if not math.isnan(it.param4):
            self.target_yaw = wrap_pi(math.pi / 2 - math.radians(it.param4))
        radius = it.param2 if it.command == M.MAV_CMD_NAV_WAYPOINT and it.param2 > 0 else self.ap["NAV_ACC_RAD"]
        if self.item_started is None:
            if math.hypot(s["x"] - x, s["y"] - y) < radius and abs(s["z"] - alt) < 0.8:
                self.item_started = t
            return
        hold = 0.0 if math.isnan(it.param1) else it.param1
        if t - self.item_started >= hold * 1e9:
            self._item_reached(t)

    def _item_reached(self, t: int, advance: bool = True) -> None:
        ms = self.missions
        self.ep.send(M.MAVLink_mission_item_reached_message(ms.current), t)
        self.item_started = None
        if advance:
            ms.current += 1
            if ms.current >= len(ms.items):
                self._mission_done(t)
                return
            ms.send_current(t, self.mission_state, True)

    def _mission_done(self, t: int) -> None:
        """PX4 holds at the end of a mission, or, landed by its last item, stays in MISSION until disarmed."""
        self.mission_state = M.MISSION_STATE_COMPLETE
        self.missions.current = max(0, len(self.missions.items) - 1)
        self.missions.send_current(t, self.mission_state, not self.descending)
        self._text(M.MAV_SEVERITY_INFO, "mission finished")
        if not self.descending:
            self._enter("hold", t, keep_target=True)

    # -- supervision: failsafes, land detection, auto-disarm ---------------------------------------------
    def _supervise(self, t: int) -> None:
        s, ap = self.s, self.ap.values
        if self.gcs_seen_t is not None and not self.link_lost and t - self.gcs_seen_t > ap["COM_DL_LOSS_T"] * 1e9:
            self.link_lost = True
            action = DLL_ACTIONS.get(int(ap["NAV_DLL_ACT"]))
            if self.armed and not self.on_ground and action is not None:
                verb = {"hold": "holding", "rtl": "returning", "land": "landing", "terminate": "terminating"}[action]
                self._text(M.MAV_SEVERITY_CRITICAL, f"failsafe: data link lost, {verb}")
                if action == "terminate":
                    self._terminate(t)
                else:
                    self._enter(action, t)
            else:
                self._text(M.MAV_SEVERITY_WARNING, "data link lost")
        if self.mode == "offboard" and not self._offboard_fresh(t):
            self._text(M.MAV_SEVERITY_WARNING, "failsafe: offboard setpoints lost, holding position")
            self._enter("hold", t)
        if self.armed and not self.on_ground:
            self.in_air = True
            self.landed_t = None
        if self.armed and self.on_ground:
            if self.in_air:  # touched down
                self.in_air = False
                self.landed_t = t
            limit = ap["COM_DISARM_LAND"] if self.landed_t is not None else ap["COM_DISARM_PRFLT"]
            since = self.landed_t if self.landed_t is not None else self.armed_t
            if (self.mode == "land" or self.descending) and self.landed_t is not None:
                limit = min(limit, 0.5) if limit >= 0 else limit
            if limit >= 0 and t - since > limit * 1e9 and self.mode != "takeoff":
                self._text(M.MAV_SEVERITY_INFO, "auto-disarmed on the ground")
                self._arm(False, t)
        if self.mode == "takeoff" and self.target is not None and abs(s["z"] - self.target[2]) < 0.05:
            self._enter("hold", t, keep_target=True)
        if self.mode == "rtl" and self.target is not None:
            if self.rtl_climbing and s["z"] >= self.target[2] - RTL_ALT_RADIUS:
                self.rtl_climbing = False  # at the return altitude: now home
            if not self.rtl_climbing and math.hypot(s["x"], s["y"]) < 0.3:
                self._enter("land", t)
        if not self.armed:
            self.landed_state = M.MAV_LANDED_STATE_ON_GROUND
        elif self.mode == "takeoff":
            self.landed_state = M.MAV_LANDED_STATE_TAKEOFF
        elif (self.mode == "land" or self.descending) and not self.on_ground:
            self.landed_state = M.MAV_LANDED_STATE_LANDING
        else:
            self.landed_state = M.MAV_LANDED_STATE_ON_GROUND if self.on_ground else M.MAV_LANDED_STATE_IN_AIR

    # -- control -------------------------------------------------------------------------------------
    def _control(self, t: int, dt: float) -> tuple[float, float, float, float]:
        if not self.armed:
            return (0.0, 0.0, 0.0, 0.0)
        s, fc, ap = self.s, self.fc, self.ap.values
        pos = (s["x"], s["y"], s["z"])
        vel = (s["vx"], s["vy"], s["vz"])
        q = (s["qw"], s["qx"], s["qy"], s["qz"])
        yaw_sp = self.target_yaw
        mode = self.mode
        rate_ff = acc_ff = (0.0, 0.0, 0.0)
        if mode == "offboard" and self.offboard is not None and self.offboard["kind"] == "attitude":
            sp = self.offboard
            thrust = sp["thrust"] if sp["thrust"] is not None else ap["MPC_THR_HOVER"] * self.fmu_params["thrust_max"]
            if sp["q"] is None:
                rates = sp["rates"] or (0.0, 0.0, 0.0)
            else:
                rates = fc.rates(q, sp["q"], sp["rates"] or (0.0, 0.0, 0.0))
            return (thrust, *rates)
        if mode == "offboard" and self.offboard is not None:
            sp = self.offboard
            vff = sp["vel"] or (0.0, 0.0, 0.0)
            acc_ff = sp["acc"] or (0.0, 0.0, 0.0)
            if sp["pos"] is not None:
                vel_sp = fc.velocity_setpoint(pos, sp["pos"], vff, sp["pos_mask"])
            elif sp["vel"] is not None:
                vel_sp = fc.limit_velocity(list(vff))
            elif sp["acc"] is not None:
                vel_sp = list(vel)  # acceleration alone: no velocity feedback, as PX4
            else:
                vel_sp = [0.0, 0.0, 0.0]  # yaw alone: hold still
            if sp["yaw"] is not None:
                yaw_sp = self.target_yaw = sp["yaw"]
            elif sp["yaw_rate"] is not None:
                rate_ff = (0.0, 0.0, sp["yaw_rate"])
                yaw_sp = s["yaw"]
                self.target_yaw = yaw_sp
        else:
            if self.target is None:
                self.target = [pos[0], pos[1], pos[2]]
            tgt = self.target
            if mode == "rtl" and not self.rtl_climbing:
                tgt = [0.0, 0.0, tgt[2]]
            vel_sp = fc.velocity_setpoint(pos, tgt)
            if mode in ("mission", "hold") and self.speed is not None:
                h = math.hypot(vel_sp[0], vel_sp[1])
                limit = min(self.speed if mode == "hold" else self.speed or ap["MPC_XY_CRUISE"], ap["MPC_XY_VEL_MAX"])
                if h > limit:
                    vel_sp[0], vel_sp[1] = vel_sp[0] * limit / h, vel_sp[1] * limit / h
            if mode == "takeoff":
                vel_sp[2] = min(vel_sp[2], ap["MPC_TKO_SPEED"])
            if mode == "land" or (mode == "mission" and self.descending):
                vel_sp[2] = -ap["MPC_LAND_SPEED"]
        thrust, q_sp = fc.thrust_and_attitude(vel, vel_sp, yaw_sp, dt, acc_ff, integrate=not self.on_ground)
        p, qq, r = fc.rates(q, q_sp, rate_ff)
        return (thrust, p, qq, r)

    # -- telemetry -----------------------------------------------------------------------------------
    def _telemetry(self, t: int) -> None:
        if self.pending_once:
            once, self.pending_once = self.pending_once, []
            for name in once:
                self._send_stream(name, t)
        if t >= self.next_stream:
            due, soonest = self.due, None
            for name, hz in self.rates.items():
                if hz <= 0:
                    continue
                if t >= due[name]:
                    step = int(round(1e9 / hz))
                    due[name] = due[name] + step if due[name] + step > t else t + step
                    self._send_stream(name, t)
                if soonest is None or due[name] < soonest:
                    soonest = due[name]
            self.next_stream = soonest if soonest is not None else 1 << 62
        if self.statustext:
            for sev, text in self.statustext:
                self.ep.send(M.MAVLink_statustext_message(sev, text[:50].encode(), 0, 0), t)
            self.statustext = []

    def _send_stream(self, name: str, t: int) -> None:
        s, p, ep = self.s, self.params, self.ep
        ms = t // 1_000_000
        if name == "HEARTBEAT":
            base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
            if self.mode in ("offboard", "takeoff", "hold", "land", "rtl", "mission"):
                base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
            if self.mode in ("takeoff", "hold", "land", "rtl", "mission"):
                base |= M.MAV_MODE_FLAG_AUTO_ENABLED
            if self.armed:
                base |= M.MAV_MODE_FLAG_SAFETY_ARMED
            status = M.MAV_STATE_ACTIVE if self.armed else M.MAV_STATE_STANDBY
            if self.link_lost and self.armed:
                status = M.MAV_STATE_CRITICAL
            ep.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, base,
                                                modes.custom_mode(self.mode), status, 3), t)
        elif name == "ATTITUDE":
            r, pi, y = euler_enu_to_ned(s["roll"], s["pitch"], s["yaw"])
            pr, qr, rr = flu_to_frd(s["p"], s["q"], s["r"])
            ep.send(M.MAVLink_attitude_message(ms, r, pi, y, pr, qr, rr), t)
        elif name == "ATTITUDE_QUATERNION":
            qn = quat_enu_to_ned((s["qw"], s["qx"], s["qy"], s["qz"]))
            pr, qr, rr = flu_to_frd(s["p"], s["q"], s["r"])
            ep.send(M.MAVLink_attitude_quaternion_message(ms, *qn, pr, qr, rr, [0.0, 0.0, 0.0, 0.0]), t)
        elif name == "LOCAL_POSITION_NED":
            x, y, z = enu_to_ned(s["x"], s["y"], s["z"])
            vx, vy, vz = enu_to_ned(s["vx"], s["vy"], s["vz"])
            ep.send(M.MAVLink_local_position_ned_message(ms, x, y, z, vx, vy, vz), t)
        elif name == "GLOBAL_POSITION_INT":
            lat, lon = self._latlon(s["x"], s["y"])
            vx, vy, vz = enu_to_ned(s["vx"], s["vy"], s["vz"])
            hdg = int(round(math.degrees(euler_enu_to_ned(0, 0, s["yaw"])[2]) * 100)) % 36000
            ep.send(M.MAVLink_global_position_int_message(
                ms, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round((p.home_alt + s["z"]) * 1000)),
                int(round(s["z"] * 1000)), _i16(vx * 100), _i16(vy * 100), _i16(vz * 100), hdg), t)
        elif name == "HIGHRES_IMU":
            ax, ay, az = flu_to_frd(s["ax"], s["ay"], s["az"])
            gx, gy, gz = flu_to_frd(s["gx"], s["gy"], s["gz"])
            mx, my, mz = self._mag()
            alt = p.home_alt + s["z"]
            pres = 1013.25 * (1 - 2.25577e-5 * alt) ** 5.25588
            ep.send(M.MAVLink_highres_imu_message(t // 1000, ax, ay, az, gx, gy, gz, mx, my, mz, pres, 0.0,
                                                  alt, 25.0, 0x1FFF, 0), t)
        elif name == "SYS_STATUS":
            sensors = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL |
                       M.MAV_SYS_STATUS_SENSOR_3D_MAG | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE |
                       M.MAV_SYS_STATUS_SENSOR_GPS | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL |
                       M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL |
                       M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS |
                       M.MAV_SYS_STATUS_SENSOR_BATTERY)
            # PX4 reports its pre-arm checks as a sensor: healthy when the vehicle could arm. The emulated
            # sensors never fail, so it is healthy whenever the vehicle is armed or on the ground.
            present = sensors | M.MAV_SYS_STATUS_PREARM_CHECK
            health = present if (self.armed or self.on_ground) else sensors
            health |= M.MAV_SYS_STATUS_GEOFENCE  # no fence, never breached (MAVProxy says "fence breach" else)
            c = self.ep.counts
            errors = c["bad_crc"] + c["bad_prefix"] + c["bad_length"] + c["truncated"] + c["bad_signature"]
            ep.send(M.MAVLink_sys_status_message(present, present, health, 150, int(self._voltage() * 1000),
                                                 int(self._current_a() * 100), self._remaining(), 0,
                                                 min(errors, 65535), 0, 0, 0, 0), t)
        elif name == "BATTERY_STATUS":
            cells = [int(self._voltage() / 4 * 1000)] * 4 + [65535] * 6
            ep.send(M.MAVLink_battery_status_message(0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 2500,
                                                     cells, int(self._current_a() * 100), int(self.consumed_mah),
                                                     -1, self._remaining(), 0, M.MAV_BATTERY_CHARGE_STATE_OK,
                                                     [0, 0, 0, 0], 0, 0), t)
        elif name == "GPS_RAW_INT":
            lat, lon = self._latlon(s["x"], s["y"])
            ground = math.hypot(s["vx"], s["vy"])
            cog = int(round(math.degrees(math.atan2(s["vx"], s["vy"])) * 100)) % 36000 if ground > 0.1 else 65535
            alt_mm = int(round((p.home_alt + s["z"]) * 1000))
            ep.send(M.MAVLink_gps_raw_int_message(t // 1000, M.GPS_FIX_TYPE_3D_FIX, int(round(lat * 1e7)),
                                                  int(round(lon * 1e7)), alt_mm, 70, 100, int(round(ground * 100)),
                                                  cog, 12, alt_mm + 47_000, 500, 800, 200, 0, 0), t)
        elif name == "SYSTEM_TIME":
            ep.send(M.MAVLink_system_time_message(UNIX_EPOCH_US + (t - self.t0) // 1000, ms), t)
        elif name == "MISSION_CURRENT":
            self.missions.send_current(t, self.mission_state, self.mode == "mission")
        elif name == "EXTENDED_SYS_STATE":
            ep.send(M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, self.landed_state), t)
        elif name == "HOME_POSITION":
            ep.send(M.MAVLink_home_position_message(int(round(p.home_lat * 1e7)), int(round(p.home_lon * 1e7)),
                                                    int(round(p.home_alt * 1000)), 0.0, 0.0, 0.0,
                                                    [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, t // 1000), t)
        elif name == str(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION):
            caps = (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE |
                    M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET |
                    M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED |
                    M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT |
                    M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE |
                    M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
            ep.send(M.MAVLink_autopilot_version_message(
                caps, (1 << 24) | (15 << 16) | (0 << 8) | 255, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                0x1209, 0x5741, 0x48494C5833440001 & 0xFFFFFFFFFFFFFFFF, [0] * 18), t)
        elif name == str(PROTOCOL_VERSION_ID) and _HAS_PROTOCOL_VERSION:
            ep.send(M.MAVLink_protocol_version_message(200, 100, 200, [0] * 8, [0] * 8), t)

    def _current_a(self) -> float:
        return self.cmd[0] * 2.0 if self.armed else 0.5  # A: a plausible draw for the thrust

    def _remaining(self) -> int:
        return max(0, int(round(100 * (BATTERY_START - self.consumed_mah / BATTERY_MAH))))

    def _voltage(self) -> float:
        return 14.8 + 2.0 * self._remaining() / 100  # 4S LiPo, roughly linear between 3.7 and 4.2 V a cell

    def _enu_of(self, lat: float, lon: float) -> tuple[float, float]:
        """Inverse of :meth:`_latlon`: (east, north) metres from home."""
        p = self.params
        y_north = math.radians(lat - p.home_lat) * EARTH_RADIUS
        x_east = math.radians(lon - p.home_lon) * EARTH_RADIUS * math.cos(math.radians(p.home_lat))
        return x_east, y_north

    def _latlon(self, x_east: float, y_north: float) -> tuple[float, float]:
        p = self.params
        lat = p.home_lat + math.degrees(y_north / EARTH_RADIUS)
        lon = p.home_lon + math.degrees(x_east / (EARTH_RADIUS * math.cos(math.radians(p.home_lat))))
        return lat, lon

    def _mag(self) -> tuple[float, float, float]:
        """The earth field (NED) seen in body FRD: R_NED/FRDᵀ · m."""
        w, x, y, z = quat_enu_to_ned((self.s["qw"], self.s["qx"], self.s["qy"], self.s["qz"]))
        mx, my, mz = MAG_NED
        # rotate world -> body with the conjugate quaternion
        r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)
        r10, r11, r12 = 2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)
        r20, r21, r22 = 2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)
        return (r00 * mx + r01 * my + r02 * mz, r10 * mx + r11 * my + r12 * mz, r20 * mx + r21 * my + r22 * mz)

    def stop(self) -> None:
        ep = getattr(self, "ep", None)
        path = counters_path(self, self.params.device) if ep is not None else None
        if path is not None:  # the link's counters and one warning per kind of refusal: the report and console
            write_counters(path, dict(ep.counts), [
                f"MAVLink device {self.params.device!r}: {what} {n} time{'s' if n > 1 else ''} (first: {reason})"
                for what, (n, reason) in getattr(self, "refusals", {}).items()])
        fmu = getattr(self, "fmu", None)
        if fmu is not None:
            try:
                fmu.close()
            except Exception:
                pass


def _i16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))


def _param_name(pid: Any) -> str:
    name = pid.decode(errors="replace") if isinstance(pid, bytes) else str(pid)
    return name.rstrip("\x00")


def _cmd_name(cmd: int) -> str:
    e = M.enums["MAV_CMD"].get(cmd)
    return e.name.replace("MAV_CMD_", "") if e is not None else str(cmd)
