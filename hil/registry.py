"""Node types by name, modelled on python-can's BACKENDS: name -> (module, class), imported only when used.

A user's package adds types through the ``hil.nodes`` entry-point group
(``mytype = "mypkg.nodes:MyNode"``); a scenario may also name a class directly as ``"pkg.module:Class"``.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points

from hil.node import Node

NODE_TYPES: dict[str, tuple[str, str]] = {
    "pid": ("hil.control.pid", "PID"),
    "can.bridge": ("hil.drivers.can.bridge", "CanBridge"),
    "can.motor_encoder": ("hil.drivers.can.motor_encoder", "MotorEncoder"),
    "encoder.speed": ("hil.estimation.encoder", "EncoderSpeed"),
    "fmu": ("hil.drivers.fmu.node", "FmuNode"),
    "mavlink.vehicle": ("hil.drivers.mavlink.vehicle", "MavlinkVehicle"),
    "mavlink.x3d": ("hil.drivers.mavlink.x3d", "EmulatedX3D"),
    "lqr": ("hil.control.lqr", "LQR"),
    "position": ("hil.control.position", "PositionController"),
}

_ENTRY_GROUP = "hil.nodes"


def _entry_point_types() -> dict[str, str]:
    return {ep.name: ep.value for ep in entry_points(group=_ENTRY_GROUP)}


def available() -> dict[str, str]:
    """Every known type name -> where it lives (not imported)."""
    found = {name: f"{mod}:{cls}" for name, (mod, cls) in NODE_TYPES.items()}
    found.update(_entry_point_types())
    return dict(sorted(found.items()))


def register(name: str, target: str) -> None:
    """Add a type at run time: ``register("mytype", "mypkg.nodes:MyNode")``."""
    mod, _, cls = target.partition(":")
    if not cls:
        raise ValueError(f"node type target must be 'module:Class', not {target!r}")
    NODE_TYPES[name] = (mod, cls)


def resolve(type_name: str) -> type[Node]:
    """The node class for a scenario's ``type:``; raises LookupError with the known names."""
    if type_name in NODE_TYPES:
        target = ":".join(NODE_TYPES[type_name])
    elif type_name in (eps := _entry_point_types()):
        target = eps[type_name]
    elif ":" in type_name:
        target = type_name
    else:
        raise LookupError(f"unknown node type {type_name!r}; known types: {', '.join(available())}")
    mod, _, cls_name = target.partition(":")
    try:
        cls = getattr(importlib.import_module(mod), cls_name)
    except (ImportError, AttributeError) as exc:
        raise LookupError(f"node type {type_name!r} ({target}) cannot be loaded: {exc}") from exc
    if not (isinstance(cls, type) and issubclass(cls, Node)):
        raise LookupError(f"node type {type_name!r} ({target}) is not a hil Node")
    return cls
