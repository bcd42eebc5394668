"""``mavlink.server``: the emulated PX4 vehicle's MAVLink server as a node of its own -- parameters, commands,
the mission protocol and the telemetry streams over a ``mavlink`` device -- for an autopilot elsewhere on
the bus (``mavlink.autopilot``, :mod:`drivers.mavlink.autopilot_node`).

It answers a ground station as ``mavlink.x3d`` does, with the same parts (:mod:`drivers.mavlink.server`,
:mod:`.commands`, :mod:`.setpoints`, :mod:`.mission`, :mod:`.telemetry`), and passes on what the autopilot
acts on as the messages of :mod:`drivers.mavlink.topics`: outputs ``command`` (flight, mode and mission
commands, SET_MODE, MISSION_SET_CURRENT), ``setpoint`` (offboard, decoded and checked), ``mission`` (the list
after each upload or clear), ``param_set``, ``gcs_heartbeat`` and ``home``; inputs ``result`` (answered as
COMMAND_ACK), ``status``, ``params`` (the table it serves), ``mission_current``, ``mission_reached`` and
``text`` (STATUSTEXT). The telemetry's own commands (SET_MESSAGE_INTERVAL, REQUEST_MESSAGE, capabilities,
home) it answers itself. The streams read the vehicle's state from the plant's ports (:data:`STATE_PORTS`
and ``on_ground``, as the autopilot does) and the battery's draw from ``thrust`` (N, what the plant is
commanded). Parameter requests that come before the autopilot's first table wait for it.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as M

from hil.bus.schemas import Log, Scalar

from . import mission as mis
from .autopilot import DEFAULT_PARAMS, PARAM_CHOICES, PARAM_RANGES, PARAM_TYPES
from .commands import Commands
from .emulated import EmulatedVehicle, LinkParams, PlantState, stream_rates
from .params import ParamStore
from .schemas import MavlinkStats
from .sensors import Battery, Home
from .server import MavlinkServer, StatusText, _param_name
from .setpoints import SetpointReader
from .telemetry import Telemetry
from .topics import (TELEMETRY_COMMANDS, CommandResult, HomePosition, MissionCurrent, MissionList,
                     OffboardSetpoint, ParamSet, ParamTable, StatusText as StatusTextMsg, VehicleCommand,
                     VehicleStatus, item_message, setpoint_message)

_PARAM_MESSAGES = (M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST, M.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
                   M.MAVLINK_MSG_ID_PARAM_SET)
#: The ports from the autopilot: name -> schema.
DOWNLINK = {"status": VehicleStatus, "params": ParamTable, "result": CommandResult, "text": StatusTextMsg,
            "mission_reached": Scalar, "mission_current": MissionCurrent}


class PilotMirror:
    """The server's view of the autopilot: its last status, the vehicle's state from the plant, and where the
    setpoints and GCS heartbeats the server reads go (the autopilot's ports)."""

    def __init__(self, setpoint_out: Any, heartbeat_out: Any):
        self.setpoint_out, self.heartbeat_out = setpoint_out, heartbeat_out
        self.s: dict[str, float] = {}
        self.on_ground = True
        self.armed, self.mode, self.link_lost = False, "hold", False
        self.landed_state = M.MAV_LANDED_STATE_ON_GROUND
        self.mission_state = M.MISSION_STATE_NO_MISSION

    def update(self, st: VehicleStatus) -> None:
        self.armed, self.mode, self.link_lost = st.armed, st.mode, st.link_lost
        self.landed_state, self.mission_state = st.landed_state, st.mission_state

    def set_offboard(self, setpoint: dict[str, Any], t: int) -> None:
        self.setpoint_out.publish(setpoint_message(setpoint))

    def gcs_heartbeat(self, t: int) -> None:
        self.heartbeat_out.publish(value=1.0)


class ServerCommands(Commands):
    """The telemetry's commands answered here; the others passed on to the autopilot (``forward``)."""

    def __init__(self, forward: Any, *args: Any):
        super().__init__(*args)
        self.forward = forward

    def run(self, cmd: int, prm: list[float], frame: int | None, src_sys: int, src_comp: int, t: int) -> None:
        if cmd in TELEMETRY_COMMANDS:
            super().run(cmd, prm, frame, src_sys, src_comp, t)
            return
        self.forward.publish(VehicleCommand.of("command", cmd, prm, frame=-1 if frame is None else frame,
                                               source_system=src_sys, source_component=src_comp))

    def set_mode_custom(self, custom: int, t: int) -> int:
        """SET_MODE: the autopilot's (refused there if no PX4 mode; SET_MODE has no answer)."""
        self.forward.publish(VehicleCommand.of("set_mode", M.MAV_CMD_DO_SET_MODE, [custom]))
        return M.MAV_RESULT_ACCEPTED


class BusServer(MavlinkServer):
    """The MAVLink server with an autopilot on the bus: the parameter protocol over the autopilot's table
    (requests before it came wait for it), a parameter set passed on, MISSION_SET_CURRENT the autopilot's."""

    def __init__(self, param_set_out: Any, forward: Any, *args: Any):
        super().__init__(*args)
        self.param_set_out, self.forward = param_set_out, forward
        self.backlog: list[Any] | None = []  # param messages before the first table (None: it came)
        self.handlers[M.MAVLINK_MSG_ID_MISSION_SET_CURRENT] = self._for_me_only(self._mission_set_current)

    def receive(self, m: Any, t: int) -> None:
        if self.backlog is not None and m.get_msgId() in _PARAM_MESSAGES:
            self.backlog.append(m)
            return
        super().receive(m, t)

    def table(self, tab: ParamTable, t: int) -> None:
        """The autopilot's parameters; the requests that waited for them answered now."""
        self.ap.values.update(zip(tab.names, tab.values))
        backlog, self.backlog = self.backlog or [], None
        for m in backlog:
            self.receive(m, t)

    def _param_set(self, m: Any, t: int) -> None:
        super()._param_set(m, t)
        name = _param_name(m.param_id)
        self.param_set_out.publish(name=name, value=self.ap[name])

    def _mission_set_current(self, m: Any, t: int) -> None:
        self.forward.publish(VehicleCommand.of("mission_current", 0, [m.seq]))


class MavlinkServerNode(EmulatedVehicle):
    """The emulated vehicle's MAVLink server, its autopilot on the bus."""

    Params = LinkParams

    def setup(self) -> None:
        self._setup_link()
        self.plant = PlantState(self)
        self.thrust_in = self.input("thrust", unit="N")
        self.downlink = {n: self.input(n, schema) for n, schema in DOWNLINK.items()}
        self.command_out = self.output("command", VehicleCommand)
        self.setpoint_out = self.output("setpoint", OffboardSetpoint)
        self.mission_out = self.output("mission", MissionList)
        self.param_set_out = self.output("param_set", ParamSet)
        self.heartbeat_out = self.output("gcs_heartbeat")
        self.home_out = self.output("home", HomePosition)
        self.output("log", Log)  # declared up front so every layout records it
        self.ap = ParamStore(DEFAULT_PARAMS, PARAM_TYPES, PARAM_CHOICES, PARAM_RANGES)  # the autopilot's, mirrored
        self.rates = stream_rates(self.name, self.params.rates)
        self.stats_out = self.output("stats", MavlinkStats)

    def start(self, t_ns: int) -> None:
        """The parts, wired: the server and the telemetry over the endpoint, the autopilot on the ports."""
        p, ep = self.params, self.ep
        self.home = Home(p.home_lat, p.home_lon, p.home_alt)
        text = self.text = StatusText(self.log)
        self.missions = mis.MissionServer(lambda msg, t: self.ep.send(msg, t), text.say, self._mission_changed)
        self.pilot = PilotMirror(self.setpoint_out, self.heartbeat_out)
        self.battery = Battery()
        self.telemetry = Telemetry(ep.send, ep.counts, self.pilot, self.battery, self.home, self.missions,
                                   self.rates, t_ns, ep.send_fields)
        commands = ServerCommands(self.command_out, self.pilot, self.telemetry, self.missions, self.home, ep.send,
                                  text.refused, ep.counts)
        self.server = BusServer(self.param_set_out, self.command_out, ep, self.system_id, p.component_id,
                                self.pilot, self.ap, commands, SetpointReader(self.ap, self.home, 1.0),
                                self.missions, text)
        self.next_stats = 0
        self.last_t: int | None = None
        if self.virtual and p.mirrors:
            self.log("mirrors are ignored in virtual time (they would break determinism)", "warning")

    def _mission_changed(self) -> None:
        self.mission_out.publish(MissionList(items=[item_message(it) for it in self.missions.items]))

    def _step(self, t_ns: int) -> None:
        pilot = self.pilot
        pilot.s, pilot.on_ground = self.plant.read()
        dt = (t_ns - self.last_t) / 1e9 if self.last_t is not None else 0.0
        if self.last_t is None:
            self.home_out.publish(lat=self.home.lat, lon=self.home.lon, alt=self.home.alt)
        self.last_t = t_ns
        self._downlink(t_ns)
        if not self.virtual:
            self.ep.poll()
        for msg in self.ep.take(t_ns):
            self.server.receive(msg, t_ns)
        self.missions.poll(t_ns)
        thrust = self.thrust_in.msg.value if self.thrust_in.msg is not None else 0.0
        self.battery.update(thrust, pilot.armed, dt)
        self.telemetry.tick(t_ns)
        if self.text.queue:
            self.text.flush(self.ep.send, t_ns)
        if t_ns >= self.next_stats:
            self.next_stats = t_ns + 1_000_000_000
            self.stats_out.publish(self.ep.stats())

    def _downlink(self, t: int) -> None:
        """What the autopilot published since the last step."""
        down, ep, counts = self.downlink, self.ep, self.ep.counts
        for _, st in down["status"].samples:
            self.pilot.update(st)
        for _, tab in down["params"].samples:
            self.server.table(tab, t)
        for _, r in down["result"].samples:
            counts["rejected"] += r.rejected
            if r.reason:
                self.text.refused(r.what, r.reason, t)
            if r.kind == "command":
                counts["unhandled"] += r.result == M.MAV_RESULT_UNSUPPORTED
                ep.send(M.MAVLink_command_ack_message(r.command, r.result, 0, 0, r.target_system,
                                                      r.target_component), t)
        for _, seq in down["mission_reached"].samples:
            ep.send(M.MAVLink_mission_item_reached_message(int(seq.value)), t)
        for _, mc in down["mission_current"].samples:
            self.missions.current = mc.seq
            self.missions.send_current(t, mc.state, mc.mission_mode)
        for _, said in down["text"].samples:
            self.text.queue.append((said.severity, said.text))  # (the autopilot logged it)
