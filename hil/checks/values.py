"""Small value parsers and formatters shared by check specs, messages and report tables."""

from __future__ import annotations

import math
import re

#: A relative amount: ``"5%"`` (a string with a percent sign) or a fraction such as ``0.05``.
Fraction = str | float

#: A limit that is absolute (a number, in the signal's unit) or relative (``"5%"`` of a reference size).
AbsOrRel = str | float

_PCT = re.compile(r"^\s*([-+]?[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*%\s*$")


def parse_percent(text: str) -> float | None:
    """``"5%"`` -> 0.05; anything else -> None."""
    m = _PCT.match(text)
    return float(m.group(1)) / 100.0 if m else None


def to_fraction(value: Fraction, what: str) -> float:
    """A fraction from ``"5%"`` or ``0.05``; plain numbers are fractions, never percent."""
    if isinstance(value, bool):
        raise ValueError(f"{what}: expected a fraction such as 0.05 or '5%', got {value!r}")
    pct = float(value) if isinstance(value, (int, float)) else parse_percent(value)
    if pct is None or not math.isfinite(pct):
        raise ValueError(f"{what}: expected a fraction such as 0.05 or '5%', got {value!r}")
    return pct


def split_abs_rel(value: AbsOrRel, what: str) -> tuple[float, bool]:
    """``(amount, relative)``: ``"5%"`` -> (0.05, True), ``0.2`` -> (0.2, False)."""
    if isinstance(value, bool):
        raise ValueError(f"{what}: expected a number or a percentage such as '5%', got {value!r}")
    relative = not isinstance(value, (int, float))
    amount = parse_percent(value) if relative else float(value)
    if amount is None or not math.isfinite(amount):
        raise ValueError(f"{what}: expected a finite number or a percentage such as '5%', got {value!r}")
    return amount, relative


def fmt_num(x: float) -> str:
    """Six significant digits: enough that a value just past a limit does not print as the limit."""
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if math.isnan(x):
        return "nan"
    return f"{x:.6g}"


def fmt_s(x: float) -> str:
    """Seconds with millisecond resolution ('0.412 s'); small values in ms so they don't read as 0."""
    if math.isinf(x) or math.isnan(x):
        return fmt_num(x) + " s"
    if x != 0 and abs(x) < 0.01:
        return f"{x * 1e3:.3f} ms"
    return f"{x:.3f} s"


def fmt_value(x: float | None, unit: str) -> str:
    """A check value with its unit, as shown in messages and tables."""
    if x is None:
        return "—"
    if unit == "s":
        return "never" if x == math.inf else fmt_s(x)
    if unit == "%":
        return f"{fmt_num(x)} %"
    return fmt_num(x) if not unit else f"{fmt_num(x)} {unit}"
