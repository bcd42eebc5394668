"""JUnit XML: one testcase per check, so CI (GitLab, Jenkins, GitHub test reporters) shows each verdict."""

from __future__ import annotations

import re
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
) -> Path:
    """Write ``path``: a failed check is a ``<failure>``; a run-time fault (``error``) an extra ``<error>``
    testcase named ``run``, since the checks alone would not show that the run broke."""
    failures = sum(not r.passed and r.evaluable for r in results)
    skipped = sum(not r.evaluable for r in results)
    errors = 1 if error else 0
    counts = {"tests": str(len(results) + errors), "failures": str(failures), "errors": str(errors)}
    root = ET.Element("testsuites", {"name": suite, **counts, "time": f"{duration_s:.3f}"})
    ts = ET.SubElement(root, "testsuite", {"name": suite, **counts, "skipped": str(skipped),
                                           "time": f"{duration_s:.3f}"})
    if properties:
        props = ET.SubElement(ts, "properties")
        for k, v in properties.items():
            ET.SubElement(props, "property", {"name": _clean(str(k)), "value": _clean(str(v))})
    for r in results:
        # Checks are evaluated after the run, so they take no time of their own.
        case = ET.SubElement(ts, "testcase", {"name": _clean(r.name), "classname": f"{suite}.{r.kind}", "time": "0"})
        if not r.evaluable:  # the run broke first: neither passed nor failed (the `run` case is the error)
            ET.SubElement(case, "skipped", {"message": _clean(r.message)})
        elif not r.passed:
            fail = ET.SubElement(case, "failure", {"message": _clean(r.message), "type": r.kind})
            fail.text = _clean(f"{r.message}\nsignal: {r.signal}\nvalue: {fmt_value(r.value, r.unit)}\nlimit: {r.limit}")
        ET.SubElement(case, "system-out").text = _clean(r.message)
    if error:
        case = ET.SubElement(ts, "testcase", {"name": "run", "classname": suite, "time": f"{duration_s:.3f}"})
        ET.SubElement(case, "error", {"message": _clean(error), "type": "RunError"}).text = _clean(error)
    ET.indent(root)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(out, encoding="utf-8", xml_declaration=True)
    return out
