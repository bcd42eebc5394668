"""Device kinds as plugins: a kind (``can``, ``mavlink``, ``fmu``, or a user's) owns its configuration, how it
resolves for a run and layout, and how one node's handle opens and closes. The core knows no protocol.

A rig names a device by the kind's key, ``can0: {can: emulated}`` or ``can0: {can: socketcan, channel:
can0}``: the value of that key is ``emulated`` for an emulated stand-in, else the real thing. Kinds are
found like node types: hil's own and a user package's through the ``hil.devices`` entry-point group
(``mykind = "mypkg.devices:MyKind"``), or :func:`register` at run time. A kind is imported only when a
scenario uses it.

The lifecycle: the loader validates a rig entry against the kind's ``Config`` (file:line errors); the
plan calls :meth:`DeviceKind.resolve` once per run; a node declares its use in ``setup`` with
``Node.device(name, kind, **options)``, which returns the kind's *unopened* handle; the framework opens
every declared handle before the node's ``open``/``start`` and closes them after its ``stop``, also after
any failure.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, ClassVar

import msgspec

ENTRY_GROUP = "hil.devices"
EMULATED = "emulated"
#: Kinds registered at run time (``name=module:Class;...``): the node processes a run starts inherit it, so they
#: find a kind its author registered without packaging it (``hil.testing.check_device_kind``).
REGISTERED_ENV = "HIL_DEVICE_KINDS"


@dataclass(frozen=True)
class RunInfo:
    """What a device's resolution may depend on: the run (to isolate concurrent runs) and the layout."""

    run_id: str
    layout: str  # "inproc": every node in one process; "procs": nodes in several processes
    #: Validation declares nodes without planning a run: resolve nothing that takes a resource (a port).
    validating: bool = False


@dataclass
class ResolvedDevice:
    """A device as nodes see it in one run: its kind, whether it is emulated, and the kind's settings."""

    name: str
    kind: str
    emulated: bool
    settings: dict[str, Any] = field(default_factory=dict)
    plugin: "DeviceKind | None" = field(default=None, repr=False, compare=False)

    def get(self, key: str, default: Any = None) -> Any:
        return self.settings.get(key, default)

    def __getitem__(self, key: str) -> Any:
        return self.settings[key]


class DeviceKind:
    """Base of a device kind. Subclasses set ``name`` and ``Config`` and implement :meth:`handle`."""

    #: The rig key naming this kind (``can0: {can: ...}``).
    name: ClassVar[str] = ""
    #: The typed configuration of one rig entry; it must have a ``str`` field called ``name`` of the kind.
    Config: ClassVar[type[msgspec.Struct]]

    def emulated(self, config: msgspec.Struct) -> bool:
        return getattr(config, self.name) == EMULATED

    def resolve(self, device: str, config: msgspec.Struct, run: RunInfo) -> dict[str, Any]:
        """The settings drivers see for this run and layout; default: the configuration as given."""
        return msgspec.to_builtins(config)

    def handle(self, device: ResolvedDevice, node: Any, **options: Any) -> Any:
        """One node's unopened handle on ``device`` (``options`` come from the node's declaration)."""
        raise NotImplementedError

    def joins(self, device: ResolvedDevice) -> str | None:
        """Where a process outside the run can join this device in this run (printed at start), or None."""
        return None

    def open(self, handle: Any) -> None:
        handle.open()

    def close(self, handle: Any) -> None:
        handle.close()


def counters_path(node: Any, device: str) -> str | None:
    """Where a node's handle on ``device`` leaves its counters: ``devices/<device>.<node>.json`` in the run
    folder (None without one). The report's device table reads them (:func:`read_counters`)."""
    return node.ctx.output_path("devices", f"{device}.{node.name}.json")


def write_counters(path: str, counters: dict[str, int], warnings: list[str] = ()) -> None:
    """Write a handle's final counters and warnings (at close; never raises: the run's outcome comes first)."""
    import json

    try:
        with open(path, "w") as f:
            json.dump({"counters": counters, "warnings": list(warnings)}, f, indent=1)
    except (OSError, TypeError, ValueError):
        pass


def read_counters(out_dir: str) -> dict[str, dict[str, Any]]:
    """``{"<device>.<node>": {"counters": {...}, "warnings": [...]}}`` of a finished run, by file name."""
    import json
    import os

    folder = os.path.join(out_dir, "devices")
    out: dict[str, dict[str, Any]] = {}
    for name in sorted(os.listdir(folder)) if os.path.isdir(folder) else []:
        if name.endswith(".json"):
            try:
                with open(os.path.join(folder, name)) as f:
                    out[name[:-5]] = json.load(f)
            except (OSError, ValueError):
                continue
    return out


_REGISTERED: dict[str, str] = {}
_LOADED: dict[str, DeviceKind] = {}


def register(name: str, target: str | type[DeviceKind]) -> None:
    """Add a kind at run time: ``register("serial_ft", "mypkg.ft:SerialForceSensor")`` or a class."""
    import os

    _LOADED.pop(name, None)
    if isinstance(target, str):
        _REGISTERED[name] = target
    else:
        _REGISTERED[name] = f"{target.__module__}:{target.__qualname__}"
        _LOADED[name] = target()
    os.environ[REGISTERED_ENV] = ";".join(f"{k}={v}" for k, v in _REGISTERED.items())


def available() -> dict[str, str]:
    """Every known kind -> where it lives (not imported)."""
    import os

    found = {ep.name: ep.value for ep in entry_points(group=ENTRY_GROUP)}
    for item in filter(None, os.environ.get(REGISTERED_ENV, "").split(";")):  # (a parent process's)
        name, _, target = item.partition("=")
        found[name] = target
    found.update(_REGISTERED)
    return dict(sorted(found.items()))


def kind(name: str) -> DeviceKind:
    """The kind registered as ``name``; raises LookupError naming the known kinds."""
    if name in _LOADED:
        return _LOADED[name]
    known = available()
    if name not in known:
        raise LookupError(f"unknown device kind {name!r}; known kinds: {', '.join(known) or 'none'}")
    mod, _, cls_name = known[name].partition(":")
    try:
        cls = getattr(importlib.import_module(mod), cls_name)
    except (ImportError, AttributeError) as exc:
        raise LookupError(f"device kind {name!r} ({known[name]}) cannot be loaded: {exc}") from exc
    if not (isinstance(cls, type) and issubclass(cls, DeviceKind)):
        raise LookupError(f"device kind {name!r} ({known[name]}) is not a hil DeviceKind")
    _LOADED[name] = cls()
    return _LOADED[name]


def kind_of(entry: Any) -> str:
    """Which kind a rig entry names: exactly one of its keys is a known kind."""
    if not isinstance(entry, dict):
        raise ValueError("a device is a mapping naming its kind, e.g. {can: emulated}")
    names = [k for k in entry if k in available()]
    if len(names) != 1:
        raise ValueError(f"a device names exactly one kind of {', '.join(available())}"
                         f" (this one: {', '.join(names) or 'none'})")
    return names[0]
