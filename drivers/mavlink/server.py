"""The emulated vehicle's MAVLink server: every message a ground station or companion sends it, dispatched to
what answers it -- heartbeats (the data link), commands (:mod:`drivers.mavlink.commands`), SET_MODE, the
parameter protocol over the autopilot's parameters (:mod:`drivers.mavlink.params`), the mission protocol
(:mod:`drivers.mavlink.mission`) and offboard setpoints (:mod:`drivers.mavlink.setpoints`) -- and the
STATUSTEXT it says back.

Every field from the wire is checked (:mod:`drivers.mavlink.wire`): what cannot be acted on is ignored or
refused with its MAV_RESULT and counted in ``rejected``, what cannot be read in ``unhandled``; never fatal.
"""

from __future__ import annotations

from typing import Any, Callable

from pymavlink.dialects.v20 import common as M

from .commands import Commands
from .params import ParamError, ParamStore
from .pilot import Autopilot
from .setpoints import SetpointReader
from .wire import Rejected, check_enums

#: The mission protocol's messages (handled by :class:`drivers.mavlink.mission.MissionServer`).
ACCEPTED_MISSION = (M.MAVLINK_MSG_ID_MISSION_COUNT, M.MAVLINK_MSG_ID_MISSION_ITEM_INT, M.MAVLINK_MSG_ID_MISSION_ITEM,
                    M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST, M.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
                    M.MAVLINK_MSG_ID_MISSION_REQUEST, M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL,
                    M.MAVLINK_MSG_ID_MISSION_SET_CURRENT, M.MAVLINK_MSG_ID_MISSION_ACK)
_COMMANDS = (M.MAVLINK_MSG_ID_COMMAND_LONG, M.MAVLINK_MSG_ID_COMMAND_INT)


def _param_name(pid: Any) -> str:
    name = pid.decode(errors="replace") if isinstance(pid, bytes) else str(pid)
    return name.rstrip("\x00")


class StatusText:
    """What the vehicle says to the ground station (STATUSTEXT, sent at the end of the step) and logs; refusals
    are counted by kind and said at most once a second, so a flood of bad messages floods neither."""

    def __init__(self, log: Callable[[str, str], None]):
        self.log = log
        self.queue: list[tuple[int, str]] = []
        self.refusals: dict[str, list] = {}  # what was refused -> [how often, the first reason]
        self.reject_log_t: int | None = None

    def say(self, severity: int, text: str) -> None:
        self.queue.append((severity, text))
        self.log(text, "warning" if severity <= M.MAV_SEVERITY_WARNING else "info")

    def refused(self, what: str, reason: str, t: int) -> None:
        seen = self.refusals.setdefault(what, [0, reason])
        seen[0] += 1
        if self.reject_log_t is None or t - self.reject_log_t >= 1_000_000_000:
            self.reject_log_t = t
            self.log(f"{what}: {reason}", "warning")
            self.queue.append((M.MAV_SEVERITY_WARNING, reason))  # 50 characters: the reason first

    def flush(self, send: Callable[[Any, int], Any], t: int) -> None:
        for sev, text in self.drain():
            send(M.MAVLink_statustext_message(sev, text[:50].encode(), 0, 0), t)

    def drain(self) -> list[tuple[int, str]]:
        """What is to be said, oldest first; the queue is then empty."""
        queue, self.queue = self.queue, []
        return queue


class MavlinkServer:
    """Dispatches incoming messages for vehicle ``system_id``/``component_id``; ``ep`` is its endpoint."""

    def __init__(self, ep: Any, system_id: int, component_id: int, pilot: Autopilot, ap: ParamStore,
                 commands: Commands, setpoints: SetpointReader, missions: Any, text: StatusText):
        self.ep, self.system_id, self.component_id = ep, system_id, component_id
        self.pilot, self.ap, self.commands, self.setpoints, self.missions, self.text = \
            pilot, ap, commands, setpoints, missions, text
        self.handlers = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            M.MAVLINK_MSG_ID_COMMAND_LONG: self._for_me_only(commands.command_long),
            M.MAVLINK_MSG_ID_COMMAND_INT: self._for_me_only(commands.command_int),
            M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: self._for_me_only(self._position_target),
            M.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT: self._for_me_only(self._global_target),
            M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: self._for_me_only(self._attitude_target),
            M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: self._for_me_only(self._param_list),
            M.MAVLINK_MSG_ID_PARAM_REQUEST_READ: self._for_me_only(self._param_read),
            M.MAVLINK_MSG_ID_PARAM_SET: self._for_me_only(self._param_set),
            M.MAVLINK_MSG_ID_SET_MODE: self._set_mode,
            **{mid: self._for_me_only(missions.handle) for mid in ACCEPTED_MISSION},
        }

    def receive(self, m: Any, t: int) -> None:
        """One message: handled, refused for its contents (counted in ``rejected``), or not understood
        (counted in ``unhandled``) — never fatal to the vehicle."""
        handler = self.handlers.get(m.get_msgId())
        if handler is None:
            return  # a message a PX4 autopilot ignores too (another GCS's telemetry, TIMESYNC ...)
        counts = self.ep.counts
        before = self.missions.rejects
        try:
            if m.get_msgId() not in ACCEPTED_MISSION:  # (the mission protocol answers each bad field itself)
                check_enums(m)
            handler(m, t)
        except Rejected as exc:
            counts["rejected"] += 1
            self.text.refused(f"{m.get_type()} refused", str(exc), t)
            if m.get_msgId() in _COMMANDS and self._for_me(m):
                self.ep.send(M.MAVLink_command_ack_message(m.command, exc.result, 0, 0, m.get_srcSystem(),
                                                           m.get_srcComponent()), t)
        except (AttributeError, TypeError, ValueError, KeyError, IndexError, OverflowError) as exc:
            counts["unhandled"] += 1
            self.text.refused(f"{m.get_type()} not understood", str(exc), t)
        counts["rejected"] += self.missions.rejects - before

    def _for_me(self, m: Any) -> bool:
        ts = getattr(m, "target_system", 0)
        tc = getattr(m, "target_component", 0)
        return ts in (0, self.system_id) and tc in (0, self.component_id)

    def _for_me_only(self, handler: Callable[[Any, int], Any]) -> Callable[[Any, int], None]:
        """``handler`` for messages addressed to this vehicle (or to all); the others are not for it."""
        def handle(m: Any, t: int) -> None:
            if self._for_me(m):
                handler(m, t)
        return handle

    # -- link and modes --------------------------------------------------------------------------------
    def _heartbeat(self, m: Any, t: int) -> None:
        if m.type == M.MAV_TYPE_GCS or m.get_srcSystem() != self.system_id:
            self.pilot.gcs_heartbeat(t)

    def _set_mode(self, m: Any, t: int) -> None:
        if m.target_system == self.system_id:
            if not m.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                raise Rejected(f"base_mode {m.base_mode} without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED")
            self.commands.set_mode_custom(m.custom_mode, t)

    # -- offboard setpoints ----------------------------------------------------------------------------
    def _position_target(self, m: Any, t: int) -> None:
        self.pilot.set_offboard(self.setpoints.local(m, self.pilot.s), t)

    def _global_target(self, m: Any, t: int) -> None:
        self.pilot.set_offboard(self.setpoints.global_int(m, self.pilot.s), t)

    def _attitude_target(self, m: Any, t: int) -> None:
        self.pilot.set_offboard(self.setpoints.attitude(m), t)

    # -- parameters ------------------------------------------------------------------------------------
    def _param_list(self, m: Any, t: int) -> None:
        for i in range(len(self.ap)):
            self._send_param(i, t)

    def _param_read(self, m: Any, t: int) -> None:
        i = m.param_index if m.param_index >= 0 else self.ap.index(_param_name(m.param_id))
        if not 0 <= i < len(self.ap):
            raise Rejected(f"no parameter {_param_name(m.param_id)!r} (index {m.param_index})")
        self._send_param(i, t)

    def _param_set(self, m: Any, t: int) -> None:
        name = _param_name(m.param_id)
        i = self.ap.index(name)
        if i < 0:
            raise Rejected(f"no parameter {name!r}")
        try:
            self.ap.set_from_wire(name, m.param_value, m.param_type)
        except ParamError as exc:
            # The parameter protocol answers a refused set of a known parameter with the unchanged value, so
            # the client sees at once that it did not take (PX4 itself only logs it on its console, and the
            # client times out); the warning goes out once, as every refusal's.
            self._send_param(i, t)
            raise Rejected(str(exc)) from None
        self._send_param(i, t)

    def _send_param(self, i: int, t: int) -> None:
        name = self.ap.names[i]
        value, ptype = self.ap.wire(name)
        self.ep.send(M.MAVLink_param_value_message(name.encode(), value, ptype, len(self.ap), i), t)
