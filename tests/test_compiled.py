"""The compiled path's choice (hil/compiled.py): a compiled module runs only when it was built from the very .py
beside it and HIL_PURE_PYTHON is not set; the list of hot modules (setup.py) names real modules."""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

import pytest

from hil import compiled

ROOT = Path(__file__).resolve().parent.parent


def _setup_module(monkeypatch):
    """setup.py's lists, its call of setuptools.setup made a no-op."""
    import setuptools

    monkeypatch.setattr(setuptools, "setup", lambda **kw: None)
    spec = importlib.util.spec_from_file_location("_hil_setup", ROOT / "setup.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_hot_module_has_its_source_and_imports(monkeypatch):
    setup = _setup_module(monkeypatch)
    assert setup.HOT and len(set(setup.HOT)) == len(setup.HOT)
    for name in setup.HOT:
        assert (ROOT / setup.source(name)).is_file(), f"{name}: no {setup.source(name)}"
        assert not name.endswith("__init__") and name != "hil.compiled"
        assert importlib.util.find_spec(name) is not None, name


def test_the_chooser_is_first_when_anything_is_compiled_and_names_the_active_path():
    chooser = compiled.install()
    assert compiled.install() is chooser and (chooser in sys.meta_path) == bool(chooser.hashes)
    line = compiled.active()
    assert line.startswith(("compiled (Cython", "pure Python ("))
    for name in chooser.hashes:
        origin = importlib.import_module(name).__file__  # (imported here: the test runs in any order)
        assert origin.endswith(".py") == (chooser.pure or chooser.choices.get(name) != "compiled"), (name, origin)


def test_hil_version_says_which_path_runs(tmp_path):
    env = {"PATH": str(Path(sys.executable).parent), "HIL_PURE_PYTHON": "1"}
    p = subprocess.run([sys.executable, "-m", "hil.cli", "--version"], capture_output=True, text=True, env=env,
                       cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    expected = "pure Python (HIL_PURE_PYTHON set)" if compiled.install().hashes else "pure Python (not compiled)"
    assert p.stdout.startswith("hil ") and p.stdout.rstrip().endswith(expected), p.stdout


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A package ``stalepkg`` whose module ``mod`` is compiled by Cython beside its .py, with its manifest."""
    if importlib.util.find_spec("Cython") is None or not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("needs Cython and a C compiler (the dev extras install Cython)")
    d = tmp_path_factory.mktemp("compiled")
    (d / "stalepkg").mkdir()
    (d / "stalepkg" / "__init__.py").write_text("")
    (d / "stalepkg" / "mod.py").write_text("VALUE = 1\n")
    build = textwrap.dedent("""
        from setuptools import Extension, setup
        from Cython.Build import cythonize
        setup(ext_modules=cythonize([Extension("stalepkg.mod", ["stalepkg/mod.py"])], quiet=True),
              script_args=["build_ext", "--inplace", "-q"])
    """)
    p = subprocess.run([sys.executable, "-c", build], cwd=d, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    suffix = sysconfig.get_config_var("EXT_SUFFIX")
    assert (d / "stalepkg" / f"mod{suffix}").is_file()
    digest = hashlib.sha256((d / "stalepkg" / "mod.py").read_bytes()).hexdigest()
    (d / "manifest.json").write_text(json.dumps({"compiler": "Cython", "modules": {"stalepkg.mod": digest}}))
    return d


def _import(d: Path, pure: bool = False) -> list:
    """Import stalepkg.mod in a fresh interpreter with a chooser for stalepkg: [VALUE, file, choice]."""
    code = textwrap.dedent(f"""
        import json, sys
        from pathlib import Path
        sys.path.insert(0, {str(d)!r})
        from hil.compiled import CompiledChooser
        chooser = CompiledChooser(Path({str(d / "manifest.json")!r}), pure={pure})
        sys.meta_path.insert(0, chooser)
        import stalepkg.mod as m
        print(json.dumps([m.VALUE, Path(m.__file__).name, chooser.choices.get("stalepkg.mod"), chooser.summary()]))
    """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout)


def test_a_fresh_compiled_module_is_taken(built):
    value, name, choice, summary = _import(built)
    assert (value, choice) == (1, "compiled") and not name.endswith(".py")
    assert summary == "compiled (Cython, 1 modules)"


def test_pure_python_when_forced(built):
    value, name, choice, summary = _import(built, pure=True)
    assert (value, name) == (1, "mod.py") and choice == "HIL_PURE_PYTHON set"
    assert summary == "pure Python (HIL_PURE_PYTHON set)"


def test_an_edited_module_never_runs_its_stale_compiled_code(built, tmp_path):
    d = tmp_path / "edited"
    shutil.copytree(built, d)
    (d / "stalepkg" / "mod.py").write_text("VALUE = 2\n")
    value, name, choice, summary = _import(d)
    assert (value, name) == (2, "mod.py") and choice.startswith("stale")
    assert "1 stale, run as Python: stalepkg.mod" in summary


def test_a_module_the_manifest_does_not_name_is_imported_the_usual_way(built, tmp_path):
    d = tmp_path / "unlisted"
    shutil.copytree(built, d)
    (d / "manifest.json").write_text("{}")
    value, name, choice, summary = _import(d)
    assert (value, choice) == (1, None) and not name.endswith(".py")
    assert summary == "pure Python (not compiled)"


def test_a_build_without_a_working_compiler_warns_and_stays_pure_python(tmp_path):
    env = {**os.environ, "CC": "/bin/false", "HIL_COMPILE": "1"}
    p = subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--build-lib", str(tmp_path / "lib"),
                        "--build-temp", str(tmp_path / "temp")], cwd=ROOT, env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "hil: WARNING: no working C compiler: the compiled path was not built" in p.stderr
    assert not list((tmp_path / "lib").rglob("*.so")) and not list((tmp_path / "lib").rglob("_compiled.json"))
