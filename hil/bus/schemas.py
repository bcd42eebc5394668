"""Typed payloads. A schema is a frozen msgspec Struct; its JSON Schema goes into the recording.

SI units; frames are named in the schema (``Pose`` is ENU world unless its name says NED). Users add
their own schemas by subclassing :class:`Message`.
"""

from __future__ import annotations

import msgspec


class Message(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Base of every bus payload."""


class Scalar(Message):
    """One number in SI units (the unit lives in the port's declaration)."""

    value: float


class Vector3(Message):
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


class Quaternion(Message):
    w: float = 1.0
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


class Pose2D(Message):
    """Planar pose in the world frame (ENU): x, y in metres, heading psi in radians from +x."""

    x: float
    y: float
    psi: float


class Twist2D(Message):
    """Planar velocity in the body frame: ``vx`` forward, ``vy`` to the left [m/s], yaw rate ``omega``
    CCW [rad/s]."""

    vx: float
    vy: float
    omega: float


class Vector(Message):
    """A fixed-length vector of numbers (names say which component is which)."""

    values: list[float]
    names: list[str] = []


class Estimate(Message):
    """A state estimate: the mean ``x`` and covariance ``P`` by state name (``P[a][b]`` = cov(a, b)), so a
    recording addresses ``x.vx`` and ``P.vx.vx`` by name."""

    x: dict[str, float]
    P: dict[str, dict[str, float]]


class Innovation(Message):
    """A filter's measurement update: the residual ``y = z - h(x)`` and its covariance ``S`` by measurement
    component, and the normalised innovation squared ``nis = yᵀ S⁻¹ y`` over ``dim`` components."""

    y: dict[str, float]
    S: dict[str, dict[str, float]]
    nis: float
    dim: int


class Record(Message):
    """Named fields, for driver messages whose layout comes from a database (a DBC message, a MAVLink message)."""

    fields: dict[str, float | int | str]


class Log(Message):
    """A line a node logs; recorded, never printed from node code."""

    level: str
    text: str


SCHEMAS: dict[str, type[Message]] = {
    cls.__name__: cls for cls in (Scalar, Vector3, Quaternion, Pose2D, Twist2D, Vector, Estimate, Innovation, Record, Log)
}


def schema_name(cls: type[Message]) -> str:
    """The name a recording uses for a schema: ``hil.Scalar`` for built-ins, module-qualified otherwise."""
    if SCHEMAS.get(cls.__name__) is cls:
        return f"hil.{cls.__name__}"
    return f"{cls.__module__}.{cls.__qualname__}"


def resolve_schema(name: str) -> type[Message]:
    """The schema class a recording or a manifest names (inverse of :func:`schema_name`)."""
    import importlib

    if name.startswith("hil.") and name[4:] in SCHEMAS:
        return SCHEMAS[name[4:]]
    module, _, qual = name.rpartition(".")
    obj: object = importlib.import_module(module)
    for part in qual.split("."):
        obj = getattr(obj, part)
    if not (isinstance(obj, type) and issubclass(obj, Message)):
        raise TypeError(f"{name} is not a hil message schema")
    return obj
