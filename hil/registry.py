"""Node types by name, modelled on python-can's BACKENDS: name -> (module, class), imported only when used.

A user's package adds types through the ``hil.nodes`` entry-point group
(``mytype = "mypkg.nodes:MyNode"``); a scenario may also name a class directly as ``"pkg.module:Class"``.
Such a module is looked up first in the scenario's own folder (``resolve(..., search_path=[folder])``),
then on ``sys.path``, so a node module beside its scenario imports the same from any working directory,
in every process layout and from an installed package.
"""

from __future__ import annotations

import importlib
import os
import re
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from collections.abc import Sequence
from importlib.metadata import entry_points
from types import ModuleType

from hil.node import Node

NODE_TYPES: dict[str, tuple[str, str]] = {
    "pid": ("hil.control.pid", "PID"),
    "can.bridge": ("hil.drivers.can.bridge", "CanBridge"),
    "can.motor_encoder": ("hil.drivers.can.motor_encoder", "MotorEncoder"),
    "can.wheel_encoders": ("hil.drivers.can.wheel_encoders", "WheelEncoders"),
    "can.force_sensor": ("hil.drivers.can.force_sensor", "ForceSensor"),
    "can.slcan_adapter": ("hil.drivers.can.slcan_adapter", "SlcanAdapter"),
    "encoder.speed": ("hil.estimation.encoder", "EncoderSpeed"),
    "odometry.wheels": ("hil.estimation.odometry", "WheelOdometer"),
    "odometry.gyro_baseline": ("hil.estimation.odometry", "GyroBaseline"),
    "odometry.error": ("hil.estimation.odometry", "PoseError"),
    "odometry.vive": ("hil.estimation.vive", "ViveTrackers"),
    "omni.flower": ("hil.estimation.omni", "FlowerPlanner"),
    "omni.odometry": ("hil.estimation.omni", "OmniOdometry"),
    "ground_truth.pose": ("hil.estimation.ground_truth", "GroundTruthPose"),
    "kf": ("hil.estimation.kalman", "KalmanFilterNode"),
    "ekf": ("hil.estimation.kalman", "ExtendedKalmanFilterNode"),
    "ukf": ("hil.estimation.kalman", "UnscentedKalmanFilterNode"),
    "fmu": ("hil.drivers.fmu.node", "FmuNode"),
    "mavlink.vehicle": ("hil.drivers.mavlink.vehicle", "MavlinkVehicle"),
    "mavlink.x3d": ("hil.drivers.mavlink.x3d", "EmulatedX3D"),
    "mavlink.autopilot": ("hil.drivers.mavlink.emulated", "EmulatedAutopilot"),
    "lqr": ("hil.control.lqr", "LQR"),
    "position": ("hil.control.position", "PositionController"),
    "holonomic.drive": ("hil.control.holonomic", "BodyDrive"),
    "x3d.pid": ("hil.control.cascade", "X3DPID"),
    "x3d.fuzzy": ("hil.control.fuzzy", "X3DFuzzy"),
    "x3d.mrac": ("hil.control.mrac", "X3DMRAC"),
    "teleop.slave": ("hil.control.teleop", "SlaveController"),
    "teleop.operator": ("hil.control.operator", "Operator"),
}

_ENTRY_GROUP = "hil.nodes"

#: ``package.module:Class``: dotted identifiers, no relative import.
_TARGET = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*$")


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


#: False while an untrusted scenario is validated (``hil validate --no-import``): no user module is imported.
_USER_IMPORTS: ContextVar[bool] = ContextVar("hil_user_imports", default=True)


@contextmanager
def no_user_imports() -> Iterator[None]:
    """Within: a ``module:Class`` node type or any user module (``import_module``) is refused, not
    imported (importing runs the module's code); registered types still resolve."""
    token = _USER_IMPORTS.set(False)
    try:
        yield
    finally:
        _USER_IMPORTS.reset(token)


#: Top-level module name -> the search-path folder it was imported from (see ``_import``).
_FROM_FOLDER: dict[str, str] = {}


def _import(module: str, search_path: Sequence[str]) -> ModuleType:
    """Import ``module`` with the folders of ``search_path`` first on ``sys.path`` for the time of the import
    (``sys.path`` is restored afterwards; the module stays in ``sys.modules``). A module of the same name
    imported earlier from another such folder (another scenario's) is dropped first, so each scenario gets
    its own."""
    dirs = [os.path.realpath(d) for d in search_path if os.path.isdir(d)]
    if not dirs:
        return importlib.import_module(module)
    top = module.partition(".")[0]
    here = next((d for d in dirs if os.path.isfile(os.path.join(d, top + ".py"))
                 or os.path.isdir(os.path.join(d, top))), None)
    if here is not None and top in _FROM_FOLDER and _FROM_FOLDER[top] != here:
        for name in [n for n in sys.modules if n == top or n.startswith(top + ".")]:
            del sys.modules[name]
        del _FROM_FOLDER[top]
    sys.path[:0] = dirs
    try:
        loaded = importlib.import_module(module)
    finally:
        for d in dirs:
            if d in sys.path:
                sys.path.remove(d)
    origin = getattr(sys.modules.get(top), "__file__", None)
    if here is not None and origin and os.path.realpath(origin).startswith(here + os.sep):
        _FROM_FOLDER[top] = here
    return loaded


def import_module(module: str, search_path: Sequence[str] = ()) -> ModuleType:
    """Import a user's module the way node types are: the folders of ``search_path`` (a scenario's) first.
    Refused (ImportError) under :func:`no_user_imports`."""
    if not _USER_IMPORTS.get():
        raise ImportError(f"module {module!r} is not imported: --no-import validates without user modules")
    return _import(module, search_path)


def resolve(type_name: str, search_path: Sequence[str] = ()) -> type[Node]:
    """The node class for a scenario's ``type:``; raises LookupError with the known names.

    ``search_path``: folders searched before ``sys.path`` for the module of a ``"module:Class"`` type
    (the scenario loader passes the scenario's folder); built-in and entry-point types ignore it.
    Under :func:`no_user_imports` a ``module:Class`` type is refused: importing a module runs its code, so
    an untrusted scenario is validated with registered types only (``hil validate --no-import``).
    """
    if type_name in NODE_TYPES:
        target = ":".join(NODE_TYPES[type_name])
    elif type_name in (eps := _entry_point_types()):
        target = eps[type_name]
    elif ":" in type_name:
        if not _TARGET.match(type_name):
            raise LookupError(f"node type {type_name!r} is neither a known type nor 'package.module:Class'; "
                              f"known types: {', '.join(available())}")
        if not _USER_IMPORTS.get():
            raise LookupError(f"node type {type_name!r} would import its module, which --no-import refuses "
                              f"(registered types: {', '.join(available())})")
        target = type_name
    else:
        raise LookupError(f"unknown node type {type_name!r}; known types: {', '.join(available())}")
    mod, _, cls_name = target.partition(":")
    try:
        cls = getattr(_import(mod, search_path if target == type_name else ()), cls_name)
    except Exception as exc:  # its module may fail any way at import (a SyntaxError, its own raise)
        raise LookupError(f"node type {type_name!r} ({target}) cannot be loaded: {type(exc).__name__}: {exc}") from exc
    if not (isinstance(cls, type) and issubclass(cls, Node)):
        raise LookupError(f"node type {type_name!r} ({target}) is not a hil Node")
    return cls
