"""``mavlink.autopilot``: the emulated PX4 autopilot as a node of its own -- modes, failsafes, missions and
flight control -- between its plant and its MAVLink server on the bus.

It reads the vehicle's state from input ports (the x3d FMU's outputs, world ENU / body FLU, SI: ``x y z vx vy
vz roll pitch yaw qw qx qy qz p q r ax ay az gx gy gz`` and ``on_ground``) and publishes its commands
``thrust`` (N) and ``p_cmd q_cmd r_cmd`` (rad/s, FLU), as the X3D controllers of the paper (``frame: enu``)
publish them, so any of those can take the place of its flight control on the same ports. What a ground
station asks for comes from ``mavlink.server`` (:mod:`drivers.mavlink.server_node`) on the ports of
:mod:`drivers.mavlink.topics` -- ``command``, ``setpoint``, ``mission``, ``param_set``, ``gcs_heartbeat``,
``home`` -- and what it did goes back on ``result``, ``status``, ``params``, ``mission_current``,
``mission_reached`` (the item's number) and ``text``.
``armed`` (0/1 each step) and ``log`` as the other emulated vehicles.

The parts are the in-process vehicle's (:mod:`drivers.mavlink.emulated`): :class:`~drivers.mavlink.pilot.Autopilot`,
:class:`~drivers.mavlink.navigator.Navigator` and :class:`~drivers.mavlink.commands.Commands` (the commands
that fly; the telemetry's are the server's). The autopilot owns its parameters (``autopilot:`` overrides,
the airframe's ``thrust_max`` and ``hover_thrust``); the server serves them from the ``params`` it publishes.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as M

from hil.bus.schemas import Log, Scalar
from hil.node import Node, NodeError, Params

from .autopilot import airframe_params
from .commands import Commands
from .mission import MissionCursor
from .emulated import COMMAND_PORTS, LinkParams, PlantState
from .navigator import Navigator
from .params import ParamError
from .pilot import Autopilot
from .sensors import Home
from .server import StatusText
from .topics import (TELEMETRY_COMMANDS, CommandResult, HomePosition, MissionCurrent, MissionList,
                     OffboardSetpoint, ParamSet, ParamTable, StatusText as StatusTextMsg, VehicleCommand,
                     VehicleStatus, item_of, setpoint_dict)
from .wire import Rejected

#: The ports from the server, in the order each step reads them (home and parameters before what uses them,
#: setpoints before a command to switch to offboard).
UPLINK = (("home", HomePosition), ("param_set", ParamSet), ("mission", MissionList),
          ("setpoint", OffboardSetpoint), ("gcs_heartbeat", Scalar), ("command", VehicleCommand))


class AutopilotParams(Params):
    #: Autopilot parameter overrides (PX4 names, see ``drivers.mavlink.autopilot.DEFAULT_PARAMS``).
    autopilot: dict[str, float] = {}
    #: Initial flight mode.
    mode: str = "hold"
    #: The airframe: thrust at full throttle and in hover (N); the x3d FMU's defaults (m·g = 0.54 · 9.807).
    thrust_max: float = 10.59
    hover_thrust: float = 5.29578


class MissionMirror(MissionCursor):
    """The autopilot's copy of the server's mission list and the authority on its current item: what the
    server must tell the ground station goes out as a :class:`~drivers.mavlink.topics.MissionCurrent`."""

    def __init__(self, publish, publish_reached, say):
        self.publish, self.publish_reached, self.text = publish, publish_reached, say
        self.items: list[Any] = []
        self.current = 0

    def _announce_current(self, state: int, in_mission_mode: bool, t: int) -> None:
        self.publish(seq=self.current, total=len(self.items), state=state, mission_mode=in_mission_mode)

    def item_reached(self, msg: Any, t: int) -> None:
        """The navigator's MISSION_ITEM_REACHED, for the server to send."""
        self.publish_reached(value=msg.seq)


class AutopilotCommands(Commands):
    """The commands that fly, answered on the bus: :meth:`answer` is the CommandResult of a VehicleCommand."""

    def __init__(self, pilot: Autopilot, missions: MissionMirror, home: Home):
        self.refusal: tuple[str, str] | None = None
        super().__init__(pilot, None, missions, home, self._no_send, self._refused,
                         {"rejected": 0, "unhandled": 0})
        for cmd in TELEMETRY_COMMANDS:  # (the server's: it has the streams)
            del self.actions[cmd]

    def _no_send(self, msg: Any, t: int) -> None:  # (the server answers)
        raise AssertionError("the autopilot sends nothing on a link")

    def _refused(self, what: str, reason: str, t: int) -> None:
        self.refusal = (what, reason)

    def answer(self, c: VehicleCommand, t: int) -> CommandResult:
        self.refusal, rejected = None, self.counts["rejected"]
        result = M.MAV_RESULT_ACCEPTED
        if c.kind == "command":
            result = self.result(c.command, c.values, c.frame if c.frame >= 0 else None, t)
        elif c.kind == "set_mode":
            try:
                self.set_mode_custom(int(c.values[0]), t)
            except Rejected as exc:
                self.counts["rejected"] += 1
                self.refusal = ("SET_MODE refused", str(exc))
        elif c.kind == "mission_current":
            if not self.missions.set_current(int(c.values[0])):
                self.counts["rejected"] += 1
            self.missions.send_current(t)
        what, reason = self.refusal or ("", "")
        return CommandResult(kind=c.kind, command=c.command, result=result, target_system=c.source_system,
                             target_component=c.source_component, rejected=self.counts["rejected"] > rejected,
                             what=what, reason=reason)


class AutopilotNode(Node):
    """Modes, failsafes, missions and flight control of the emulated PX4 autopilot, on the bus."""

    Params = AutopilotParams
    period = "5ms"

    def setup(self) -> None:
        p = self.params
        if not 0 < p.hover_thrust < p.thrust_max:
            raise NodeError(f"{self.name}: hover_thrust {p.hover_thrust} N must be between 0 and thrust_max "
                            f"{p.thrust_max} N")
        try:
            self.ap = airframe_params(p.hover_thrust, p.thrust_max, p.autopilot)
        except ValueError as exc:
            raise NodeError(f"{self.name}: {exc}") from None
        self.plant = PlantState(self)
        self.uplink = {n: self.input(n, schema) for n, schema in UPLINK}
        self.cmd_out = [self.output(n, unit=u) for n, u in COMMAND_PORTS]
        self.armed_out = self.output("armed")
        self.result_out = self.output("result", CommandResult)
        self.status_out = self.output("status", VehicleStatus)
        self.params_out = self.output("params", ParamTable)
        self.mission_out = self.output("mission_current", MissionCurrent)
        self.reached_out = self.output("mission_reached")
        self.text_out = self.output("text", StatusTextMsg)
        self.output("log", Log)  # declared up front so every layout records it

    def start(self, t_ns: int) -> None:
        p = self.params
        self.last_t: int | None = None
        d = LinkParams()  # PX4 SITL's home, until the server says where home is
        self.home = Home(d.home_lat, d.home_lon, d.home_alt)
        self.text = StatusText(self.log)
        self.missions = MissionMirror(self.mission_out.publish, self.reached_out.publish, self.text.say)
        self.pilot = Autopilot(self.ap, p.thrust_max, p.mode, self.missions, self.text.say, self.log)
        self.navigator = Navigator(self.pilot, self.missions, self.home, self.missions.item_reached)
        self.commands = AutopilotCommands(self.pilot, self.missions, self.home)
        self.said_status: VehicleStatus | None = None
        self.said_params: tuple[float, ...] | None = None

    def step(self, t_ns: int) -> None:
        pilot = self.pilot
        pilot.observe(*self.plant.read())
        dt = (t_ns - self.last_t) / 1e9 if self.last_t is not None else 0.0
        self.last_t = t_ns
        self._uplink(t_ns)
        pilot.supervise(t_ns)
        if pilot.mode == "mission" and pilot.armed:
            self.navigator.fly(t_ns)
        for port, value in zip(self.cmd_out, pilot.control(t_ns, dt)):
            port.publish(value=value)
        self.armed_out.publish(value=1.0 if pilot.armed else 0.0)
        self._report()

    def _uplink(self, t: int) -> None:
        """What the server passed on since the last step, port by port in :data:`UPLINK`'s order."""
        up = self.uplink
        for _, h in up["home"].samples:
            self.home.lat, self.home.lon, self.home.alt = h.lat, h.lon, h.alt
        for _, ps in up["param_set"].samples:
            try:
                self.ap.set(ps.name, ps.value)
            except (ParamError, KeyError) as exc:  # (the server checked it against the same table)
                self.log(f"parameter {ps.name}: {exc}", "warning")
        for _, ml in up["mission"].samples:
            self.missions.items = [item_of(it) for it in ml.items]
            self.missions.current = 0
            self.navigator.changed()
        for _, sp in up["setpoint"].samples:
            self.pilot.set_offboard(setpoint_dict(sp, self.params.thrust_max), t)
        if up["gcs_heartbeat"].fresh:
            self.pilot.gcs_heartbeat(t)
        for _, c in up["command"].samples:
            self.result_out.publish(self.commands.answer(c, t))

    def _report(self) -> None:
        """Status and parameters when they changed, and what the autopilot says."""
        pilot = self.pilot
        status = VehicleStatus(armed=pilot.armed, mode=pilot.mode, landed_state=pilot.landed_state,
                               mission_state=pilot.mission_state, link_lost=pilot.link_lost)
        if status != self.said_status:
            self.said_status = status
            self.status_out.publish(status)
        values = tuple(self.ap.values[n] for n in self.ap.names)
        if values != self.said_params:
            self.said_params = values
            self.params_out.publish(names=list(self.ap.names), values=list(values))
        for severity, text in self.text.drain():
            self.text_out.publish(severity=severity, text=text)
