"""Model variables as the model description declares them, and the checks of a value against one's type,
size and range (:func:`value_problem`; the hot path's own conversions are in ``block.py``)."""

from __future__ import annotations

from ctypes import POINTER, c_bool, c_char_p, c_double, c_float, c_int, c_int8, c_int16, c_int32, c_int64, c_uint8, c_uint16, c_uint32, c_uint64
from typing import Any, NamedTuple

#: FMI type name -> kind of value ("real", "f32", "int", "bool", "str", "bin").
_KIND = {
    "Real": "real", "Float64": "real", "Float32": "f32",
    "Integer": "int", "Enumeration": "int", "Int8": "int", "UInt8": "int", "Int16": "int", "UInt16": "int",
    "Int32": "int", "UInt32": "int", "Int64": "int", "UInt64": "int",
    "Boolean": "bool", "String": "str", "Binary": "bin",
}

#: FMI 3.0 type -> (C type of one element, range of an integer type). Enumerations use the Int64 API.
FMI3_CTYPES: dict[str, tuple[Any, tuple[int, int] | None]] = {
    "Float64": (c_double, None), "Float32": (c_float, None),
    "Int8": (c_int8, (-2**7, 2**7 - 1)), "UInt8": (c_uint8, (0, 2**8 - 1)),
    "Int16": (c_int16, (-2**15, 2**15 - 1)), "UInt16": (c_uint16, (0, 2**16 - 1)),
    "Int32": (c_int32, (-2**31, 2**31 - 1)), "UInt32": (c_uint32, (0, 2**32 - 1)),
    "Int64": (c_int64, (-2**63, 2**63 - 1)), "UInt64": (c_uint64, (0, 2**64 - 1)),
    "Boolean": (c_bool, None), "String": (c_char_p, None), "Binary": (POINTER(c_uint8), None),
}
#: FMI 2.0 type -> (C type, range); Enumerations use the Integer API.
FMI2_CTYPES: dict[str, tuple[Any, tuple[int, int] | None]] = {
    "Real": (c_double, None), "Integer": (c_int, (-2**31, 2**31 - 1)), "Boolean": (c_int, None),
    "String": (c_char_p, None),
}



class Variable(NamedTuple):
    """A model variable as the model description declares it."""

    name: str
    type: str          # FMI type name: Real, Integer, Boolean, String, Enumeration / Float64, Int32, ...
    causality: str     # input, output, parameter, calculatedParameter, local, independent, ...
    variability: str   # constant, fixed, tunable, discrete, continuous
    unit: str
    start: Any         # a list for an array variable, bytes for a Binary
    description: str
    vr: int
    initial: str | None
    size: int = 1      # number of elements: 1 for a scalar, the product of the dimensions for an array
    dims: tuple[str, ...] = ()  # an array's dimensions as declared: "3", or "n = 3" (a structural parameter)

    @property
    def kind(self) -> str:
        return _KIND.get(self.type, "real")

    @property
    def is_array(self) -> bool:
        return self.size != 1

    @property
    def discrete(self) -> bool:
        """Changes only at events: FMI forbids setting it in continuous-time mode (model exchange)."""
        return self.variability != "continuous" or self.kind not in ("real", "f32")

    @property
    def tunable(self) -> bool:
        return self.causality in ("parameter", "input") and self.variability == "tunable"

    @property
    def settable_in_run(self) -> bool:
        """An input (of any variability) or a tunable parameter: may change while the model runs."""
        return self.causality == "input" or self.tunable


def read_variables(md: Any) -> dict[str, Variable]:
    """name -> :class:`Variable`, from an fmpy ``ModelDescription``."""
    out: dict[str, Variable] = {}
    by_vr = {v.valueReference: v for v in md.modelVariables}
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None and getattr(v.declaredType, "unit", None) else "")
        size = 1
        shape: list[str] = []
        for d in getattr(v, "dimensions", None) or ():
            if d.start is not None:
                size *= int(d.start)
                shape.append(str(int(d.start)))
            else:  # sized by a structural parameter
                n = int(_parse_start("Int64", by_vr[d.valueReference].start))
                size *= n
                shape.append(f"{by_vr[d.valueReference].name} = {n}")
        dims = bool(getattr(v, "dimensions", None))
        out[v.name] = Variable(v.name, v.type, v.causality or "local", v.variability or "continuous", unit or "",
                               _parse_start(v.type, v.start, array=dims), v.description or "", v.valueReference,
                               v.initial, size, tuple(shape))
    return out


def _parse_start(type_: str, start: Any, array: bool = False) -> Any:
    if start is None or not isinstance(start, str):
        return start
    kind = _KIND.get(type_, "real")
    if array and kind not in ("str", "bin"):
        return [_parse_start(type_, s) for s in start.split()]
    try:
        if kind in ("real", "f32"):
            return float(start)
        if kind == "int":
            return int(start)
        if kind == "bool":
            return start.strip().lower() in ("true", "1")
        if kind == "bin":
            return bytes.fromhex(start)
    except ValueError:
        return start
    return start


def to_int(x: Any, bounds: tuple[int, int] | None) -> int:
    if isinstance(x, bool) or isinstance(x, int):
        i = int(x)
    elif isinstance(x, float) and x.is_integer():
        i = int(x)
    else:
        raise ValueError(f"{x!r} is not an integer")
    if bounds is not None and not bounds[0] <= i <= bounds[1]:
        raise ValueError(f"{x!r} is out of range ({bounds[0]} to {bounds[1]})")
    return i


def to_bytes(x: Any) -> bytes:
    if isinstance(x, (bytes, bytearray)):
        return bytes(x)
    if isinstance(x, str):
        return bytes.fromhex(x)  # as in a model description
    raise ValueError(f"{x!r} is not bytes or a hex string")


def value_problem(v: Variable, value: Any) -> str | None:
    """Why ``value`` cannot be the start value of ``v`` (None when it can): its type, size and range."""
    kind = v.kind
    items = value if isinstance(value, list) else [value]
    if v.is_array != isinstance(value, list) and kind not in ("str", "bin"):
        return (f"{v.name} is an array of {v.size}: give a list" if v.is_array
                else f"{v.name} is a scalar {v.type}, got a list")
    if v.is_array and len(items) != v.size:
        return f"{v.name} has {v.size} elements, got {len(items)}"
    for x in items:
        if kind in ("real", "f32") and (isinstance(x, bool) or not isinstance(x, (int, float))):
            return f"{v.type} takes a number, got {x!r}"
        if kind == "int":
            bounds = (FMI3_CTYPES.get(v.type) or FMI2_CTYPES.get(v.type) or (None, None))[1]
            try:
                to_int(x, bounds)
            except ValueError as exc:
                return f"{v.type} takes an integer: {exc}"
        if kind == "bool" and not isinstance(x, bool):
            return f"Boolean takes true or false, got {x!r}"
        if kind == "str" and not isinstance(x, str):
            return f"String takes a string, got {x!r}"
        if kind == "bin":
            try:
                bytes.fromhex(x) if isinstance(x, str) else None
            except ValueError:
                return f"Binary takes a hex string (like 'ff00'), got {x!r}"
            if not isinstance(x, str):
                return f"Binary takes a hex string (like 'ff00'), got {x!r}"
    return None

