"""``mavlink.x3d``: the X3D quadrotor FMU behind a MAVLink endpoint that behaves like a PX4 autopilot.

It speaks MAVLink 2 over UDP on 127.0.0.1 (ports from :func:`drivers.mavlink.device.emulated_ports`):
HEARTBEAT as MAV_TYPE_QUADROTOR / MAV_AUTOPILOT_PX4 with PX4 custom modes, AUTOPILOT_VERSION, the
parameter protocol over a small real parameter set (:data:`drivers.mavlink.autopilot.DEFAULT_PARAMS`:
controller gains, failsafe timeouts), COMMAND_LONG/COMMAND_INT with COMMAND_ACK (arm, disarm, takeoff,
land, set mode incl. offboard, SET_MESSAGE_INTERVAL, REQUEST_MESSAGE), offboard flight from
SET_POSITION_TARGET_LOCAL_NED (position and/or velocity) and SET_ATTITUDE_TARGET (attitude or body rates
with thrust), position hold without setpoints, the data-link failsafe (land, then disarm) and telemetry
streams at configurable rates. Ground truth goes on the hil bus in ENU (``x_enu`` ... ``yaw_enu``).

The FMU state at step ``t`` is the result of stepping from the previous step with the commands computed
there; so the node needs no period of its own and works at any rate.
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from hil.bus.schemas import Log
from hil.node import Node, NodeError, Params
from hil.time.duration import Duration, to_ns

from . import modes
from .autopilot import DEFAULT_PARAMS, FlightControl
from .endpoint import MavEndpoint, signing_key
from .frames import enu_to_ned, euler_enu_to_ned, flu_to_frd, quat_enu_to_ned, quat_ned_to_enu, wrap_pi
from .link import LinkError, open_link
from .schemas import MavlinkStats

M = mavlink
#: PROTOCOL_VERSION (id 300) is not in every pymavlink build of the common dialect: answer it only if present.
PROTOCOL_VERSION_ID = 300
_HAS_PROTOCOL_VERSION = hasattr(M, "MAVLink_protocol_version_message")
EARTH_RADIUS = 6_378_137.0
MAG_NED = (0.21, 0.015, 0.43)  # gauss, roughly central Europe

#: message name -> default rate (Hz). 0 = off until requested.
DEFAULT_RATES: dict[str, float] = {
    "HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "EXTENDED_SYS_STATE": 2.0, "ATTITUDE": 50.0,
    "ATTITUDE_QUATERNION": 10.0, "LOCAL_POSITION_NED": 50.0, "GLOBAL_POSITION_INT": 10.0,
    "HIGHRES_IMU": 50.0, "HOME_POSITION": 0.0,
}
_STATE_VARS = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "qw", "qx", "qy", "qz",
               "p", "q", "r", "ax", "ay", "az", "gx", "gy", "gz", "thrust")
_TRUTH = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw")
_FORCE = 21196.0  # PX4's magic "force" value for arm/disarm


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
    #: Initial flight mode.
    mode: str = "hold"
    #: Period of the ground-truth outputs (0: every step).
    truth_period: Duration = "20ms"


class EmulatedX3D(Node):
    Params = EmulatedX3DParams
    period = "5ms"

    # -- setup -------------------------------------------------------------------------------------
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
        self.ap = dict(DEFAULT_PARAMS)
        self.ap["MPC_THR_HOVER"] = self.fmu_params["mass"] * self.fmu_params["g"] / self.fmu_params["thrust_max"]
        for k, v in p.autopilot.items():
            if k not in self.ap:
                raise NodeError(f"{self.name}: unknown autopilot parameter {k!r}; known: {', '.join(self.ap)}")
            self.ap[k] = float(v)
        self.param_names = list(self.ap)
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
        try:
            extra = [open_link(c) for c in p.mirrors] if not self.virtual else []
        except LinkError as exc:
            raise NodeError(f"{self.name}: {exc}") from None
        self.ep = MavEndpoint(self.link.transport, device=p.device, system_id=p.system_id,
                              component_id=p.component_id, key=key, accept_unsigned=key is None,
                              virtual=self.virtual, extra=extra, exchange=self.link)
        self.fmu = FmuModel(self.fmu_file, instance_name=self.name, start_values=self.fmu_start)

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
        self.fc = FlightControl(self.ap, self.fmu_params["thrust_max"])
        self.armed = False
        self.mode = modes.ALIASES.get(self.params.mode, self.params.mode)
        modes.resolve(self.mode)
        self.target: list[float] | None = None  # hold/takeoff target position (ENU)
        self.target_yaw = 0.0
        self.offboard: dict[str, Any] | None = None  # latest offboard setpoint
        self.offboard_t: int | None = None
        self.gcs_seen_t: int | None = None
        self.link_lost = False
        self.armed_t = 0
        self.landed_t: int | None = None
        self.in_air = False
        self.landed_state = M.MAV_LANDED_STATE_ON_GROUND
        self.due: dict[str, int] = {n: t_ns for n in self.rates}
        self.pending_once: list[str] = []
        self.statustext: list[tuple[int, str]] = []
        self.bad_total = 0
        self.truth_ns = to_ns(self.params.truth_period)

    # -- the step ------------------------------------------------------------------------------------
    def step(self, t_ns: int) -> None:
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
            try:
                self._handle(msg, t_ns)
            except (AttributeError, TypeError, ValueError, KeyError, IndexError, OverflowError):
                # A ground station's odd request is counted, never fatal to the vehicle.
                self.ep.counts["unhandled"] += 1
        self._supervise(t_ns)
        self.cmd = self._control(t_ns, dt)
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
    def _handle(self, m: Any, t: int) -> None:
        mid = m.get_msgId()
        if mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            if m.type == M.MAV_TYPE_GCS or m.get_srcSystem() != self.params.system_id:
                self.gcs_seen_t = t
                if self.link_lost:
                    self.link_lost = False
                    self._text(M.MAV_SEVERITY_INFO, "data link regained")
        elif mid == M.MAVLINK_MSG_ID_COMMAND_LONG:
            if self._for_me(m):
                self._command(m.command, [m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7],
                              m.get_srcSystem(), m.get_srcComponent(), t)
        elif mid == M.MAVLINK_MSG_ID_COMMAND_INT:
            if self._for_me(m):
                self._command(m.command, [m.param1, m.param2, m.param3, m.param4, m.x * 1e-7, m.y * 1e-7, m.z],
                              m.get_srcSystem(), m.get_srcComponent(), t)
        elif mid == M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED:
            if self._for_me(m):
                self._position_target(m, t)
        elif mid == M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET:
            if self._for_me(m):
                self._attitude_target(m, t)
        elif mid == M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
            if self._for_me(m):
                for i in range(len(self.param_names)):
                    self._send_param(i, t)
        elif mid == M.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
            if self._for_me(m):
                i = m.param_index if m.param_index >= 0 else self._param_index(m.param_id)
                if 0 <= i < len(self.param_names):
                    self._send_param(i, t)
        elif mid == M.MAVLINK_MSG_ID_PARAM_SET:
            if self._for_me(m):
                i = self._param_index(m.param_id)
                if i >= 0:
                    if math.isfinite(m.param_value):
                        self.ap[self.param_names[i]] = float(m.param_value)
                    self._send_param(i, t)
        elif mid == M.MAVLINK_MSG_ID_SET_MODE:
            if m.target_system == self.params.system_id:
                self._set_mode_custom(m.custom_mode, t)

    def _for_me(self, m: Any) -> bool:
        ts = getattr(m, "target_system", 0)
        tc = getattr(m, "target_component", 0)
        return ts in (0, self.params.system_id) and tc in (0, self.params.component_id)

    def _param_index(self, pid: Any) -> int:
        name = pid.decode(errors="replace") if isinstance(pid, bytes) else str(pid)
        name = name.rstrip("\x00")
        return self.param_names.index(name) if name in self.param_names else -1

    def _send_param(self, i: int, t: int) -> None:
        name = self.param_names[i]
        self.ep.send(M.MAVLink_param_value_message(name.encode(), self.ap[name], M.MAV_PARAM_TYPE_REAL32,
                                                   len(self.param_names), i), t)

    def _text(self, severity: int, text: str) -> None:
        self.statustext.append((severity, text))
        self.log(text, "warning" if severity <= M.MAV_SEVERITY_WARNING else "info")

    # -- commands ----------------------------------------------------------------------------------
    def _command(self, cmd: int, prm: list[float], src_sys: int, src_comp: int, t: int) -> None:
        R = M
        result = R.MAV_RESULT_UNSUPPORTED
        if cmd == R.MAV_CMD_COMPONENT_ARM_DISARM:
            force = abs(prm[1] - _FORCE) < 0.5
            want = prm[0] >= 0.5
            if self.armed == want:
                result = R.MAV_RESULT_ACCEPTED
            elif self.on_ground or force:  # arming and disarming change state only on the ground, unless forced
                self._arm(want, t)
                result = R.MAV_RESULT_ACCEPTED
            else:
                result = R.MAV_RESULT_DENIED
        elif cmd == R.MAV_CMD_NAV_TAKEOFF:
            if not self.armed:
                result = R.MAV_RESULT_TEMPORARILY_REJECTED
            else:
                alt = prm[6] - self.params.home_alt if math.isfinite(prm[6]) else self.ap["MIS_TAKEOFF_ALT"]
                if alt <= 0.2:
                    result = R.MAV_RESULT_DENIED
                else:
                    self.target = [self.s["x"], self.s["y"], alt]
                    self.target_yaw = self.s["yaw"] if not math.isfinite(prm[3]) else wrap_pi(math.pi / 2 - math.radians(prm[3]))
                    self._enter("takeoff", t, keep_target=True)
                    result = R.MAV_RESULT_ACCEPTED
        elif cmd == R.MAV_CMD_NAV_LAND:
            self._enter("land", t)
            result = R.MAV_RESULT_ACCEPTED
        elif cmd == R.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._enter("rtl", t)
            result = R.MAV_RESULT_ACCEPTED
        elif cmd == R.MAV_CMD_DO_SET_MODE:
            if int(prm[0]) & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                result = self._set_mode_custom((int(prm[1]) << 16) | (int(prm[2]) << 24), t)
            else:
                result = R.MAV_RESULT_DENIED
        elif cmd == R.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = self._msg_name(int(prm[0]))
            if name is None:
                result = R.MAV_RESULT_DENIED
            else:
                us = prm[1]
                self.rates[name] = DEFAULT_RATES[name] if us == 0 else (0.0 if us < 0 else 1e6 / us)
                self.due[name] = t
                result = R.MAV_RESULT_ACCEPTED
        elif cmd == R.MAV_CMD_REQUEST_MESSAGE:
            mid = int(prm[0])
            if mid == R.MAVLINK_MSG_ID_AUTOPILOT_VERSION or (mid == PROTOCOL_VERSION_ID and _HAS_PROTOCOL_VERSION) or \
                    self._msg_name(mid) is not None:
                self.pending_once.append(self._msg_name(mid) or str(mid))
                result = R.MAV_RESULT_ACCEPTED
            else:
                result = R.MAV_RESULT_DENIED
        elif cmd == R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.pending_once.append(str(R.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
            result = R.MAV_RESULT_ACCEPTED
        self.ep.send(M.MAVLink_command_ack_message(cmd, result, 0, 0, src_sys, src_comp), t)

    def _msg_name(self, mid: int) -> str | None:
        for name in self.rates:
            if getattr(M, f"MAVLINK_MSG_ID_{name}", None) == mid:
                return name
        return None

    def _set_mode_custom(self, custom: int, t: int) -> int:
        name = modes.name_of(custom)
        if name.startswith("unknown") or name in ("mission", "acro", "manual", "stabilized"):
            return M.MAV_RESULT_UNSUPPORTED if name.startswith("unknown") else M.MAV_RESULT_DENIED
        if name == "offboard" and not self._offboard_fresh(t):
            return M.MAV_RESULT_TEMPORARILY_REJECTED  # PX4: stream setpoints before switching to offboard
        if name == "takeoff" and not self.armed:
            return M.MAV_RESULT_TEMPORARILY_REJECTED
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
        self.fc.reset()
        self.landed_t = None
        if on:
            self.target = [self.s["x"], self.s["y"], max(self.s["z"], 0.0)]
            self.target_yaw = self.s["yaw"]
        self._text(M.MAV_SEVERITY_INFO, "armed" if on else "disarmed")

    def _enter(self, mode: str, t: int, keep_target: bool = False) -> None:
        if not keep_target or self.target is None:
            self.target = [self.s["x"], self.s["y"], self.s["z"]]
            self.target_yaw = self.s["yaw"]
        if mode != self.mode:
            self.log(f"mode {self.mode} -> {mode}")
        self.mode = mode

    def _position_target(self, m: Any, t: int) -> None:
        if m.coordinate_frame not in (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_LOCAL_OFFSET_NED):
            return
        tm = m.type_mask
        pos = None if tm & 0b111 == 0b111 else enu_to_ned(m.x, m.y, m.z)  # NED -> ENU is the same swap
        vel = None if tm & 0b111000 == 0b111000 else enu_to_ned(m.vx, m.vy, m.vz)
        yaw = None if tm & (1 << 10) else wrap_pi(math.pi / 2 - m.yaw)
        yaw_rate = None if tm & (1 << 11) else -m.yaw_rate
        self.offboard = {"kind": "position", "pos": pos, "vel": vel, "yaw": yaw, "yaw_rate": yaw_rate,
                         "pos_mask": (not tm & 2, not tm & 1, not tm & 4)}  # ENU x is NED y
        self.offboard_t = t

    def _attitude_target(self, m: Any, t: int) -> None:
        tm = m.type_mask
        q = None if tm & (1 << 7) else quat_ned_to_enu(tuple(m.q))
        rates = None if (tm & 0b111) == 0b111 else flu_to_frd(m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate)
        thrust = None if tm & (1 << 6) else min(max(m.thrust, 0.0), 1.0) * self.fmu_params["thrust_max"]
        self.offboard = {"kind": "attitude", "q": q, "rates": rates, "thrust": thrust}
        self.offboard_t = t

    # -- supervision: failsafes, land detection, auto-disarm ---------------------------------------------
    def _supervise(self, t: int) -> None:
        s, ap = self.s, self.ap
        if self.gcs_seen_t is not None and not self.link_lost and t - self.gcs_seen_t > ap["COM_DL_LOSS_T"] * 1e9:
            self.link_lost = True
            if self.armed and not self.on_ground and ap["NAV_DLL_ACT"] >= 3:
                self._text(M.MAV_SEVERITY_CRITICAL, "failsafe: data link lost, landing")
                self._enter("land", t)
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
            if self.mode == "land" and self.landed_t is not None:
                limit = min(limit, 0.5) if limit >= 0 else limit
            if limit >= 0 and t - since > limit * 1e9 and self.mode != "takeoff":
                self._text(M.MAV_SEVERITY_INFO, "auto-disarmed on the ground")
                self._arm(False, t)
        if self.mode == "takeoff" and self.target is not None and abs(s["z"] - self.target[2]) < 0.05:
            self._enter("hold", t, keep_target=True)
        if self.mode == "rtl" and self.target is not None:
            if math.hypot(s["x"], s["y"]) < 0.3:
                self._enter("land", t)
        if not self.armed:
            self.landed_state = M.MAV_LANDED_STATE_ON_GROUND
        elif self.mode == "takeoff":
            self.landed_state = M.MAV_LANDED_STATE_TAKEOFF
        elif self.mode == "land" and not self.on_ground:
            self.landed_state = M.MAV_LANDED_STATE_LANDING
        else:
            self.landed_state = M.MAV_LANDED_STATE_ON_GROUND if self.on_ground else M.MAV_LANDED_STATE_IN_AIR

    # -- control -------------------------------------------------------------------------------------
    def _control(self, t: int, dt: float) -> tuple[float, float, float, float]:
        if not self.armed:
            return (0.0, 0.0, 0.0, 0.0)
        s, fc, ap = self.s, self.fc, self.ap
        pos = (s["x"], s["y"], s["z"])
        vel = (s["vx"], s["vy"], s["vz"])
        q = (s["qw"], s["qx"], s["qy"], s["qz"])
        yaw_sp = self.target_yaw
        mode = self.mode
        rate_ff = (0.0, 0.0, 0.0)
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
            if sp["pos"] is not None:
                vel_sp = fc.velocity_setpoint(pos, sp["pos"], vff, sp["pos_mask"])
            else:
                vel_sp = fc.limit_velocity(list(vff))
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
            if mode == "rtl":
                tgt = [0.0, 0.0, max(tgt[2], pos[2])]
            vel_sp = fc.velocity_setpoint(pos, tgt)
            if mode == "takeoff":
                vel_sp[2] = min(vel_sp[2], ap["MPC_TKO_SPEED"])
            elif mode == "land":
                vel_sp[2] = -ap["MPC_LAND_SPEED"]
        thrust, q_sp = fc.thrust_and_attitude(vel, vel_sp, yaw_sp, dt, integrate=not self.on_ground)
        p, qq, r = fc.rates(q, q_sp, rate_ff)
        return (thrust, p, qq, r)

    # -- telemetry -----------------------------------------------------------------------------------
    def _telemetry(self, t: int) -> None:
        once, self.pending_once = self.pending_once, []
        for name in once:
            self._send_stream(name, t)
        for name, hz in self.rates.items():
            if hz <= 0:
                continue
            if t >= self.due[name]:
                step = int(round(1e9 / hz))
                self.due[name] = self.due[name] + step if self.due[name] + step > t else t + step
                self._send_stream(name, t)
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
                       M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
            c = self.ep.counts
            errors = c["bad_crc"] + c["bad_prefix"] + c["bad_length"] + c["truncated"] + c["bad_signature"]
            current = int(self.cmd[0] * 200) if self.armed else 50  # cA, a plausible figure
            ep.send(M.MAVLink_sys_status_message(sensors, sensors, sensors, 150, 16200, current, 90, 0,
                                                 min(errors, 65535), 0, 0, 0, 0), t)
        elif name == "EXTENDED_SYS_STATE":
            ep.send(M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, self.landed_state), t)
        elif name == "HOME_POSITION":
            ep.send(M.MAVLink_home_position_message(int(round(p.home_lat * 1e7)), int(round(p.home_lon * 1e7)),
                                                    int(round(p.home_alt * 1000)), 0.0, 0.0, 0.0,
                                                    [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, t // 1000), t)
        elif name == str(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION):
            caps = (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT |
                    M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET |
                    M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)
            ep.send(M.MAVLink_autopilot_version_message(
                caps, (1 << 24) | (15 << 16) | (0 << 8) | 255, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                0x1209, 0x5741, 0x48494C5833440001 & 0xFFFFFFFFFFFFFFFF, [0] * 18), t)
        elif name == str(PROTOCOL_VERSION_ID) and _HAS_PROTOCOL_VERSION:
            ep.send(M.MAVLink_protocol_version_message(200, 100, 200, [0] * 8, [0] * 8), t)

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
        fmu = getattr(self, "fmu", None)
        if fmu is not None:
            try:
                fmu.close()
            except Exception:
                pass


def _i16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))
