"""The run's seed into an FMU: an integer parameter named ``seed`` follows the run unless the scenario sets it.

An FMU that draws its own noise (the x3d plant's IMU noise, xorshift64* seeded by its ``seed``) would
otherwise draw the same sequence on every ``--seed``, and a verdict over seeds would cover one noise draw.
So every node that hosts an FMU (``fmu``, ``mavlink.x3d``, ``can.motor_encoder``'s plant) gives a scalar
integer parameter named exactly ``seed`` the first draw of the node's generator, ``ctx.rng`` (the run seed
and the node's name, as every node's noise; the same in every layout)::

    numpy.random.default_rng([run_seed, zlib.crc32(node_name.encode())]).integers(0, 2**31)

reduced modulo the size of a narrower integer type, unless the node's start values name ``seed`` (then
that value, as before). Other names stay as the scenario gives them: the odometer deck's ``wave_seed`` is
the sea state a scenario chooses, not run noise.
"""

from __future__ import annotations

from typing import Any

from .variables import FMI2_CTYPES, FMI3_CTYPES, Variable

#: The parameter that follows the run.
SEED = "seed"
_SPAN = 2**31  # every integer type from Int32 up holds [0, 2^31)


def fmu_seed(ctx: Any) -> int:
    """The seed a node hands its FMU in this run: the first draw of its ``ctx.rng``."""
    return int(ctx.rng.integers(0, _SPAN))


def with_run_seed(variables: dict[str, Variable], start_values: dict[str, Any], seed: int | None) -> dict[str, Any]:
    """``start_values`` with the FMU's ``seed`` parameter set to ``seed``, if it declares one and they do not."""
    v = variables.get(SEED)
    if seed is None or v is None or SEED in start_values or v.causality != "parameter" or v.is_array:
        return start_values
    lo_hi = (FMI3_CTYPES.get(v.type) or FMI2_CTYPES.get(v.type) or (None, None))[1]
    if v.type == "Enumeration" or lo_hi is None:
        return start_values  # not an integer seed (a Real, an enumeration): the FMU's own start value
    lo, hi = lo_hi
    return {**start_values, SEED: seed if hi - lo + 1 >= _SPAN else lo + seed % (hi - lo + 1)}
