"""Which path runs: hil's hot modules compiled (Cython, ``setup.py``) or their pure-Python sources.

A compiled module (``name.cpython-*.so``) sits beside its ``name.py``; Python's import would always take the
``.so``. This finder, first on ``sys.meta_path`` (``hil/__init__.py`` installs it before any other hil module
is imported), takes it only when the manifest ``hil/_compiled.json`` that the build wrote says it was compiled
from exactly the ``.py`` beside it (sha256), and ``HIL_PURE_PYTHON`` is not set; otherwise the ``.py`` runs.
So an edited module in a checkout never runs its stale compiled code, and a package without the compiled
path (no Cython or no C compiler at build time) has no manifest, no ``.so`` and no finder.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import json
import os
import sys
from pathlib import Path

#: Set (to anything but "" or "0"), every hil module runs from its .py.
PURE_ENV = "HIL_PURE_PYTHON"


def _forced_pure() -> bool:
    return os.environ.get(PURE_ENV, "") not in ("", "0")


class CompiledChooser:
    """A meta-path finder for the modules a build compiled (those its manifest names; the build removes the
    in-place ``.so`` of any other): the compiled module if it is fresh, its source otherwise. ``choices``
    records, per module whose ``.so`` was found, which path was taken and why."""

    def __init__(self, manifest: Path, pure: bool = False):
        self.pure = pure
        try:
            data = json.loads(manifest.read_text())
        except (OSError, ValueError):
            data = {}
        self.compiler: str | None = data.get("compiler")
        self.hashes: dict[str, str] = dict(data.get("modules", {}))
        self.choices: dict[str, str] = {}

    def find_spec(self, name, path=None, target=None):
        if name not in self.hashes or path is None:
            return None  # (any other import goes the usual way, unslowed)
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or not isinstance(spec.loader, importlib.machinery.ExtensionFileLoader):
            return None  # (its .py alone: the usual way)
        source = Path(spec.origin).with_name(name.rpartition(".")[2] + ".py")
        why = self._pure_because(name, source)
        self.choices[name] = why or "compiled"
        if why is None or not source.is_file():
            return spec  # (fresh; or no source to fall back on, the compiled module is all there is)
        return importlib.util.spec_from_file_location(name, source)

    def _pure_because(self, name: str, source: Path) -> str | None:
        if self.pure:
            return f"{PURE_ENV} set"
        import hashlib  # (here: only a process with compiled modules needs it)

        try:
            digest = hashlib.sha256(source.read_bytes()).hexdigest()
        except OSError:
            return None
        return None if digest == self.hashes[name] else "stale: its .py changed since it was compiled"

    def summary(self) -> str:
        """One line for ``hil --version``: which path is active."""
        if not self.hashes:
            return "pure Python (not compiled)"
        if self.pure:
            return f"pure Python ({PURE_ENV} set)"
        stale = sorted(m for m, why in self.choices.items() if why.startswith("stale"))
        line = f"compiled ({self.compiler}, {len(self.hashes)} modules)"
        if stale:
            line += f"; {len(stale)} stale, run as Python: {', '.join(stale)}"
        return line


_CHOOSER: CompiledChooser | None = None


def install() -> CompiledChooser:
    """The chooser for hil's manifest, first on ``sys.meta_path`` when the build compiled anything (once)."""
    global _CHOOSER
    if _CHOOSER is None:
        _CHOOSER = CompiledChooser(Path(__file__).with_name("_compiled.json"), pure=_forced_pure())
        if _CHOOSER.hashes:  # (nothing compiled: no finder, so pure Python costs nothing more)
            sys.meta_path.insert(0, _CHOOSER)
    return _CHOOSER


def active() -> str:
    """Which path this process runs (after importing the hot modules, so stale ones are named)."""
    chooser = install()
    if chooser.hashes and not chooser.pure:
        for name in chooser.hashes:
            try:
                importlib.import_module(name)
            except ImportError:
                pass
    return chooser.summary()


def version_line() -> str:
    """``hil --version``: the package's version and the path it runs."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        v = version("hil")
    except PackageNotFoundError:
        v = "(not installed)"
    return f"hil {v}, Python {sys.version.split()[0]}: {active()}"


def add_version_option(parser) -> None:
    """``--version`` on an ``argparse`` parser; the line is worked out only when asked (it imports the hot
    modules to name stale ones), not at every start-up."""
    import argparse

    class _Version(argparse.Action):
        def __call__(self, parser, namespace, values, option_string=None):
            print(version_line())
            parser.exit()

    parser.add_argument("--version", action=_Version, nargs=0,
                        help="print hil's version and which path runs (compiled or pure Python), then exit")
