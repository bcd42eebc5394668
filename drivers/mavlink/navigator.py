"""Flying the uploaded mission in MISSION mode, as PX4's navigator does: each item sets the autopilot's target
(:class:`drivers.mavlink.pilot.Autopilot`) until it is reached, then MISSION_ITEM_REACHED and the next; a
mission ends holding where it ended, or landed by its last item. The protocol that uploads the items is
:mod:`drivers.mavlink.mission`.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from pymavlink.dialects.v20 import common as M

from .frames import wrap_pi
from .pilot import Autopilot
from .sensors import Home


class Navigator:
    """Flies :attr:`missions`' items with ``pilot``; ``send(msg, t)`` goes to the ground station."""

    def __init__(self, pilot: Autopilot, missions: Any, home: Home, send: Callable[[Any, int], Any]):
        self.pilot, self.missions, self.home, self.send = pilot, missions, home, send

    def changed(self) -> None:
        """A new mission list (uploaded or cleared): it starts over."""
        pilot = self.pilot
        pilot.item_started = None
        pilot.descending = False
        pilot.mission_state = M.MISSION_STATE_NOT_STARTED if self.missions.items else M.MISSION_STATE_NO_MISSION

    def fly(self, t: int) -> None:
        """Fly the current item; on completion send MISSION_ITEM_REACHED and go on (hold at the end)."""
        ms, pilot = self.missions, self.pilot
        if pilot.mission_state == M.MISSION_STATE_COMPLETE:
            return  # landed by its last item: stays on the ground until auto-disarm
        if ms.current >= len(ms.items):
            self._done(t)
            return
        it = ms.items[ms.current]
        if it.command == M.MAV_CMD_DO_CHANGE_SPEED:
            pilot.speed = None if it.param2 < 0 else it.param2
            self._reached(t)
        elif it.command == M.MAV_CMD_NAV_DELAY:
            self._delay(it, t)
        elif it.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._reached(t, advance=False)
            pilot.mission_state = M.MISSION_STATE_COMPLETE
            pilot.enter("rtl", t)
        elif it.command == M.MAV_CMD_NAV_TAKEOFF:
            self._takeoff(it, t)
        elif it.command == M.MAV_CMD_NAV_LAND:
            self._land(it, t)
        else:
            self._waypoint(it, t)

    def _altitude(self, it: Any) -> float:
        return it.z if it.relative_alt else it.z - self.home.alt

    def _delay(self, it: Any, t: int) -> None:
        """PX4: hold the position reached for max(param1, 0) s."""
        pilot, s = self.pilot, self.pilot.s
        if pilot.item_started is None:
            pilot.item_started = t
            pilot.target = pilot.target or [s["x"], s["y"], s["z"]]
        delay = it.param1 if it.param1 > 0 else 0.0  # (NaN: none)
        if t - pilot.item_started >= delay * 1e9:
            self._reached(t)

    def _takeoff(self, it: Any, t: int) -> None:
        pilot, s = self.pilot, self.pilot.s
        alt = max(self._altitude(it), pilot.ap["MIS_TAKEOFF_ALT"])
        if pilot.item_started is None:
            pilot.item_started = t
            pilot.target = [s["x"], s["y"], max(alt, s["z"])]
        if s["z"] >= pilot.target[2] - 0.3:
            self._reached(t)

    def _land(self, it: Any, t: int) -> None:
        """Fly over the point (here, when it has none), then descend until on the ground."""
        pilot, s = self.pilot, self.pilot.s
        if it.x == 0 and it.y == 0:
            x, y = (pilot.target or [s["x"], s["y"]])[:2]
        else:
            x, y = self.home.enu_of(it.x / 1e7, it.y / 1e7)
        pilot.target = [x, y, pilot.target[2] if pilot.target else s["z"]]
        if math.hypot(s["x"] - x, s["y"] - y) < 0.5:
            pilot.descending = True
        if pilot.descending and (pilot.on_ground or not pilot.armed):
            self._reached(t)

    def _waypoint(self, it: Any, t: int) -> None:
        """A waypoint (or loiter): reached within its radius, then held for param1 seconds."""
        pilot, s = self.pilot, self.pilot.s
        alt = self._altitude(it)
        x, y = self.home.enu_of(it.x / 1e7, it.y / 1e7)
        pilot.target = [x, y, alt]
        if not math.isnan(it.param4):
            pilot.target_yaw = wrap_pi(math.pi / 2 - math.radians(it.param4))
        radius = it.param2 if it.command == M.MAV_CMD_NAV_WAYPOINT and it.param2 > 0 else pilot.ap["NAV_ACC_RAD"]
        if pilot.item_started is None:
            if math.hypot(s["x"] - x, s["y"] - y) < radius and abs(s["z"] - alt) < 0.8:
                pilot.item_started = t
            return
        hold = 0.0 if math.isnan(it.param1) else it.param1
        if t - pilot.item_started >= hold * 1e9:
            self._reached(t)

    def _reached(self, t: int, advance: bool = True) -> None:
        ms = self.missions
        self.send(M.MAVLink_mission_item_reached_message(ms.current), t)
        self.pilot.item_started = None
        if advance:
            ms.current += 1
            if ms.current >= len(ms.items):
                self._done(t)
                return
            ms.send_current(t, self.pilot.mission_state, True)

    def _done(self, t: int) -> None:
        """PX4 holds at the end of a mission, or, landed by its last item, stays in MISSION until disarmed."""
        pilot = self.pilot
        pilot.mission_state = M.MISSION_STATE_COMPLETE
        self.missions.current = max(0, len(self.missions.items) - 1)
        self.missions.send_current(t, pilot.mission_state, not pilot.descending)
        pilot.say(M.MAV_SEVERITY_INFO, "mission finished")
        if not pilot.descending:
            pilot.enter("hold", t, keep_target=True)
