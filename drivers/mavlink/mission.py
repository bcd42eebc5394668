"""The mission protocol of the emulated vehicle, as MAVLink specifies it and PX4 answers it.

Upload: MISSION_COUNT -> the vehicle asks for each item with MISSION_REQUEST_INT (again after
:data:`REQUEST_TIMEOUT_NS` without an answer, :data:`REQUEST_TRIES` times) -> MISSION_ITEM_INT (or the older
MISSION_ITEM) -> MISSION_ACK. Download: MISSION_REQUEST_LIST -> MISSION_COUNT, MISSION_REQUEST_INT (or
MISSION_REQUEST) -> MISSION_ITEM_INT (MISSION_ITEM). MISSION_CLEAR_ALL -> MISSION_ACK; MISSION_SET_CURRENT (and
MAV_CMD_DO_SET_MISSION_CURRENT) -> MISSION_CURRENT. A list is replaced only when its upload completed.

Missions hold NAV_WAYPOINT, NAV_TAKEOFF, NAV_LAND, NAV_RETURN_TO_LAUNCH, NAV_LOITER_TIME and DO_CHANGE_SPEED in
global frames (AMSL or relative to home), and NAV_DELAY in any frame (MAVSDK's ``loiter_time_s``: hold where
the vehicle is for param1 seconds; as PX4, a negative delay is none and the time-of-day fields are not used);
anything else is refused item by item with the MAV_MISSION_RESULT that
says why. Geofence and rally lists exist and are empty: downloading or clearing them succeeds, uploading items
to them is refused with MAV_MISSION_UNSUPPORTED (the emulated vehicle enforces no fence).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from pymavlink.dialects.v20 import common as mavlink

M = mavlink
MISSION, FENCE, RALLY, ALL = (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY,
                              M.MAV_MISSION_TYPE_ALL)
NAV_COMMANDS = (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_LOITER_TIME)
#: Commands a mission may hold.
SUPPORTED = (*NAV_COMMANDS, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_NAV_DELAY, M.MAV_CMD_DO_CHANGE_SPEED)
#: frame -> True when the altitude is relative to home, False when AMSL.
GLOBAL_FRAMES = {M.MAV_FRAME_GLOBAL: False, M.MAV_FRAME_GLOBAL_INT: False,
                 M.MAV_FRAME_GLOBAL_RELATIVE_ALT: True, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: True}
MAX_ITEMS = 500
REQUEST_TIMEOUT_NS = 1_000_000_000
REQUEST_TRIES = 5


@dataclass(frozen=True)
class Item:
    """One mission item as MISSION_ITEM_INT carries it (lat/lon in degE7)."""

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

    @property
    def relative_alt(self) -> bool:
        return GLOBAL_FRAMES.get(self.frame, True)


class InvalidItem(Exception):
    def __init__(self, result: int, reason: str):
        super().__init__(reason)
        self.result = result


def check_item(it: Item) -> None:
    """Raise InvalidItem with the MAV_MISSION_RESULT PX4 would answer."""
    if it.command not in SUPPORTED:
        name = M.enums["MAV_CMD"].get(it.command)
        raise InvalidItem(M.MAV_MISSION_UNSUPPORTED, f"command {name.name if name else it.command} not supported")
    for i, v in enumerate((it.param1, it.param2, it.param3, it.param4), 1):
        if math.isinf(v):
            raise InvalidItem(getattr(M, f"MAV_MISSION_INVALID_PARAM{i}"), f"param{i} is {v}")
    if it.command == M.MAV_CMD_DO_CHANGE_SPEED:
        if not (math.isfinite(it.param2) and 0 <= it.param2 <= 100 or it.param2 == -1):
            raise InvalidItem(M.MAV_MISSION_INVALID_PARAM2, f"speed {it.param2} m/s")
        return
    if it.command in (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_NAV_DELAY):
        return  # no position (MAVSDK sends NAV_DELAY in MAV_FRAME_MISSION)
    if it.frame not in GLOBAL_FRAMES:
        name = M.enums["MAV_FRAME"].get(it.frame)
        raise InvalidItem(M.MAV_MISSION_UNSUPPORTED_FRAME, f"frame {name.name if name else it.frame}: "
                                                         "navigation items need a global frame")
    if it.command == M.MAV_CMD_NAV_LAND and it.x == 0 and it.y == 0:
        pass  # land where the vehicle is
    elif not -90e7 <= it.x <= 90e7:
        raise InvalidItem(M.MAV_MISSION_INVALID_PARAM5_X, f"latitude {it.x / 1e7}")
    elif not -180e7 <= it.y <= 180e7:
        raise InvalidItem(M.MAV_MISSION_INVALID_PARAM6_Y, f"longitude {it.y / 1e7}")
    if not math.isfinite(it.z) or abs(it.z) > 100_000:
        raise InvalidItem(M.MAV_MISSION_INVALID_PARAM7, f"altitude {it.z}")
    if it.command in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LOITER_TIME) and not (
            math.isnan(it.param1) or 0 <= it.param1 <= 86_400):
        raise InvalidItem(M.MAV_MISSION_INVALID_PARAM1, f"hold time {it.param1} s")


def _item_from(m: Any) -> Item:
    """An Item from MISSION_ITEM_INT, or from MISSION_ITEM (degrees as floats)."""
    if m.get_msgId() == M.MAVLINK_MSG_ID_MISSION_ITEM:
        if not (math.isfinite(m.x) and math.isfinite(m.y)):
            raise InvalidItem(M.MAV_MISSION_INVALID_PARAM5_X if not math.isfinite(m.x) else
                              M.MAV_MISSION_INVALID_PARAM6_Y, "latitude/longitude not finite")
        x, y = int(round(m.x * 1e7)), int(round(m.y * 1e7))
    else:
        x, y = m.x, m.y
    return Item(m.seq, m.frame, m.command, m.param1, m.param2, m.param3, m.param4, x, y, m.z, m.autocontinue)


class MissionCursor:
    """The current item of a mission list (``items``, ``current``): moved by ``set_current``, told by
    ``send_current``. A subclass gives ``items``, ``text(severity, text)`` and how the current item is
    announced (``_announce_current``): a MISSION_CURRENT message, or a sample on the bus."""

    items: list[Any]
    current: int

    def text(self, severity: int, text: str) -> None:
        raise NotImplementedError

    def _announce_current(self, state: int, in_mission_mode: bool, t: int) -> None:
        raise NotImplementedError

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < len(self.items):
            self.text(M.MAV_SEVERITY_WARNING, f"mission: no item {seq} (of {len(self.items)})")
            return False
        self.current = seq
        return True

    def send_current(self, t: int, state: int | None = None, in_mission_mode: bool = False) -> None:
        if state is None:
            state = M.MISSION_STATE_NO_MISSION if not self.items else M.MISSION_STATE_NOT_STARTED
        self._announce_current(state, in_mission_mode, t)


class MissionServer(MissionCursor):
    """The vehicle's side of the mission protocol: the lists (mission, fence, rally) and the current item.

    ``send(msg, t)`` sends a message; ``text(severity, text)`` reports to the ground station; ``changed()`` is
    called when the mission list was replaced or cleared. Returns of :meth:`handle`: whether the message was
    a mission message; a refused request is counted by the caller through ``rejects``.
    """

    def __init__(self, send: Callable[[Any, int], Any], text: Callable[[int, str], None],
                 changed: Callable[[], None] = lambda: None):
        self.send, self.text, self.changed = send, text, changed
        self.lists: dict[int, list[Item]] = {MISSION: [], FENCE: [], RALLY: []}
        self.current = 0
        self.upload: dict[str, Any] | None = None
        self.rejects = 0

    @property
    def items(self) -> list[Item]:
        return self.lists[MISSION]

    # -- messages ------------------------------------------------------------------------------------
    def handle(self, m: Any, t: int) -> bool:
        mid = m.get_msgId()
        src = (m.get_srcSystem(), m.get_srcComponent())
        mtype = getattr(m, "mission_type", MISSION)
        if mid == M.MAVLINK_MSG_ID_MISSION_COUNT:
            self._count(m.count, mtype, src, t)
        elif mid in (M.MAVLINK_MSG_ID_MISSION_ITEM_INT, M.MAVLINK_MSG_ID_MISSION_ITEM):
            self._item(m, mtype, src, t)
        elif mid == M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST:
            if mtype not in self.lists:
                return self._ack(src, M.MAV_MISSION_UNSUPPORTED, mtype, t)
            self.send(M.MAVLink_mission_count_message(src[0], src[1], len(self.lists[mtype]), mtype), t)
        elif mid in (M.MAVLINK_MSG_ID_MISSION_REQUEST_INT, M.MAVLINK_MSG_ID_MISSION_REQUEST):
            items = self.lists.get(mtype)
            if items is None:
                return self._ack(src, M.MAV_MISSION_UNSUPPORTED, mtype, t)
            if not 0 <= m.seq < len(items):
                return self._ack(src, M.MAV_MISSION_INVALID_SEQUENCE, mtype, t)
            it = items[m.seq]
            if mid == M.MAVLINK_MSG_ID_MISSION_REQUEST_INT:
                msg = M.MAVLink_mission_item_int_message(src[0], src[1], it.seq, it.frame, it.command,
                                                         int(it.seq == self.current), it.autocontinue, it.param1,
                                                         it.param2, it.param3, it.param4, it.x, it.y, it.z, mtype)
            else:
                msg = M.MAVLink_mission_item_message(src[0], src[1], it.seq, it.frame, it.command,
                                                     int(it.seq == self.current), it.autocontinue, it.param1,
                                                     it.param2, it.param3, it.param4, it.x / 1e7, it.y / 1e7,
                                                     it.z, mtype)
            self.send(msg, t)
        elif mid == M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL:
            if mtype != ALL and mtype not in self.lists:
                return self._ack(src, M.MAV_MISSION_UNSUPPORTED, mtype, t)
            for k in self.lists:
                if mtype in (ALL, k):
                    self.lists[k] = []
            self.upload = None
            self.current = 0
            self.changed()
            self._ack(src, M.MAV_MISSION_ACCEPTED, mtype, t)
        elif mid == M.MAVLINK_MSG_ID_MISSION_SET_CURRENT:
            if not self.set_current(m.seq):
                self.rejects += 1
            self.send_current(t)
        elif mid == M.MAVLINK_MSG_ID_MISSION_ACK:
            pass  # the end of a download
        else:
            return False
        return True

    def _announce_current(self, state: int, in_mission_mode: bool, t: int) -> None:
        self.send(M.MAVLink_mission_current_message(self.current, len(self.items), state, int(in_mission_mode)), t)

    def _ack(self, src: tuple[int, int], result: int, mtype: int, t: int) -> bool:
        if result != M.MAV_MISSION_ACCEPTED:
            self.rejects += 1
        self.send(M.MAVLink_mission_ack_message(src[0], src[1], result, mtype), t)
        return True

    # -- upload --------------------------------------------------------------------------------------
    def _count(self, count: int, mtype: int, src: tuple[int, int], t: int) -> None:
        if mtype not in self.lists:
            self._ack(src, M.MAV_MISSION_UNSUPPORTED, mtype, t)
        elif count == 0:
            self.lists[mtype] = []
            self.upload = None
            if mtype == MISSION:
                self.current = 0
                self.changed()
            self._ack(src, M.MAV_MISSION_ACCEPTED, mtype, t)
        elif mtype != MISSION:
            self.text(M.MAV_SEVERITY_WARNING, "geofence and rally points are not supported")
            self._ack(src, M.MAV_MISSION_UNSUPPORTED, mtype, t)
        elif count > MAX_ITEMS:
            self._ack(src, M.MAV_MISSION_NO_SPACE, mtype, t)
        else:
            self.upload = {"type": mtype, "count": count, "items": [], "src": src, "t": t, "tries": 1}
            self._request(t)

    def _request(self, t: int) -> None:
        u = self.upload
        assert u is not None
        u["t"] = t
        self.send(M.MAVLink_mission_request_int_message(u["src"][0], u["src"][1], len(u["items"]), u["type"]), t)

    def _item(self, m: Any, mtype: int, src: tuple[int, int], t: int) -> None:
        u = self.upload
        if u is None or src != u["src"] or mtype != u["type"]:
            self.rejects += 1  # an item nobody asked for (PX4 ignores it too)
            return
        want = len(u["items"])
        if m.seq != want:
            if m.seq == want - 1:
                return  # a repeat of the last one: the next request is on its way
            self.upload = None
            self._ack(src, M.MAV_MISSION_INVALID_SEQUENCE, mtype, t)
            return
        try:
            it = _item_from(m)
            check_item(it)
        except InvalidItem as exc:
            self.upload = None
            self.text(M.MAV_SEVERITY_WARNING, f"mission item {m.seq} refused: {exc}")
            self._ack(src, exc.result, mtype, t)
            return
        u["items"].append(it)
        u["tries"] = 1
        if len(u["items"]) < u["count"]:
            self._request(t)
            return
        self.lists[mtype] = u["items"]
        self.upload = None
        self.current = 0
        self.changed()
        self._ack(src, M.MAV_MISSION_ACCEPTED, mtype, t)
        self.send_current(t)

    def poll(self, t: int) -> None:
        """Ask again for an item that did not come; give up after REQUEST_TRIES."""
        u = self.upload
        if u is None or t - u["t"] < REQUEST_TIMEOUT_NS:
            return
        if u["tries"] >= REQUEST_TRIES:
            self.upload = None
            self.text(M.MAV_SEVERITY_WARNING, "mission upload timed out")
            self._ack(u["src"], M.MAV_MISSION_OPERATION_CANCELLED, u["type"], t)
            return
        u["tries"] += 1
        self._request(t)
