"""Build the C source FMUs in ``fmus/`` into ``*.fmu`` files: ``build/fmus/`` in a source checkout, a user
cache folder in an installed package.

Run it as ``python -m hil.drivers.plant.build`` (``make fmus`` does that).

Where the sources are: the package ``hil.drivers.plant.sources``, found through ``importlib.resources``. In a
source checkout (editable install) it is the repository's top-level ``fmus/`` folder, mapped by
``pyproject.toml``; in a wheel it is ``hil/drivers/plant/sources/`` (package data).

Where the FMUs go (``BUILD_DIR``, fixed at import):

* ``$HIL_FMU_CACHE`` when it is set (any layout);
* else ``<repo>/build/fmus/`` when the sources are a checkout's ``fmus/`` (a ``pyproject.toml`` beside it);
* else ``$XDG_CACHE_HOME/hil/fmus/<hil version>/`` (default ``~/.cache/hil/fmus/<version>/``): an installed
  package builds each FMU there on first use (``fmu_path``), gcc required.

Convention (one folder per plant)::

    fmus/<name>/modelDescription.xml        FMI 2.0 co-simulation (or model exchange only); modelIdentifier == <name>;
                                            <CoSimulation><SourceFiles><File name="<name>.c"/>...
    fmus/<name>/sources/*.c, *.h            the C sources (the files named in <SourceFiles> are compiled)
    fmus/<name>/fmi3/modelDescription.xml   optional FMI 3.0 variant, modelIdentifier == <name>_fmi3
    fmus/<name>/fmi3/sources/*.c, *.h       its sources (all *.c are compiled); optional buildDescription.xml

Output::

    BUILD_DIR/<name>.fmu                    modelDescription.xml, sources/, binaries/linux64/<name>.so
    BUILD_DIR/<name>_fmi3.fmu               modelDescription.xml, sources/, binaries/x86_64-linux/<id>.so

Each FMU is compiled directly with gcc against the FMI headers that fmpy ships (``<fmpy>/c-code``), then
zipped (deterministically: sorted entries, fixed timestamps). An FMU is rebuilt only when its output is
older than one of its inputs (its folder's files, or this build script); ``--force`` rebuilds anyway.
A file lock in ``BUILD_DIR`` serialises concurrent builds.
The shared library is loaded once after compiling to check that it exports every required FMI function.
"""

from __future__ import annotations

import argparse
import ctypes
import fcntl
import importlib.metadata
import importlib.resources
import os
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

SOURCES_PACKAGE = "hil.drivers.plant.sources"


def sources_dir() -> Path:
    """The folder of the FMU sources: the package ``hil.drivers.plant.sources`` (a checkout's ``fmus/``)."""
    src = Path(str(importlib.resources.files(SOURCES_PACKAGE)))
    if not src.is_dir():
        raise RuntimeError(f"{SOURCES_PACKAGE} is not a folder on disk ({src}); install hil unzipped")
    return src.resolve()


def checkout_root(src: Path) -> Path | None:
    """The repository holding ``src`` when ``src`` is a source checkout's ``fmus/`` folder, else None."""
    root = src.parent
    if src.name == "fmus" and (root / "pyproject.toml").is_file():
        return root
    return None


def _version() -> str:
    try:
        return importlib.metadata.version("hil")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def build_dir(src: Path) -> Path:
    """Where the FMUs of ``src`` go: ``$HIL_FMU_CACHE``, a checkout's ``build/fmus``, or the user cache."""
    if os.environ.get("HIL_FMU_CACHE"):
        return Path(os.environ["HIL_FMU_CACHE"]).expanduser().resolve()
    root = checkout_root(src)
    if root is not None:
        return root / "build" / "fmus"
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache").expanduser()
    return cache / "hil" / "fmus" / _version()


FMUS_DIR = sources_dir()
REPO = checkout_root(FMUS_DIR)  # None in an installed package
BUILD_DIR = build_dir(FMUS_DIR)

FMI2_REQUIRED = (
    "fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance "
    "fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate fmi2Reset "
    "fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger fmi2SetBoolean "
    "fmi2SetString fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate fmi2SerializedFMUstateSize "
    "fmi2SerializeFMUstate fmi2DeSerializeFMUstate fmi2GetDirectionalDerivative "
    "fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives fmi2DoStep fmi2CancelStep fmi2GetStatus "
    "fmi2GetRealStatus fmi2GetIntegerStatus fmi2GetBooleanStatus fmi2GetStringStatus"
).split()

#: What a model-exchange-only FMI 2.0 FMU exports instead of the co-simulation functions.
FMI2_CS_ONLY = ("fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives fmi2DoStep fmi2CancelStep fmi2GetStatus "
                "fmi2GetRealStatus fmi2GetIntegerStatus fmi2GetBooleanStatus fmi2GetStringStatus").split()
FMI2_ME = ("fmi2EnterEventMode fmi2NewDiscreteStates fmi2EnterContinuousTimeMode fmi2CompletedIntegratorStep "
           "fmi2SetTime fmi2SetContinuousStates fmi2GetDerivatives fmi2GetEventIndicators fmi2GetContinuousStates "
           "fmi2GetNominalsOfContinuousStates").split()

FMI3_REQUIRED = (
    "fmi3GetVersion fmi3SetDebugLogging fmi3InstantiateCoSimulation fmi3FreeInstance "
    "fmi3EnterInitializationMode fmi3ExitInitializationMode fmi3Terminate fmi3Reset "
    "fmi3GetFloat64 fmi3SetFloat64 fmi3DoStep"
).split()


def _rel(p: Path) -> str:
    """``p`` relative to the repository when it is inside it (for messages)."""
    try:
        return str(p.relative_to(REPO)) if REPO is not None else str(p)
    except ValueError:
        return str(p)


class BuildError(Exception):
    """A FMU could not be built; the message says which and why (gcc's stderr included)."""


class UnknownFmu(BuildError):
    """A name given to --only / fmu_path() matches no folder in fmus/."""


@dataclass
class FmuTarget:
    name: str  # output stem: <name> or <name>_fmi3
    src_dir: Path  # folder holding modelDescription.xml and sources/
    fmi_version: int
    model_identifier: str = ""
    compile_files: list[str] = field(default_factory=list)
    interfaces: list[str] = field(default_factory=list)

    @property
    def output(self) -> Path:
        return BUILD_DIR / f"{self.name}.fmu"

    @property
    def platform(self) -> str:
        return "linux64" if self.fmi_version == 2 else "x86_64-linux"

    def inputs(self) -> list[Path]:
        files = [self.src_dir / "modelDescription.xml", Path(__file__).resolve(), *common_headers()]
        src = self.src_dir / "sources"
        if src.is_dir():
            files += [p for p in src.rglob("*") if p.is_file()]
        bd = self.src_dir / "buildDescription.xml"
        if bd.is_file():
            files.append(bd)
        return files

    def up_to_date(self) -> bool:
        if not self.output.is_file():
            return False
        out_m = self.output.stat().st_mtime_ns
        return all(p.stat().st_mtime_ns <= out_m for p in self.inputs())


def common_headers() -> list[Path]:
    """Headers shared by several plants (``fmus/common/*.h``); each FMU's sources get a copy, so it stays
    self-contained."""
    return sorted((FMUS_DIR / "common").glob("*.h"))


def fmi_include_dir() -> Path:
    """The folder holding fmi2Functions.h / fmi3Functions.h shipped by fmpy."""
    import fmpy

    inc = Path(os.path.dirname(fmpy.__file__)) / "c-code"
    if not (inc / "fmi2Functions.h").is_file():
        raise BuildError(f"FMI headers not found: {inc}/fmi2Functions.h (is fmpy installed?)")
    return inc


def discover(fmus_dir: Path = FMUS_DIR) -> dict[str, FmuTarget]:
    """All buildable FMUs under ``fmus_dir``, keyed by output stem."""
    targets: dict[str, FmuTarget] = {}
    if not fmus_dir.is_dir():
        return targets
    for d in sorted(p for p in fmus_dir.iterdir() if p.is_dir()):
        if (d / "modelDescription.xml").is_file():
            targets[d.name] = FmuTarget(d.name, d, 2)
        if (d / "fmi3" / "modelDescription.xml").is_file():
            targets[f"{d.name}_fmi3"] = FmuTarget(f"{d.name}_fmi3", d / "fmi3", 3)
    return targets


def _parse(target: FmuTarget) -> None:
    md = target.src_dir / "modelDescription.xml"
    try:
        root = ET.parse(md).getroot()
    except ET.ParseError as e:
        raise BuildError(f"{target.name}: {_rel(md)} is not well-formed XML: {e}") from None
    kinds = ("CoSimulation", "ModelExchange", "ScheduledExecution")
    cs = next((root.find(k) for k in kinds if root.find(k) is not None), None)
    if cs is None:
        raise BuildError(f"{target.name}: {_rel(md)} has no <CoSimulation>, <ModelExchange> or <ScheduledExecution> element")
    target.interfaces = [k for k in kinds if root.find(k) is not None]
    mid = cs.get("modelIdentifier", "")
    expected = target.name
    if mid != expected:
        raise BuildError(
            f"{target.name}: modelIdentifier is {mid!r} in {_rel(md)}, expected {expected!r}"
        )
    target.model_identifier = mid
    src = target.src_dir / "sources"
    if target.fmi_version == 2:
        files = [f.get("name", "") for f in cs.findall("SourceFiles/File")]
        if not files:
            raise BuildError(
                f"{target.name}: no <SourceFiles><File name=.../></SourceFiles> in <{cs.tag}> "
                f"of {_rel(md)}"
            )
    else:
        files = sorted(p.name for p in src.glob("*.c"))
    missing = [f for f in files if not (src / f).is_file()]
    if missing or not files:
        raise BuildError(f"{target.name}: source file(s) missing in {_rel(src)}: {missing or '*.c'}")
    target.compile_files = [f for f in files if f.endswith(".c")]


def _check_exports(so: Path, target: FmuTarget) -> None:
    lib = ctypes.CDLL(str(so))
    if target.fmi_version == 2 and "CoSimulation" not in target.interfaces:
        required = [f for f in FMI2_REQUIRED if f not in FMI2_CS_ONLY] + FMI2_ME
    else:
        required = FMI2_REQUIRED if target.fmi_version == 2 else FMI3_REQUIRED
    missing = [fn for fn in required if not hasattr(lib, fn)]
    if missing:
        raise BuildError(f"{target.name}: the compiled library does not export {', '.join(missing)}")


def _zip_dir(stage: Path, out: Path) -> None:
    tmp = out.with_suffix(".fmu.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted(stage.rglob("*")):
            if p.is_file():
                info = zipfile.ZipInfo(p.relative_to(stage).as_posix(), date_time=(2020, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                zf.writestr(info, p.read_bytes())
    os.replace(tmp, out)


def build_one(target: FmuTarget, cc: str | None = None) -> Path:
    """Compile and package one FMU; raises BuildError on any failure."""
    _parse(target)
    cc = cc or os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise BuildError(f"C compiler {cc!r} not found (set CC or install gcc)")
    inc = fmi_include_dir()
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{target.name}-", dir=BUILD_DIR) as tmpd:
        stage = Path(tmpd)
        shutil.copy2(target.src_dir / "modelDescription.xml", stage / "modelDescription.xml")
        shutil.copytree(target.src_dir / "sources", stage / "sources")
        for header in common_headers():
            if not (stage / "sources" / header.name).exists():
                shutil.copy2(header, stage / "sources" / header.name)
        if (target.src_dir / "buildDescription.xml").is_file():
            shutil.copy2(target.src_dir / "buildDescription.xml", stage / "sources" / "buildDescription.xml")
        bindir = stage / "binaries" / target.platform
        bindir.mkdir(parents=True)
        so = bindir / f"{target.model_identifier}.so"
        cmd = [
            cc, "-O2", "-shared", "-fPIC", "-std=gnu11", "-Wall",
            "-Wl,--no-undefined",
            "-I", str(inc), "-I", str(target.src_dir / "sources"), "-I", str(FMUS_DIR / "common"),
            "-o", str(so),
            *[str(target.src_dir / "sources" / f) for f in target.compile_files],
            "-lm",
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(
                f"{target.name}: {cc} failed (exit {proc.returncode})\n  command: {' '.join(cmd)}\n"
                f"{proc.stderr.strip()}"
            )
        if proc.stderr.strip():
            print(f"warning: {target.name}: compiler warnings:\n{proc.stderr.strip()}", file=sys.stderr)
        _check_exports(so, target)
        _zip_dir(stage, target.output)
    return target.output


@contextmanager
def _lock():
    """Serialise builds across processes (parallel test workers asking for the same FMU)."""
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    with open(BUILD_DIR / ".lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def build(only: list[str] | None = None, force: bool = False, quiet: bool = False,
          validate: bool = False) -> list[Path]:
    """Build the FMUs (all, or those named in ``only``); returns their paths. Raises BuildError."""
    targets = discover()
    if only:
        unknown = [n for n in only if n not in targets]
        if unknown:
            raise UnknownFmu(
                f"unknown FMU(s) {', '.join(unknown)}; known: {', '.join(targets) or '(none in fmus/)'}"
            )
        targets = {n: targets[n] for n in only}
    out: list[Path] = []
    errors: list[str] = []
    with _lock():
        stale = [n for n, t in targets.items() if force or not t.up_to_date()]
        # gcc runs in a subprocess, so threads compile the stale FMUs in parallel
        with ThreadPoolExecutor(max_workers=min(8, os.cpu_count() or 1, max(1, len(stale)))) as pool:
            futures = {n: pool.submit(_timed_build, targets[n]) for n in stale}
        for name, t in targets.items():
            rel = _rel(t.output)
            try:
                if name in futures:
                    elapsed = futures[name].result()
                    if not quiet:
                        print(f"built       {name:<16} {rel}  ({elapsed:.2f} s)")
                elif not quiet:
                    print(f"up to date  {name:<16} {rel}")
                if validate:
                    from fmpy.validation import validate_fmu

                    problems = validate_fmu(str(t.output))
                    if problems:
                        raise BuildError(f"{name}: fmpy validation failed:\n  " + "\n  ".join(problems))
            except BuildError as e:
                if not quiet:
                    print(f"FAILED      {name:<16} (see below)")
                errors.append(str(e))
                continue
            out.append(t.output)
    if errors:
        raise BuildError(f"{len(errors)} FMU(s) failed:\n" + "\n".join(errors))
    return out


def _timed_build(t: FmuTarget) -> float:
    t0 = time.perf_counter()
    build_one(t)
    return time.perf_counter() - t0


def fmu_path(name: str) -> Path:
    """Path of ``BUILD_DIR/<name>.fmu`` (``build/fmus/<name>.fmu`` in a checkout), building it first if it
    is missing or outdated."""
    targets = discover()
    if name not in targets:
        raise UnknownFmu(f"unknown FMU {name!r}; known: {', '.join(targets) or '(none in fmus/)'}")
    t = targets[name]
    if not t.up_to_date():
        build([name], quiet=True)
    return t.output


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.drivers.plant.build", description=__doc__.split("\n")[0])
    ap.add_argument("--force", action="store_true", help="rebuild even when up to date")
    ap.add_argument("--only", action="append", metavar="NAME", help="build only this FMU (repeatable)")
    ap.add_argument("--validate", action="store_true", help="run fmpy.validation on each FMU")
    ap.add_argument("--list", action="store_true", help="list the FMUs found in fmus/ and exit")
    ap.add_argument("-q", "--quiet", action="store_true")
    a = ap.parse_args(argv)
    if a.list:
        for n, t in discover().items():
            print(f"{n:<16} FMI {t.fmi_version}  {_rel(t.src_dir)}")
        return 0
    t0 = time.perf_counter()
    try:
        paths = build(a.only, force=a.force, quiet=a.quiet, validate=a.validate)
    except UnknownFmu as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except BuildError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    if not a.quiet:
        print(f"{len(paths)} FMU(s) in {_rel(BUILD_DIR)} ({time.perf_counter() - t0:.2f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
