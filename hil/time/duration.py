"""Durations as integer nanoseconds, parsed exactly from scenario text ("1ms", "2.5 s", 0.001)."""

from __future__ import annotations

import re
from decimal import Decimal

#: What a scenario may write for a duration: a number of seconds or a string with a unit.
Duration = str | int | float

_UNITS = {"ns": 1, "us": 1_000, "µs": 1_000, "ms": 1_000_000, "s": 1_000_000_000, "min": 60_000_000_000}
#: The longest duration a scenario may give (a year): longer is a typo, and would overflow int64 sums.
MAX_NS = 365 * 86_400 * 1_000_000_000

_RE = re.compile(r"^\s*([-+]?[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(ns|us|µs|ms|s|min)?\s*$")


def to_ns(value: Duration) -> int:
    """Seconds (a number) or a string such as ``"10 ms"`` to integer nanoseconds, without float rounding.
    Finite and at most a year (``MAX_NS``) either way, or a ValueError that says so."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ValueError(f"expected a duration, got {value!r}")
    if isinstance(value, int):
        return _bounded(value * 1_000_000_000, value)
    if isinstance(value, float):
        if value != value or value in (float("inf"), float("-inf")):
            raise ValueError(f"a duration must be finite, got {value!r}")
        text, unit = repr(value), "s"
    else:
        m = _RE.match(str(value))
        if not m:
            raise ValueError(f"expected a duration such as '10ms' or 0.01 (seconds), got {value!r}")
        text, unit = m.group(1), m.group(2) or "s"
    try:
        ns = Decimal(text) * _UNITS[unit]
    except ArithmeticError:  # the exponent is beyond Decimal's range (1e9999999999)
        raise ValueError(f"duration {value!r} is out of range (at most a year, in whole nanoseconds)") from None
    if abs(ns) > MAX_NS:  # before the integral check: 1e999 s is not worth an exact Decimal
        raise _too_long(value)
    if ns != ns.to_integral_value():
        raise ValueError(f"duration {value!r} is not a whole number of nanoseconds")
    return int(ns)


def _bounded(ns: int, value: Duration) -> int:
    if abs(ns) > MAX_NS:
        raise _too_long(value)
    return ns


def _too_long(value: Duration) -> ValueError:
    return ValueError(f"a duration is at most a year ({MAX_NS // 1_000_000_000} s), got {value!r}")


def format_ns(ns: int) -> str:
    """A short human form: 1500000 -> '1.5ms'."""
    for unit, scale in (("s", 1_000_000_000), ("ms", 1_000_000), ("us", 1_000)):
        if abs(ns) >= scale:
            return f"{ns / scale:g}{unit}"
    return f"{ns}ns"
