"""The bus messages between the MAVLink server (``mavlink.server``) and the autopilot (``mavlink.autopilot``),
as PX4's uORB topics are between its ``mavlink`` module and commander / navigator: what the ground station
asked for goes to the autopilot decoded and checked (commands, offboard setpoints, the mission list,
parameter sets, GCS heartbeats, home), what the autopilot did comes back (command results, its status and
parameters, mission progress, what it says). Positions are ENU metres from home, attitudes FLU -> ENU, the
thrust of an attitude setpoint normalised (0..1) as on the wire: the autopilot scales it by its airframe.

Every message is an event, published when it happens (status and parameters when they change), so a
recording shows the exchange and a harness test feeds it by hand.
"""

from __future__ import annotations

from typing import Any, Literal

import msgspec
from pymavlink.dialects.v20 import common as M

from hil.bus.schemas import Message

from .mission import Item

#: What a VehicleCommand carries: a COMMAND_LONG / COMMAND_INT (``params`` are its seven, COMMAND_INT's x and
#: y scaled as COMMAND_LONG's param5 and param6), a SET_MODE message (``params[0]`` the PX4 custom mode) or a
#: MISSION_SET_CURRENT message (``params[0]`` the item). The last two are answered without a COMMAND_ACK.
Kind = Literal["command", "set_mode", "mission_current"]
#: The commands the telemetry answers: the server's own, never passed on (the autopilot calls them unsupported).
TELEMETRY_COMMANDS = frozenset({M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAV_CMD_REQUEST_MESSAGE,
                                M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, M.MAV_CMD_GET_HOME_POSITION})


class VehicleCommand(Message):
    """A command from the ground station, for the autopilot to act on and answer with a CommandResult."""

    kind: Kind = "command"
    command: int = 0
    #: The parameters as text (``repr``: lossless, and ``inf`` and ``nan`` too, which JSON numbers cannot
    #: carry from one process to another); :attr:`values` reads them.
    params: list[str] = []
    #: COMMAND_INT's frame; -1 for COMMAND_LONG (altitudes AMSL).
    frame: int = -1
    source_system: int = 0
    source_component: int = 0

    @property
    def values(self) -> list[float]:
        return [float(v) for v in self.params]

    @classmethod
    def of(cls, kind: Kind, command: int, values: list[float], **fields: Any) -> "VehicleCommand":
        return cls(kind=kind, command=command, params=[repr(float(v)) for v in values], **fields)


class CommandResult(Message):
    """The autopilot's answer: the MAV_RESULT for the COMMAND_ACK (when ``kind`` is ``command``), and what
    was refused (counted in the link's ``rejected``; ``reason`` said to the ground station once a second)."""

    kind: Kind
    command: int
    result: int
    target_system: int
    target_component: int
    rejected: bool = False
    what: str = ""
    reason: str = ""


class OffboardSetpoint(Message):
    """An offboard setpoint (:mod:`drivers.mavlink.setpoints`): ``position`` (pos / vel / acc, yaw / yaw
    rate, None for what the type_mask ignores) or ``attitude`` (q / body rates FLU / normalised thrust)."""

    kind: Literal["position", "attitude"]
    pos: tuple[float, float, float] | None = None
    vel: tuple[float, float, float] | None = None
    acc: tuple[float, float, float] | None = None
    yaw: float | None = None
    yaw_rate: float | None = None
    pos_mask: tuple[bool, bool, bool] = (True, True, True)
    q: tuple[float, float, float, float] | None = None
    rates: tuple[float, float, float] | None = None
    thrust: float | None = None


class MissionItem(Message):
    """One mission item as MISSION_ITEM_INT carries it (lat/lon degE7), see :class:`drivers.mavlink.mission.Item`."""

    seq: int
    frame: int
    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    autocontinue: int = 1


class MissionList(Message):
    """The mission list, each time an upload completed or it was cleared: the autopilot starts it over."""

    items: list[MissionItem] = []


class MissionCurrent(Message):
    """The autopilot's current item and mission state, for MISSION_CURRENT (an item reached is a number on
    ``mission_reached``, sent before it)."""

    seq: int
    total: int
    state: int
    mission_mode: bool


class VehicleStatus(Message):
    """What the telemetry says of the autopilot (HEARTBEAT, EXTENDED_SYS_STATE, MISSION_CURRENT)."""

    armed: bool
    mode: str
    landed_state: int
    mission_state: int
    link_lost: bool


class StatusText(Message):
    """A STATUSTEXT for the ground station (MAV_SEVERITY)."""

    severity: int
    text: str


class ParamTable(Message):
    """The autopilot's parameters (PX4 names), whenever one changed."""

    names: list[str]
    values: list[float]


class ParamSet(Message):
    """A parameter the ground station set, checked against the parameters' types and ranges."""

    name: str
    value: float


class HomePosition(Message):
    """Home, the ENU origin: degrees and metres AMSL."""

    lat: float
    lon: float
    alt: float


def setpoint_message(sp: dict[str, Any]) -> OffboardSetpoint:
    """The setpoint dict of :class:`drivers.mavlink.setpoints.SetpointReader` as a message."""
    return OffboardSetpoint(**{k: (tuple(v) if isinstance(v, (list, tuple)) else v) for k, v in sp.items()})


def setpoint_dict(msg: OffboardSetpoint, thrust_max: float) -> dict[str, Any]:
    """The autopilot's setpoint dict of a message; a normalised thrust becomes newtons of this airframe."""
    sp = {f: getattr(msg, f) for f in msg.__struct_fields__}
    if msg.kind == "attitude":
        for f in ("pos", "vel", "acc", "yaw", "yaw_rate", "pos_mask"):
            del sp[f]
        if msg.thrust is not None:
            sp["thrust"] = msg.thrust * thrust_max
    else:
        for f in ("q", "rates", "thrust"):
            del sp[f]
    return sp


def item_message(it: Item) -> MissionItem:
    return MissionItem(**{f: getattr(it, f) for f in MissionItem.__struct_fields__})


def item_of(msg: MissionItem) -> Item:
    return Item(**msgspec.structs.asdict(msg))
