"""The emulated PX4 autopilot's state machine and flight control, apart from any protocol: arming, flight
modes (and the mode a disarm returns to), the failsafes (data link, offboard setpoints), land detection and
auto-disarm, and, every step, the setpoint of the current mode flown by the cascade of
:class:`drivers.mavlink.autopilot.FlightControl` into rate and thrust commands.

Positions are world ENU metres from home, attitudes FLU -> ENU; the MAVLink server
(:mod:`drivers.mavlink.server`) converts from the wire, :mod:`drivers.mavlink.navigator` flies missions.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from pymavlink.dialects.v20 import common as M

from . import modes
from .autopilot import FlightControl
from .frames import wrap_pi
from .params import ParamStore

#: NAV_DLL_ACT -> what the data-link failsafe does
DLL_ACTIONS = {0: None, 1: "hold", 2: "rtl", 3: "land", 5: "terminate", 6: "terminate"}
_DLL_VERBS = {"hold": "holding", "rtl": "returning", "land": "landing", "terminate": "terminating"}
#: Modes a disarm does not stay in: it returns to the last mode selected before them (PX4's UserModeIntention:
#: modes that prevent arming -- return, land -- and, since PX4 PR 25735, takeoff, so that the next arm after a
#: kill or a landing during a takeoff does not take off at once).
NOT_AFTER_DISARM = frozenset({"takeoff", "land", "rtl"})
#: Return mode: the climb to RTL_RETURN_ALT (and the descent to RTL_DESCEND_ALT) counts as done this close to
#: it (PX4's NAV_MC_ALT_RAD default).
RTL_ALT_RADIUS = 0.8
#: Return mode's phases, as PX4's (home return type): climb where it is, fly home, descend over home, hover
#: RTL_LAND_DELAY, land. The flight mode stays RETURN throughout, as on PX4.
RTL_PHASES = ("climb", "return", "descend", "loiter", "land")
#: Modes that need a stick (RC or MANUAL_CONTROL), which is not emulated.
MANUAL_MODES = ("acro", "manual", "stabilized", "altitude", "position")
_ZERO = (0.0, 0.0, 0.0)


class Autopilot:
    """Modes, failsafes and flight control of a rate-commanded quadrotor.

    Each step: :meth:`observe` the plant's state, :meth:`supervise`, then :meth:`control` for the commands.
    ``say(severity, text)`` tells the ground station (STATUSTEXT) and the log; ``log(text)`` the log only.
    """

    def __init__(self, ap: ParamStore, thrust_max: float, mode: str, missions: Any,
                 say: Callable[[int, str], None], log: Callable[[str], None]):
        self.ap = ap
        self.thrust_max = thrust_max
        self.missions = missions
        self.say, self.log = say, log
        self.fc = FlightControl(ap.values, thrust_max)  # the live values, read every step
        self.armed = False
        self.mode = modes.ALIASES.get(mode, mode)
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
        self.mission_state = M.MISSION_STATE_NO_MISSION
        self.item_started: int | None = None  # when the current mission item's hold began
        self.descending = False  # a mission's land item
        self.rtl_phase = "land"  # return mode's phase (RTL_PHASES)
        self.rtl_loiter_t = 0  # when the hover over home at RTL_DESCEND_ALT began
        self.s: dict[str, float] = {}
        self.on_ground = True

    def observe(self, state: dict[str, float], on_ground: bool) -> None:
        self.s = state
        self.on_ground = on_ground

    @property
    def flying(self) -> bool:
        return self.armed and not self.on_ground

    # -- arming and modes ------------------------------------------------------------------------------
    def arm_command(self, want: bool, force: bool, t: int) -> int:
        """ARM_DISARM: state changes only on the ground, unless forced."""
        if self.armed == want:
            return M.MAV_RESULT_ACCEPTED
        if self.on_ground or force:
            self.arm(want, t)
            return M.MAV_RESULT_ACCEPTED
        return M.MAV_RESULT_DENIED

    def arm(self, on: bool, t: int) -> None:
        self.armed = on
        self.armed_t = t
        self.descending = False
        self.fc.reset()
        self.landed_t = None
        if on and self.mode != "takeoff":
            self.target = [self.s["x"], self.s["y"], max(self.s["z"], 0.0)]
            self.target_yaw = self.s["yaw"]
            self.item_started = None  # armed in MISSION mode: its current item starts now
        self.say(M.MAV_SEVERITY_INFO, "armed" if on else "disarmed")
        if not on and self.mode != self.mode_after_disarm:
            self.enter(self.mode_after_disarm, t)

    def terminate(self, t: int) -> None:
        """Flight termination / kill: motors off wherever the vehicle is."""
        if self.armed:
            self.say(M.MAV_SEVERITY_CRITICAL, "flight termination: motors off")
            self.arm(False, t)

    def enter(self, mode: str, t: int, keep_target: bool = False) -> None:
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
        if mode == "rtl" and self.mode != "rtl":
            # PX4: climb to RTL_RETURN_ALT where it is (if lower), fly home at that altitude, descend, land
            # (landed, PX4 does not return: it lands where it is)
            self.rtl_phase = "land" if self.on_ground else "climb"
            if not self.on_ground:
                self.target = [self.s["x"], self.s["y"], max(self.s["z"], self.ap["RTL_RETURN_ALT"])]
        self.mode = mode

    def set_mode(self, name: str, t: int) -> int:
        """A mode requested by name (a PX4 mode's): the MAV_RESULT."""
        if name in MANUAL_MODES:
            return M.MAV_RESULT_DENIED
        if name == "offboard" and not self.offboard_fresh(t):
            return M.MAV_RESULT_TEMPORARILY_REJECTED  # PX4: stream setpoints before switching to offboard
        if name == "mission":
            return self._start_mission(t)
        if name == "takeoff":
            self.target = [self.s["x"], self.s["y"], self.ap["MIS_TAKEOFF_ALT"]]
            self.target_yaw = self.s["yaw"]
            self.enter("takeoff", t, keep_target=True)
        else:
            self.enter(name, t)
        return M.MAV_RESULT_ACCEPTED

    def _start_mission(self, t: int) -> int:
        if not self.missions.items:
            self.say(M.MAV_SEVERITY_CRITICAL, "mode mission refused: no mission")
            return M.MAV_RESULT_DENIED
        if self.mode != "mission":
            if self.mission_state == M.MISSION_STATE_COMPLETE:
                self.missions.current = 0
            self.item_started = None
            self.descending = False
        self.enter("mission", t)
        self.mission_state = M.MISSION_STATE_ACTIVE
        self.missions.send_current(t, self.mission_state, True)
        return M.MAV_RESULT_ACCEPTED

    def takeoff(self, alt: float | None, yaw: float | None, t: int) -> None:
        """PX4: below home + MIS_TAKEOFF_ALT it climbs to that minimum ("Using minimum takeoff altitude"), no
        altitude (None) uses it too; ``yaw`` in compass degrees or None. Disarmed, the mode changes and arming
        then takes off."""
        minimum = self.ap["MIS_TAKEOFF_ALT"]
        if alt is None:
            alt = minimum
        elif alt < minimum:
            if alt < minimum - 0.1:
                self.say(M.MAV_SEVERITY_CRITICAL, f"Using minimum takeoff altitude: {minimum:.2f} m")
            alt = minimum
        if not self.on_ground and self.armed and self.s["z"] >= alt:
            alt = self.s["z"]
        self.target = [self.s["x"], self.s["y"], alt]
        self.target_yaw = self.s["yaw"] if yaw is None else wrap_pi(math.pi / 2 - math.radians(yaw))
        self.enter("takeoff", t, keep_target=True)

    def reposition(self, x: float, y: float, z: float, yaw: float | None, speed: float | None, t: int) -> None:
        """Fly to (x, y, z) ENU in hold mode; ``yaw`` in compass degrees, ``speed`` m/s (None: keep them)."""
        self.enter("hold", t)
        self.target = [x, y, z]
        if yaw is not None:
            self.target_yaw = wrap_pi(math.pi / 2 - math.radians(yaw))
        if speed is not None and speed > 0:
            self.speed = speed

    # -- inputs from the ground station ----------------------------------------------------------------
    def gcs_heartbeat(self, t: int) -> None:
        self.gcs_seen_t = t
        if self.link_lost:
            self.link_lost = False
            self.say(M.MAV_SEVERITY_INFO, "data link regained")

    def set_offboard(self, setpoint: dict[str, Any], t: int) -> None:
        self.offboard = setpoint
        self.offboard_t = t

    def offboard_fresh(self, t: int) -> bool:
        return self.offboard_t is not None and t - self.offboard_t <= self.ap["COM_OF_LOSS_T"] * 1e9

    # -- supervision: failsafes, land detection, auto-disarm -------------------------------------------
    def supervise(self, t: int) -> None:
        self._data_link(t)
        if self.mode == "offboard" and not self.offboard_fresh(t):
            self.say(M.MAV_SEVERITY_WARNING, "failsafe: offboard setpoints lost, holding position")
            self.enter("hold", t)
        self._land_detect(t)
        self._progress(t)
        self.landed_state = self._landed_state()

    def _data_link(self, t: int) -> None:
        ap = self.ap.values
        if self.gcs_seen_t is None or self.link_lost or t - self.gcs_seen_t <= ap["COM_DL_LOSS_T"] * 1e9:
            return
        self.link_lost = True
        action = DLL_ACTIONS.get(int(ap["NAV_DLL_ACT"]))
        if not (self.armed and not self.on_ground and action is not None):
            self.say(M.MAV_SEVERITY_WARNING, "data link lost")
            return
        self.say(M.MAV_SEVERITY_CRITICAL, f"failsafe: data link lost, {_DLL_VERBS[action]}")
        if action == "terminate":
            self.terminate(t)
        else:
            self.enter(action, t)

    def _land_detect(self, t: int) -> None:
        ap = self.ap.values
        if self.armed and not self.on_ground:
            self.in_air = True
            self.landed_t = None
        if not (self.armed and self.on_ground):
            return
        if self.in_air:  # touched down
            self.in_air = False
            self.landed_t = t
        limit = ap["COM_DISARM_LAND"] if self.landed_t is not None else ap["COM_DISARM_PRFLT"]
        since = self.landed_t if self.landed_t is not None else self.armed_t
        if (self.landing or self.descending) and self.landed_t is not None:
            limit = min(limit, 0.5) if limit >= 0 else limit
        if limit >= 0 and t - since > limit * 1e9 and self.mode != "takeoff":
            self.say(M.MAV_SEVERITY_INFO, "auto-disarmed on the ground")
            self.arm(False, t)

    def _progress(self, t: int) -> None:
        """Takeoff ends in hold at its altitude; return climbs, flies home, then lands."""
        s = self.s
        if self.mode == "takeoff" and self.target is not None and abs(s["z"] - self.target[2]) < 0.05:
            self.enter("hold", t, keep_target=True)
        if self.mode == "rtl" and self.target is not None:
            self._return(t)

    def _return(self, t: int) -> None:
        """Return mode's next phase when this one is done (PX4's RTL: home return type)."""
        s, ap, phase = self.s, self.ap.values, self.rtl_phase
        if phase == "climb" and s["z"] >= self.target[2] - RTL_ALT_RADIUS:
            self.rtl_phase = "return"  # at the return altitude: now home at it
            self.target = [0.0, 0.0, self.target[2]]
        elif phase == "return" and math.hypot(s["x"], s["y"]) < 0.3:
            # over home: down to RTL_DESCEND_ALT if higher (PX4: min(home + RTL_DESCEND_ALT, return altitude))
            self.rtl_phase = "descend"
            self.target = [0.0, 0.0, min(ap["RTL_DESCEND_ALT"], self.target[2])]
        elif phase == "descend" and s["z"] <= self.target[2] + RTL_ALT_RADIUS:
            self.rtl_phase, self.rtl_loiter_t = "loiter", t
            if ap["RTL_LAND_DELAY"] < 0:
                self.say(M.MAV_SEVERITY_INFO,
                         f"RTL: hovering at {self.target[2]:.1f} m, not landing (RTL_LAND_DELAY -1)")
        if self.rtl_phase == "loiter" and 0 <= ap["RTL_LAND_DELAY"] and \
                t - self.rtl_loiter_t >= ap["RTL_LAND_DELAY"] * 1e9:
            self.rtl_phase = "land"
            self.log("RTL: landing")

    @property
    def landing(self) -> bool:
        """Descending to land: land mode, a mission's land item, return mode's last phase."""
        return self.mode == "land" or (self.mode == "mission" and self.descending) or \
            (self.mode == "rtl" and self.rtl_phase == "land")

    def _landed_state(self) -> int:
        if not self.armed:
            return M.MAV_LANDED_STATE_ON_GROUND
        if self.mode == "takeoff":
            return M.MAV_LANDED_STATE_TAKEOFF
        if (self.landing or self.descending) and not self.on_ground:
            return M.MAV_LANDED_STATE_LANDING
        return M.MAV_LANDED_STATE_ON_GROUND if self.on_ground else M.MAV_LANDED_STATE_IN_AIR

    # -- flight control ----------------------------------------------------------------------------------
    def control(self, t: int, dt: float) -> tuple[float, float, float, float]:
        """The commands (thrust N, body rates FLU rad/s) for the current mode's setpoint."""
        if not self.armed:
            return (0.0, 0.0, 0.0, 0.0)
        s, fc = self.s, self.fc
        q = (s["qw"], s["qx"], s["qy"], s["qz"])
        sp = self.offboard if self.mode == "offboard" else None
        if sp is not None and sp["kind"] == "attitude":
            return self._attitude_command(sp, q)
        vel = (s["vx"], s["vy"], s["vz"])
        if sp is not None:
            vel_sp, acc_ff, yaw_sp, rate_ff = self._offboard_velocity(sp, (s["x"], s["y"], s["z"]), vel)
        else:
            vel_sp, acc_ff, yaw_sp, rate_ff = self._auto_velocity((s["x"], s["y"], s["z"])), _ZERO, \
                self.target_yaw, _ZERO
        thrust, q_sp = fc.thrust_and_attitude(vel, vel_sp, yaw_sp, dt, acc_ff, integrate=not self.on_ground)
        p, qq, r = fc.rates(q, q_sp, rate_ff)
        return (thrust, p, qq, r)

    def _attitude_command(self, sp: dict[str, Any], q) -> tuple[float, float, float, float]:
        """Offboard SET_ATTITUDE_TARGET: an attitude (or body rates) and a thrust."""
        thrust = sp["thrust"] if sp["thrust"] is not None else self.ap.values["MPC_THR_HOVER"] * self.thrust_max
        if sp["q"] is None:
            rates = sp["rates"] or _ZERO
        else:
            rates = self.fc.rates(q, sp["q"], sp["rates"] or _ZERO)
        return (thrust, *rates)

    def _offboard_velocity(self, sp: dict[str, Any], pos, vel):
        """Offboard position/velocity/acceleration: (velocity setpoint, acceleration and yaw-rate feed-forward,
        yaw setpoint)."""
        vff = sp["vel"] or _ZERO
        acc_ff = sp["acc"] or _ZERO
        if sp["pos"] is not None:
            vel_sp = self.fc.velocity_setpoint(pos, sp["pos"], vff, sp["pos_mask"])
        elif sp["vel"] is not None:
            vel_sp = self.fc.limit_velocity(list(vff))
        elif sp["acc"] is not None:
            vel_sp = list(vel)  # acceleration alone: no velocity feedback, as PX4
        else:
            vel_sp = [0.0, 0.0, 0.0]  # yaw alone: hold still
        yaw_sp, rate_ff = self.target_yaw, _ZERO
        if sp["yaw"] is not None:
            yaw_sp = self.target_yaw = sp["yaw"]
        elif sp["yaw_rate"] is not None:
            rate_ff = (0.0, 0.0, sp["yaw_rate"])
            yaw_sp = self.s["yaw"]
            self.target_yaw = yaw_sp
        return vel_sp, acc_ff, yaw_sp, rate_ff

    def _auto_velocity(self, pos) -> list[float]:
        """The automatic modes (hold, takeoff, land, return, mission): toward the target, limited by mode."""
        ap, mode = self.ap.values, self.mode
        if self.target is None:
            self.target = [pos[0], pos[1], pos[2]]
        tgt = self.target
        vel_sp = self.fc.velocity_setpoint(pos, tgt)
        if mode in ("mission", "hold") and self.speed is not None:
            h = math.hypot(vel_sp[0], vel_sp[1])
            limit = min(self.speed if mode == "hold" else self.speed or ap["MPC_XY_CRUISE"], ap["MPC_XY_VEL_MAX"])
            if h > limit:
                vel_sp[0], vel_sp[1] = vel_sp[0] * limit / h, vel_sp[1] * limit / h
        if mode == "takeoff":
            vel_sp[2] = min(vel_sp[2], ap["MPC_TKO_SPEED"])
        if self.landing:
            vel_sp[2] = -ap["MPC_LAND_SPEED"]
        return vel_sp
