"""DBC databases shipped with hil, and a cached loader (cantools)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import cantools

from hil.node import NodeError

#: The motor slice: ``MotorCommand`` (ControllerECU -> MotorECU) and ``EncoderFeedback`` (MotorECU -> ControllerECU).
MOTOR_DBC = str(Path(__file__).with_name("motor.dbc"))


def builtin() -> dict[str, str]:
    """The DBCs shipped with hil by name (``motor`` -> this folder's motor.dbc)."""
    return {p.stem: str(p) for p in sorted(Path(__file__).parent.glob("*.dbc"))}


def resolve(spec: str, ctx) -> str:
    """A ``dbc:`` parameter: a file (relative to the scenario folder) or the name of a shipped DBC."""
    path = ctx.path(spec)
    if Path(path).exists() or "/" in spec or spec.endswith(".dbc"):
        return path
    known = builtin()
    if spec in known:
        return known[spec]
    raise NodeError(f"DBC {spec!r}: no such file ({path}) and no shipped DBC of that name "
                    f"(shipped: {', '.join(known)})")


@lru_cache(maxsize=32)
def _load(path: str) -> cantools.database.can.Database:
    return cantools.database.load_file(path, strict=True)


def load(path: str) -> cantools.database.can.Database:
    """Load a DBC (cached by path); a missing or malformed file is a :class:`NodeError` naming it."""
    try:
        db = _load(str(path))
    except FileNotFoundError as exc:
        raise NodeError(f"DBC file not found: {path}") from exc
    except Exception as exc:  # cantools raises several parser error types
        raise NodeError(f"cannot load DBC {path}: {exc}") from exc
    if not isinstance(db, cantools.database.can.Database):
        raise NodeError(f"{path} is not a CAN database")
    return db
