"""JUnit XML: one testcase per check, so CI (GitLab, Jenkins, GitHub test reporters) shows each verdict."""

from __future__ import annotations

import re
from dataclasses import dataclass
import xml.etree.ElementTree as ET
from os import PathLike
from pathlib import Path

from hil.checks import CheckResult, fmt_value

# XML 1.0 cannot carry most control characters; a stray one in a message must not corrupt the file.
_ILLEGAL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f]")


def _clean(text: str) -> str:
    return _ILLEGAL.sub("?", text)


def write_junit(
    path: str | PathLike[str],
    suite: str,
    results: list[CheckResult],
    duration_s: float,
    properties: dict[str, str] | None = None,
    error: str | None = None,
    interrupted: bool = False,
) -> Path:
    """Write ``path``: a failed check is a ``<failure>``; a run-time fault (``error``) an extra ``<error>``
    testcase named ``run``, since the checks alone would not show that the run broke -- a ``<skipped>`` one
    when the user interrupted it (``interrupted``: no error of the run's)."""
    return write_junit_suites(path, suite, [JunitSuite(suite, results, duration_s, properties, error, interrupted)])


@dataclass
class JunitSuite:
    """One run as a ``<testsuite>``."""

    name: str
    results: list[CheckResult]
    duration_s: float
    properties: dict[str, str] | None = None
    error: str | None = None
    interrupted: bool = False  # ``error`` says where the user stopped the run


def write_junit_suites(path: str | PathLike[str], name: str, suites: list[JunitSuite]) -> Path:
    """Write ``path`` with one ``<testsuite>`` per run (a sweep's merged JUnit file has one per point)."""
    total = {"tests": 0, "failures": 0, "errors": 0}
    root = ET.Element("testsuites", {"name": name})
    for s in suites:
        counts = {"tests": len(s.results) + bool(s.error),
                  "failures": sum(not r.passed and r.evaluable for r in s.results),
                  "errors": int(bool(s.error) and not s.interrupted)}
        for k, v in counts.items():
            total[k] += v
        _suite(root, s, {k: str(v) for k, v in counts.items()},
               skipped=sum(not r.evaluable for r in s.results) + int(bool(s.error) and s.interrupted))
    root.attrib.update({k: str(v) for k, v in total.items()})
    root.set("time", f"{sum(s.duration_s for s in suites):.3f}")
    ET.indent(root)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(out, encoding="utf-8", xml_declaration=True)
    return out


def _suite(root: ET.Element, s: JunitSuite, counts: dict[str, str], skipped: int) -> None:
    suite, duration_s = s.name, s.duration_s
    ts = ET.SubElement(root, "testsuite", {"name": _clean(suite), **counts, "skipped": str(skipped),
                                           "time": f"{duration_s:.3f}"})
    if s.properties:
        props = ET.SubElement(ts, "properties")
        for k, v in s.properties.items():
            ET.SubElement(props, "property", {"name": _clean(str(k)), "value": _clean(str(v))})
    for r in s.results:
        # Checks are evaluated after the run, so they take no time of their own.
        case = ET.SubElement(ts, "testcase", {"name": _clean(r.name), "classname": _clean(f"{suite}.{r.kind}"), "time": "0"})
        if not r.evaluable:  # the run broke first: neither passed nor failed (the `run` case is the error)
            ET.SubElement(case, "skipped", {"message": _clean(r.message)})
        elif not r.passed:
            fail = ET.SubElement(case, "failure", {"message": _clean(r.message), "type": r.kind})
            fail.text = _clean(f"{r.message}\nsignal: {r.signal}\nvalue: {fmt_value(r.value, r.unit)}\nlimit: {r.limit}")
        ET.SubElement(case, "system-out").text = _clean(r.message)
    if s.error:
        case = ET.SubElement(ts, "testcase", {"name": "run", "classname": _clean(suite), "time": f"{duration_s:.3f}"})
        if s.interrupted:
            ET.SubElement(case, "skipped", {"message": _clean(s.error)})
        else:
            ET.SubElement(case, "error", {"message": _clean(s.error), "type": "RunError"}).text = _clean(s.error)
