"""Checks of the fields the emulated vehicle receives, as PX4 makes them: a message whose values cannot be
acted on is ignored (a setpoint) or refused with a MAV_RESULT (a command), and counted — never fatal.

:class:`Rejected` carries the reason and the result; :func:`check_enums` refuses an enum field holding a value
its enum does not define; :func:`finite` and :func:`within` check numbers. The bounds below are the emulated
vehicle's (PX4 has no single table): beyond them a number is not a position, speed or angle it could fly.
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

M = mavlink
MAX_DISTANCE = 100_000.0  # m from home (local positions, offsets, global targets)
MAX_SPEED = 1_000.0  # m/s
MAX_ACCEL = 1_000.0  # m/s²
MAX_ALT = 100_000.0  # m, AMSL or above home

# Enum fields not checked here: an unknown command gets MAV_RESULT_UNSUPPORTED / MAV_MISSION_UNSUPPORTED in
# its handler, SET_MODE's base_mode is a set of flags (MAVProxy sends 1) although its enum is MAV_MODE, and the
# parameter protocol answers every PARAM_SET: an undefined param_type gets the unchanged value (the mission
# protocol's messages are not checked here at all: :mod:`.mission` answers each field with its
# MAV_MISSION_RESULT), so a ground station that sends an undefined value gets an answer instead of a timeout.
_UNCHECKED = frozenset({"command", "base_mode", "param_type"})


class Rejected(Exception):
    """A message refused for its contents; ``result`` is the MAV_RESULT a command is answered with."""

    def __init__(self, reason: str, result: int = M.MAV_RESULT_DENIED):
        super().__init__(reason)
        self.result = result


def check_enums(m: Any) -> None:
    """Refuse an enum field (not a bitmask) whose value the enum does not define."""
    checks = _ENUM_CHECKS.get(type(m))
    if checks is None:
        checks = _ENUM_CHECKS[type(m)] = _enum_checks(m)
    for field, enum, valid in checks:
        value = getattr(m, field)
        if value not in valid:
            raise Rejected(f"{m.get_type()}.{field} = {value} is not a {enum}")


#: Per message class: (field, enum, the values it defines), worked out once (checked on every message).
_ENUM_CHECKS: dict[type, tuple[tuple[str, str, frozenset[int]], ...]] = {}


def _enum_checks(m: Any) -> tuple[tuple[str, str, frozenset[int]], ...]:
    displays = getattr(m, "fielddisplays_by_name", {})
    return tuple((field, enum, frozenset(v for v, e in M.enums[enum].items() if not e.name.endswith("_ENUM_END")))
                 for field, enum in getattr(m, "fieldenums_by_name", {}).items()
                 if field not in _UNCHECKED and displays.get(field) != "bitmask" and enum in M.enums)


def finite(what: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise Rejected(f"{what} is {v}")


def within(what: str, value: float, lo: float, hi: float) -> float:
    if not (math.isfinite(value) and lo <= value <= hi):
        raise Rejected(f"{what} = {value} is outside [{lo:g}, {hi:g}]")
    return value


def optional(what: str, value: float, lo: float, hi: float) -> float | None:
    """A parameter where NaN means "unchanged / default" (MAVLink's convention): None, else checked."""
    return None if math.isnan(value) else within(what, value, lo, hi)
