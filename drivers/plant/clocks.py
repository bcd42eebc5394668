"""FMI 3.0 clocks as a model description declares them (fmpy 0.3.32 reads neither ``intervalDecimal``,
``shiftDecimal`` nor ``priority``, so they are read here from the XML).

A clock is an input (ticked by the importer) or an output (ticked by the FMU); its ``intervalVariability``
says who knows when it ticks:

* ``constant`` / ``fixed`` / ``tunable`` / ``changing``: periodic (*time-based*): the interval and shift
  come from the XML (``constant``) or from ``fmi3GetIntervalDecimal``/``fmi3GetShiftDecimal`` after
  initialization (``fixed``), and again after each event (``tunable``, ``changing``);
* ``countdown``: the FMU gives the next interval (``fmi3GetIntervalDecimal``, qualifier "changed") at an
  event; the importer ticks it that long after;
* ``triggered``: an input clock the importer ticks when it likes (a schedule, another node's output
  clock); an output clock the FMU ticks (the importer reads it with ``fmi3GetClock`` at an event).

A variable with ``clocks="..."`` is clocked: an input of it may be set only when one of its clocks ticks.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile
from typing import NamedTuple

PERIODIC = ("constant", "fixed", "tunable", "changing")


class Clock(NamedTuple):
    name: str
    vr: int
    causality: str            # input or output
    variability: str          # intervalVariability: constant, fixed, tunable, changing, countdown, triggered
    interval: float | None    # seconds, as the XML gives it (intervalDecimal, or intervalCounter / resolution)
    shift: float              # seconds (shiftDecimal, or shiftCounter / resolution)
    priority: int             # smaller ticks first among clocks ticking at one instant
    line: int | None = None   # its line in modelDescription.xml (for errors)

    @property
    def periodic(self) -> bool:
        return self.variability in PERIODIC


def _seconds(el: ET.Element, decimal: str, counter: str) -> float | None:
    if el.get(decimal) is not None:
        return float(el.get(decimal))  # type: ignore[arg-type]
    if el.get(counter) is not None:
        return int(el.get(counter)) / int(el.get("resolution", "1"))  # type: ignore[arg-type]
    return None


def read_clocks(path: str) -> dict[str, Clock]:
    """name -> :class:`Clock` of an FMI 3.0 FMU, in model-description order (empty for FMI 2.0)."""
    with zipfile.ZipFile(path) as zf:
        data = zf.read("modelDescription.xml")
    root = ET.fromstring(data)
    if not (root.get("fmiVersion") or "").startswith("3"):
        return {}
    lines = {}
    for n, text in enumerate(data.decode(errors="replace").splitlines(), 1):  # (ElementTree keeps no lines)
        if "<Clock" in text and 'name="' in text:
            lines[text.split('name="', 1)[1].split('"', 1)[0]] = n
    out: dict[str, Clock] = {}
    for el in root.iterfind("ModelVariables/Clock"):
        name = el.get("name", "")
        out[name] = Clock(name, int(el.get("valueReference", "0")), el.get("causality", "local"),
                          el.get("intervalVariability", ""), _seconds(el, "intervalDecimal", "intervalCounter"),
                          _seconds(el, "shiftDecimal", "shiftCounter") or 0.0, int(el.get("priority", "0")),
                          lines.get(name))
    return out


def to_ns(seconds: float) -> int:
    """A clock's interval or shift in integer nanoseconds (the run's time unit), rounded to the nearest."""
    if not math.isfinite(seconds):
        raise ValueError(f"{seconds} s is not a finite time")
    return int(round(seconds * 1e9))
