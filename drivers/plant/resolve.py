"""Where an FMU is: a ``fmu:`` value is a file path or the name of a built-in plant (built on first use)."""

from __future__ import annotations

import os
from typing import Any

from hil.node import NodeError


def resolve_fmu(spec: str, ctx: Any = None) -> str:
    """The ``.fmu`` file ``spec`` names: a path (relative to the scenario folder when a node's ``ctx`` is
    given, else to the working directory) or a built-in plant's name (``dc_motor``, ``x3d``...), which is
    built from ``fmus/`` if it is missing or out of date. Neither: a NodeError listing the built-in ones."""
    path = ctx.path(spec) if ctx is not None else spec
    if os.path.exists(path) or os.sep in spec or spec.endswith(".fmu"):
        return path
    from .build import discover, fmu_path

    if spec in discover():
        return str(fmu_path(spec))
    raise NodeError(f"FMU {spec!r}: no such file ({path}) and no built-in plant of that name "
                    f"(built-in: {', '.join(sorted(discover()))})")
