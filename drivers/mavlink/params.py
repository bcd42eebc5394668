"""The parameter protocol's values: typed parameters (PX4's INT32 and REAL32) and their wire encoding.

PARAM_VALUE and PARAM_SET carry every value in a float field. PX4 encodes bytewise
(``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE``): an INT32's four bytes are sent as they are, so the int 3
travels as the float 4.2e-45. A client (MAVSDK, QGroundControl) sets a parameter with the type it read;
a set whose type differs from the parameter's is refused and the value stays as it was.
"""

from __future__ import annotations

import math
import struct

from pymavlink.dialects.v20 import common as mavlink

INT32 = mavlink.MAV_PARAM_TYPE_INT32
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32_MIN, INT32_MAX = -(2 ** 31), 2 ** 31 - 1


class ParamError(ValueError):
    """A parameter set that was refused (the value is unchanged)."""


def type_name(param_type: int) -> str:
    entry = mavlink.enums["MAV_PARAM_TYPE"].get(param_type)
    return entry.name.replace("MAV_PARAM_TYPE_", "") if entry is not None else str(param_type)


def encode(value: float, param_type: int) -> float:
    """The float that carries ``value`` on the wire."""
    if param_type == INT32:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


def decode(wire: float, param_type: int) -> float:
    """The value a wire float carries (an INT32 as a Python float holding the integer)."""
    if param_type == INT32:
        return float(struct.unpack("<i", struct.pack("<f", wire))[0])
    return float(wire)


class ParamStore:
    """Named, typed parameters in a fixed order (their index on the wire). Values are floats (ints for INT32),
    so the flight code reads them alike."""

    def __init__(self, defaults: dict[str, float], types: dict[str, int],
                 choices: dict[str, tuple[float, ...]] | None = None,
                 ranges: dict[str, tuple[float, float]] | None = None):
        self.values = dict(defaults)
        self.choices = dict(choices or {})
        self.ranges = dict(ranges or {})
        self.types = {n: types.get(n, REAL32) for n in defaults}
        self.names = list(defaults)

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def __contains__(self, name: str) -> bool:
        return name in self.values

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        return self.names.index(name) if name in self.values else -1

    def set(self, name: str, value: float) -> None:
        """Set from the scenario (no wire type): an INT32 must be a whole number."""
        self._check(name, float(value))
        self.values[name] = float(value)

    def set_from_wire(self, name: str, wire: float, param_type: int) -> None:
        """PARAM_SET: the type must be the parameter's; the decoded value must be valid. Else ParamError."""
        want = self.types[name]
        if param_type != want:
            raise ParamError(f"{name} is {type_name(want)}, the set was {type_name(param_type)}")
        value = decode(wire, param_type)
        self._check(name, value)
        self.values[name] = value

    def wire(self, name: str) -> tuple[float, int]:
        """(the float to send, its MAV_PARAM_TYPE)."""
        t = self.types[name]
        return encode(self.values[name], t), t

    def _check(self, name: str, value: float) -> None:
        if not math.isfinite(value):
            raise ParamError(f"{name}: {value} is not a finite number")
        if self.types[name] == INT32 and (value != int(value) or not INT32_MIN <= value <= INT32_MAX):
            raise ParamError(f"{name} is INT32: {value:g} is not a 32-bit integer")
        lo, hi = self.ranges.get(name, (-math.inf, math.inf))
        if not lo <= value <= hi:
            raise ParamError(f"{name}: {value:g} is outside [{lo:g}, {hi:g}]")
        allowed = self.choices.get(name)
        if allowed is not None and value not in allowed:
            raise ParamError(f"{name}: {value:g} is not one of {', '.join(f'{c:g}' for c in allowed)}")
