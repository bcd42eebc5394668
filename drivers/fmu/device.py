"""Device kind ``fmu``: a plant model file standing in for hardware.

In a rig: ``plant: {fmu: plants/motor.fmu}`` (a path relative to the scenario, or a built-in plant name) or
``plant: {fmu: emulated}``, which leaves the choice to the node's own ``fmu:`` parameter. A node's handle is
an :class:`FmuFile`: the resolved path, nothing to open (the node instantiates the model itself).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import msgspec

from hil.devices import DeviceKind, ResolvedDevice, RunInfo


class FmuConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    #: ``emulated``, or the FMU: a .fmu path (relative to the scenario) or a built-in plant name.
    fmu: str
    options: dict[str, Any] = {}


@dataclass
class FmuFile:
    device: str
    path: str | None  # None when emulated

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass


class FmuDevice(DeviceKind):
    name = "fmu"
    Config = FmuConfig

    def resolve(self, device: str, config: FmuConfig, run: RunInfo) -> dict[str, Any]:
        return {"path": None if config.fmu == "emulated" else config.fmu, "options": dict(config.options)}

    def handle(self, device: ResolvedDevice, node: Any, **options: Any) -> FmuFile:
        return FmuFile(device.name, device.get("path"))
