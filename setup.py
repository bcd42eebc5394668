"""The optional compiled path: the hot modules of one stepping loop compiled by Cython from their own .py files.

Everything else about the package is in pyproject.toml. Here only the extension modules: each listed module's
``.py`` is compiled as it is (Cython's pure-Python mode; annotations are not used as C types, so no value changes
type) and the ``.py`` ships beside it, so the pure-Python path is always there. ``hil/compiled.py`` chooses at
import: the compiled module when it was built from the very source beside it (the sha256 in
``hil/_compiled.json``, written here) and ``HIL_PURE_PYTHON`` is not set; the ``.py`` otherwise.

A hot module may have a ``.pxd`` beside its ``.py`` (Cython's augmenting declarations: an extension type with
typed attribute slots, C-typed locals); the ``.py`` stays plain Python, and the build finds the ``.pxd`` under the
module's package name (``_declarations``).

When it compiles: a wheel (``pip wheel .``, ``pip install .``) when Cython (a build requirement) and a C compiler
are there; an editable install (``make setup``) only with ``HIL_COMPILE=1`` (``make compile``), so that editing a
module in a checkout never needs a rebuild; ``HIL_COMPILE=0`` builds pure Python. Without Cython, without a
working C compiler, or when a module fails to compile, the build warns and installs those modules as .py only.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import sysconfig
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent

#: The modules compiled: the hot path of x3d_hover's and the CAN slice's stepping loops (docs/PERFORMANCE.md).
#: A package's ``__init__`` and ``hil.compiled`` itself are never compiled (they choose).
HOT = [
    # the framework's step: nodes, samples and wires, the engine's loop, the recorder, the checks' store
    "hil.node", "hil.exchange", "hil.engine.host", "hil.engine.local", "hil.engine.loop", "hil.engine.links",
    "hil.engine.watchdog", "hil.time.schedule", "hil.record.writer", "hil.checks.store", "hil.control.position",
    "hil.scenario.timeline",
    "hil.record.mcapwriter",  # the recording's per-sample records and order (C in its .pxd)
    # MAVLink: the emulated autopilot, the vehicle driver, the endpoint and the codec around pymavlink
    "hil.drivers.mavlink.autopilot", "hil.drivers.mavlink.vehicle", "hil.drivers.mavlink.endpoint",
    "hil.drivers.mavlink.codec", "hil.drivers.mavlink.pilot", "hil.drivers.mavlink.telemetry",
    "hil.drivers.mavlink.emulated", "hil.drivers.mavlink.device", "hil.drivers.mavlink.frames",
    "hil.drivers.mavlink.plant", "hil.drivers.mavlink.server", "hil.drivers.mavlink.setpoints",
    "hil.drivers.mavlink.x3d", "hil.drivers.mavlink.params", "hil.drivers.mavlink.link",
    # the FMU's blocks
    "hil.drivers.plant.block", "hil.drivers.plant.model", "hil.drivers.plant.calls",
    # CAN: the ports and the emulated medium, the frames' bits and logs, the slice's nodes and estimators
    "hil.drivers.can.port", "hil.drivers.can.medium", "hil.drivers.can.wire", "hil.drivers.can.logs",
    "hil.drivers.can.virtual", "hil.drivers.can.frame", "hil.drivers.can.bridge", "hil.drivers.can.motor_encoder",
    "hil.drivers.can.codec", "hil.estimation.encoder", "hil.control.pid",
]
#: The package-dir mapping of pyproject.toml, for the sources of the drivers' modules.
PACKAGE_DIRS = {"hil.drivers.can": "drivers/can", "hil.drivers.fmu": "drivers/fmu",
                "hil.drivers.mavlink": "drivers/mavlink", "hil.drivers.plant": "drivers/plant"}


def source(module: str) -> str:
    """The .py of a module, through the package-dir mapping."""
    package, _, name = module.rpartition(".")
    return f"{PACKAGE_DIRS.get(package, package.replace('.', '/'))}/{name}.py"

#: No value may change: IEEE double arithmetic exactly as the interpreter does it (no contraction into FMAs,
#: no fast-math), and Cython's directives that keep Python's semantics (annotations are not C types, Python
#: division and its ZeroDivisionError, negative indices, bound-checking).
#: -O1 -g0: a third of -O3 -g's compile time for 1.8 % more instructions a tick (x3d_hover, callgrind).
CFLAGS = ["-O1", "-g0", "-ffp-contract=off", "-fno-fast-math"]
DIRECTIVES = {"language_level": 3, "annotation_typing": False, "binding": True, "embedsignature": False,
              "always_allow_keywords": True, "cdivision": False, "infer_types": None}


def _wanted(editable: bool) -> bool:
    """HIL_COMPILE=1 compiles every build, 0 none; unset, a wheel compiles and an editable install does not."""
    flag = os.environ.get("HIL_COMPILE", "")
    return flag != "0" if flag else not editable


def _warn(text: str) -> None:
    print(f"hil: WARNING: {text}; hil runs as pure Python there", file=sys.stderr)


class OptionalBuildExt(build_ext):
    """build_ext that never fails the install: without Cython, without a working C compiler, or for a module
    that does not compile, a warning says so and those modules stay pure Python; the manifest of what did
    compile (module -> sha256 of its source) is written beside the package for hil/compiled.py."""

    def finalize_options(self):
        super().finalize_options()
        if self.parallel is None:
            self.parallel = os.cpu_count() or 1
        self.built: list[str] = []

    def run(self):
        if not _wanted(getattr(self, "editable_mode", False)):
            self.extensions = []
        try:
            super().run()
        except Exception as e:  # (a compiler that cannot even be set up, for one)
            _warn(f"the compiled path was not built ({e})")
        self._write_manifest()

    def build_extensions(self):
        if not self._compiler_works():
            _warn("no working C compiler: the compiled path was not built")
            return
        try:
            from Cython.Build import cythonize
        except ImportError:
            _warn("Cython is not installed: the compiled path was not built")
            return
        translated = cythonize(self.extensions, compiler_directives=DIRECTIVES, quiet=True,
                               build_dir=os.path.join(self.build_temp, "cython"), nthreads=self.parallel,
                               include_path=[self._declarations()])
        c_sources = {ext.name: ext.sources for ext in translated}
        for ext in self.extensions:  # (setuptools' own Extension objects, which it has prepared, keep their C)
            ext.sources = c_sources[ext.name]
        super().build_extensions()

    def _declarations(self) -> str:
        """A folder where Cython finds each hot module's ``.pxd`` (the C types of its extension types, beside its
        ``.py``) under the module's own name: the drivers' sources are mapped under ``hil.drivers`` (pyproject's
        package-dir), which Cython's search by module name does not know."""
        root = Path(self.build_temp, "pxd")
        for name in HOT:
            pxd = (ROOT / source(name)).with_suffix(".pxd")
            target = root.joinpath(*name.split(".")).with_suffix(".pxd")
            if not pxd.exists() and target.exists():  # deleted since the last build: its copy, and the C made
                target.unlink()                       # with it (cythonize sees no newer source), go too
                Path(self.build_temp, "cython", source(name)).with_suffix(".c").unlink(missing_ok=True)
            if pxd.exists():
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(pxd, target)  # (its time too: cythonize rebuilds a module whose .pxd is newer)
                for package in list(target.relative_to(root).parents)[:-1]:  # (Cython takes a folder for a package by it)
                    root.joinpath(package, "__init__.py").touch()
        return str(root)

    def build_extension(self, ext):
        try:
            super().build_extension(ext)
        except Exception as e:
            _warn(f"{ext.name} did not compile ({e})")
            return
        self.built.append(ext.name)

    def _compiler_works(self) -> bool:
        import tempfile

        with tempfile.TemporaryDirectory() as d:
            probe = Path(d, "probe.c")
            probe.write_text("int hil_probe(void) { return 0; }\n")
            try:
                self.compiler.compile([str(probe)], output_dir=d)
            except Exception:
                return False
        return True

    def _in_place(self) -> bool:
        return bool(self.inplace or getattr(self, "editable_mode", False))

    def _manifest(self) -> Path:
        return (ROOT if self._in_place() else Path(self.build_lib)) / "hil" / "_compiled.json"

    def _write_manifest(self):
        if self._in_place():  # (the manifest must name every .so beside a source: an earlier build's goes)
            self._manifest().unlink(missing_ok=True)
            keep = {(ROOT / source(m)).with_suffix(sysconfig.get_config_var("EXT_SUFFIX")) for m in self.built}
            for stray in {*ROOT.glob("hil/**/*.cpython-*.so"), *ROOT.glob("drivers/**/*.cpython-*.so")} - keep:
                stray.unlink()
        if not self.built:
            return
        import Cython

        modules = {m: hashlib.sha256((ROOT / source(m)).read_bytes()).hexdigest() for m in sorted(self.built)}
        self._manifest().parent.mkdir(parents=True, exist_ok=True)
        self._manifest().write_text(json.dumps({"compiler": f"Cython {Cython.__version__}", "modules": modules},
                                               indent=1) + "\n")

    def get_outputs(self):
        return super().get_outputs() + ([str(self._manifest())] if self.built else [])


# (HIL_COMPILE=0 declares none: a pure wheel is then py3-none-any, as without this file)
setup(ext_modules=[] if os.environ.get("HIL_COMPILE") == "0" else
      [Extension(name, [source(name)], extra_compile_args=CFLAGS) for name in HOT],
      cmdclass={"build_ext": OptionalBuildExt})
