"""The guide's node and its unit test run as printed (public API only)."""

from __future__ import annotations

import re
import sys
import types

from tests.conftest import ROOT


def _blocks() -> dict[str, str]:
    text = (ROOT / "docs" / "guide.md").read_text()
    return {m.group(1): m.group(0) for m in re.finditer(r"# (\S+\.py)\n.*?(?=```)", text, re.S)}


def test_the_guides_node_and_its_unit_test_pass(monkeypatch):
    blocks = _blocks()
    node_src, test_src = blocks["mypkg/nodes.py"], blocks["tests/test_gain.py"]
    assert "._" not in test_src  # nothing private
    pkg, mod = types.ModuleType("mypkg"), types.ModuleType("mypkg.nodes")
    exec(compile(node_src, "mypkg/nodes.py", "exec"), mod.__dict__)
    monkeypatch.setitem(sys.modules, "mypkg", pkg)
    monkeypatch.setitem(sys.modules, "mypkg.nodes", mod)
    ns: dict = {}
    exec(compile(test_src, "tests/test_gain.py", "exec"), ns)
    tests = [f for name, f in ns.items() if name.startswith("test_")]
    assert tests
    for test in tests:
        test()
