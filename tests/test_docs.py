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


# -- docs/engine.md names only what exists ---------------------------------------------------------------
def _hil_index() -> tuple[dict[str, list], dict[str, set]]:
    """Every class of hil (drivers included) by name, and every module-level name by module."""
    import importlib
    import inspect
    import itertools
    import pkgutil

    import hil

    import hil.drivers.can
    import hil.drivers.fmu
    import hil.drivers.mavlink

    classes: dict[str, list] = {}
    names: dict[str, set] = {}
    drivers = [pkgutil.walk_packages(pkg.__path__, pkg.__name__ + ".") for pkg in (hil.drivers.can, hil.drivers.fmu,
                                                                                   hil.drivers.mavlink)]
    for info in itertools.chain(pkgutil.walk_packages(hil.__path__, "hil."), *drivers):
        if ".systems." in info.name or info.name.startswith(("hil.examples", "hil.drivers.fmu.sources")):
            continue
        try:
            mod = importlib.import_module(info.name)
        except ImportError:  # an optional dependency missing here: its names are not indexed
            continue
        names[info.name] = set(vars(mod))
        for obj in vars(mod).values():
            if inspect.isclass(obj) and (obj.__module__ or "").startswith("hil."):
                classes.setdefault(obj.__name__, []).append(obj)
    return classes, names


def _has(cls, attr: str) -> bool:
    """A method, class attribute, dataclass or msgspec field of ``cls``, or an attribute its code sets."""
    import inspect

    if hasattr(cls, attr) or attr in getattr(cls, "__dataclass_fields__", {}) or attr in getattr(
            cls, "__struct_fields__", ()):
        return True
    try:
        return f"self.{attr} =" in inspect.getsource(cls) or f"self.{attr}:" in inspect.getsource(cls)
    except (OSError, TypeError):
        return False


def _scenario_key(path: list[str]) -> bool:
    """``realtime.deadline``: a place in the scenario schema."""
    import typing

    import msgspec

    from hil.scenario.schema import Scenario

    typ: typing.Any = Scenario
    for part in path:
        fields = {f.name: f.type for f in msgspec.structs.fields(typ)} if isinstance(typ, type) and issubclass(
            typ, msgspec.Struct) else {}
        if part not in fields:
            return False
        typ = next((a for a in typing.get_args(fields[part]) if isinstance(a, type)), fields[part])
    return True


def _unknown_names(text: str) -> list[str]:
    import importlib

    classes, modules = _hil_index()
    constants = set().union(*modules.values())
    bad = []
    for span in dict.fromkeys(re.findall(r"`([^`\n]+)`", text)):
        if m := re.fullmatch(r"(hil(?:/\w+)*\.py)(?:: (\w+))?", span):  # a file, and a name it defines
            path = ROOT / m.group(1)
            if not path.exists() and not (ROOT / m.group(1).replace("hil/drivers/", "drivers/")).exists():
                bad.append(span)
            elif m.group(2) and m.group(2) not in modules.get(m.group(1)[:-3].replace("/", "."), ()):
                bad.append(span)
        elif re.fullmatch(r"hil(\.\w+)+", span):  # a module path and a name in it
            parts = span.split(".")
            for i in range(len(parts), 0, -1):
                try:
                    obj = importlib.import_module(".".join(parts[:i]))
                except ImportError:
                    continue
                for attr in parts[i:]:
                    obj = getattr(obj, attr, None) if obj is not None else None
                if obj is None:
                    bad.append(span)
                break
        elif m := re.fullmatch(r"([A-Z]\w*)\.(\w+)", span):  # Class.member
            if not any(_has(c, m.group(2)) for c in classes.get(m.group(1), [])):
                bad.append(span)
        elif re.fullmatch(r"[A-Z][a-z]+[A-Z]\w*|[A-Z][a-z]{3,}", span):  # a class
            if span not in classes:
                bad.append(span)
        elif re.fullmatch(r"[A-Z][A-Z0-9_]{3,}", span):  # a constant
            if span not in constants:
                bad.append(span)
        elif m := re.fullmatch(r"(\w+)\(\)", span):  # a method
            if not any(_has(c, m.group(1)) for cs in classes.values() for c in cs):
                bad.append(span)
        elif re.fullmatch(r"[a-z_]+(\.[a-z_]+)+", span) and span.split(".")[0] in ("realtime", "bus", "outputs", "rig"):
            if not _scenario_key(span.split(".")):
                bad.append(span)
    return bad


def test_the_engine_page_names_only_what_exists():
    """Every class, method, constant, module path, file and scenario key docs/engine.md names in backticks
    is in the code (a rename that leaves the page behind fails here)."""
    text = (ROOT / "docs" / "engine.md").read_text()
    assert _unknown_names(text) == []
    # the check itself finds what is not there
    assert _unknown_names("`ZenohTransport._wait` `Engine._others_sent` `NodeHost.nope` `Nope` `NO_SUCH_NS` "
                          "`hil.engine.nope` `hil/engine/nope.py` `realtime.nope` `hil/runner/run.py: Nope`") == [
        "ZenohTransport._wait", "Engine._others_sent", "NodeHost.nope", "Nope", "NO_SUCH_NS", "hil.engine.nope",
        "hil/engine/nope.py", "realtime.nope", "hil/runner/run.py: Nope"]
