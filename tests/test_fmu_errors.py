"""FMU error paths found with broken copies of FMUs: a truncated library (SIGBUS when loaded), a library that
crashes its loader, a binary for another machine type, a zip with a CRC error, a library that needs a missing
dependency; ``fmi_logging`` lines in the recording and the report; one-line errors; a procs run whose FMU
failed at start. Every broken FMU here is a real copy of a built one with one thing damaged."""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile

import pytest
from rich.console import Console

from hil.drivers.plant import binary
from hil.drivers.plant.build import fmu_path
from hil.drivers.fmu.info import info
from hil.drivers.plant.model import FmuError, FmuModel
from hil.record.reader import read_samples
from hil.runner import run
from hil.scenario.loader import validate

LIB = "binaries/linux64/dc_motor.so"


def _copy(dst, change, *, stored=False):
    """The dc_motor FMU with its library replaced by ``change(bytes)``."""
    with zipfile.ZipFile(fmu_path("dc_motor")) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            zout.writestr(item.filename, change(data) if item.filename == LIB else data,
                          compress_type=zipfile.ZIP_STORED if stored else zipfile.ZIP_DEFLATED)
    return dst


def _truncated(tmp_path):
    return _copy(tmp_path / "truncated.fmu", lambda d: d[:9000])


def _compiled(tmp_path, name, source, *flags):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    c = tmp_path / f"{name}.c"
    c.write_text(source)
    so = tmp_path / f"{name}.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(so), str(c), *flags], check=True, capture_output=True)
    return so.read_bytes()


def _cli(tmp_path, *args, tmpdir=None):
    env = {**os.environ, "TMPDIR": str(tmpdir)} if tmpdir else None
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], cwd=tmp_path, capture_output=True, text=True,
                          timeout=180, env=env)


def _scenario(tmp_path, fmu, extra=""):
    (tmp_path / "s.yaml").write_text(
        "name: broken\nduration: 20ms\nrig:\n  nodes:\n    - {name: plant, type: fmu, period: 1ms, "
        f"params: {{fmu: {fmu}{extra}}}}}\n")
    return "s.yaml"


# -- the library: checked before this process loads it ----------------------------------------------------
def test_a_truncated_library_is_named_not_a_sigbus(tmp_path):
    """Loading the truncated copy in this process would die with SIGBUS (checked in a child below); the ELF
    header check names it instead, before anything is mapped."""
    path = _truncated(tmp_path)
    lib = tmp_path / "lib.so"
    lib.write_bytes(zipfile.ZipFile(path).read(LIB))
    child = subprocess.run([sys.executable, "-c", f"import ctypes; ctypes.CDLL({str(lib)!r})"], capture_output=True)
    assert child.returncode < 0  # the crash this guards against (SIGBUS here)
    assert "truncated (9000 bytes" in binary.elf_problem(str(lib))
    with pytest.raises(FmuError) as exc:
        FmuModel(path)
    text = str(exc.value)
    assert text.startswith(f"FMU {path}: load failed: its binary {LIB} does not load here: it is truncated")
    assert "\n" not in text and "hil-fmu-" not in text


def test_a_library_that_crashes_its_loader_is_caught_in_a_child_process(tmp_path):
    crash = _compiled(tmp_path, "crash", "#include <signal.h>\n"
                      "__attribute__((constructor)) static void boom(void) { raise(SIGSEGV); }\n")
    path = _copy(tmp_path / "crash.fmu", lambda d: crash)
    with pytest.raises(FmuError, match="killed a test process with SIGSEGV"):
        FmuModel(path)


def test_a_binary_for_another_machine_is_named_as_such(tmp_path):
    def arm(d):
        b = bytearray(d)
        b[18:20] = (183).to_bytes(2, "little")  # e_machine: EM_AARCH64
        return bytes(b)

    path = _copy(tmp_path / "arm.fmu", arm)
    with pytest.raises(FmuError, match="it is built for AArch64 .ARM 64-bit., this machine is x86-64"):
        FmuModel(path)
    buf = io.StringIO()
    assert info(str(path), Console(file=buf, width=400)) == 3
    assert "built for AArch64" in buf.getvalue()


def test_a_missing_dependency_names_the_fmu_not_the_deleted_temporary_copy(tmp_path):
    _compiled(tmp_path, "libhilmissing", "int hil_missing(void) { return 1; }\n")
    lib = _compiled(tmp_path, "needs", "int hil_missing(void);\nint f(void) { return hil_missing(); }\n",
                    f"-L{tmp_path}", "-lhilmissing")
    os.remove(tmp_path / "libhilmissing.so")
    path = _copy(tmp_path / "needs.fmu", lambda d: lib)
    with pytest.raises(FmuError) as exc:
        FmuModel(path)
    text = str(exc.value)
    assert "libhilmissing.so: cannot open shared object file" in text and "hil-fmu-" not in text


def test_probe_verdicts_are_cached_by_content():
    with zipfile.ZipFile(fmu_path("dc_motor")) as zf, tempfile.TemporaryDirectory() as tmp:
        lib = zf.extract(LIB, tmp)
        binary._VERDICTS.clear()
        assert binary.load_problem(lib) is None
        assert list(binary._VERDICTS.values()) == [None]


# -- the command line: exit codes, outputs, no temporary folders -----------------------------------------
def test_hil_run_on_a_truncated_library_exits_3_with_outputs_and_no_temporary_folder(tmp_path):
    _truncated(tmp_path)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = _cli(tmp_path, "run", _scenario(tmp_path, "truncated.fmu"), "--out", "out", tmpdir=tmp)
    assert proc.returncode == 3, proc.stderr
    line = next(ln for ln in proc.stdout.splitlines() + proc.stderr.splitlines() if "run-time fault" in ln)
    assert "truncated.fmu: load failed" in line and "it is truncated" in line
    for f in ("error.log", "junit.xml", "report.md"):
        assert (tmp_path / "out" / f).is_file(), f
    assert "truncated.fmu" in (tmp_path / "out" / "junit.xml").read_text()
    assert list(tmp.iterdir()) == []


def test_hil_fmu_info_on_a_truncated_library_exits_3_and_leaves_no_temporary_folder(tmp_path):
    _truncated(tmp_path)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = _cli(tmp_path, "fmu", "info", "truncated.fmu", tmpdir=tmp)
    assert proc.returncode == 3, proc.stderr
    assert "it is truncated" in proc.stdout and "Traceback" not in proc.stdout + proc.stderr
    assert list(tmp.iterdir()) == []


@pytest.mark.parametrize("stored", [True, False], ids=["crc", "deflate"])
def test_a_corrupt_archive_is_a_clear_error_and_leaves_nothing_behind(tmp_path, stored):
    """A flipped byte in the library's member: a CRC error (stored member) or corrupt deflate data."""
    src = tmp_path / "ok.fmu"
    _copy(src, lambda d: d, stored=stored)
    with zipfile.ZipFile(src) as zf:
        member = zf.getinfo(LIB)
    data = bytearray(src.read_bytes())
    start = member.header_offset + 30 + len(member.filename.encode()) + len(member.extra)
    data[start + 200] ^= 0xFF
    (tmp_path / "bad.fmu").write_bytes(bytes(data))
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = _cli(tmp_path, "fmu", "info", "bad.fmu", tmpdir=tmp)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "the archive is corrupt" in proc.stdout and "Traceback" not in proc.stdout + proc.stderr
    if stored:
        assert "Bad CRC-32" in proc.stdout
    proc = _cli(tmp_path, "run", _scenario(tmp_path, "bad.fmu"), "--out", "out", tmpdir=tmp)
    assert proc.returncode == 3 and "extract failed: the archive is corrupt" in proc.stdout + proc.stderr
    assert list(tmp.iterdir()) == []


def test_a_procs_run_whose_fmu_failed_at_start_simulated_nothing(tmp_path):
    path = _truncated(tmp_path)
    doc = {"name": "dead", "duration": "0.1s", "rig": {"nodes": [
        {"name": "plant", "type": "fmu", "period": "1ms", "params": {"fmu": str(path)}}]},
        "outputs": {"junit": False, "report": False}}
    res = run(validate(doc), layout="procs", out_dir=str(tmp_path / "out"), console=Console(file=io.StringIO()))
    assert res.exit_code == 3 and "it is truncated" in res.error
    assert res.sim_s == 0


# -- log lines --------------------------------------------------------------------------------------------
def test_fmi_logging_lines_are_recorded_and_in_the_report(tmp_path):
    doc = {"name": "logs", "duration": "10ms", "rig": {"nodes": [
        {"name": "plant", "type": "fmu", "period": "1ms", "params": {"fmu": "bouncing_ball_fmi3", "fmi_logging": True}}]},
        "outputs": {"junit": False, "report": True}}
    res = run(validate(doc), out_dir=str(tmp_path / "out"), console=Console(file=io.StringIO()))
    assert res.exit_code == 0, res.error
    logs = read_samples(res.recording, keep=lambda t: t == "plant/log")["plant/log"]
    assert logs and b"debug logging on" in logs[0][2]
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Node logs" in report and "| plant | info | FMU logEvents: debug logging on |" in report
    doc["rig"]["nodes"][0]["params"]["fmi_logging"] = False  # off: nothing recorded
    res = run(validate(doc), out_dir=str(tmp_path / "off"), console=Console(file=io.StringIO()))
    assert "plant/log" not in read_samples(res.recording, keep=lambda t: t == "plant/log")


def test_fmu_errors_are_one_line_with_the_fmu_log(tmp_path):
    doc = {"name": "neg", "duration": "10ms", "rig": {"nodes": [
        {"name": "plant", "type": "fmu", "period": "1ms", "params": {"fmu": "dc_motor", "parameters": {"J": -1.0}}}]},
        "outputs": {"junit": False, "report": False}}
    res = run(validate(doc), out_dir=str(tmp_path / "out"), console=Console(file=io.StringIO()))
    assert res.exit_code == 3 and "\n" not in res.error
    assert "returned error at t = 0 s; FMU log: [ERROR] logStatusError: parameter J = -1 is invalid" in res.error


# -- the default experiment -------------------------------------------------------------------------------
def test_the_default_experiment_gives_the_fmu_start_time_and_tolerance(tmp_path):
    from hil.drivers.fmu.node import FmuNode
    from hil.testing import Harness

    with zipfile.ZipFile(fmu_path("dc_motor")) as zin, zipfile.ZipFile(tmp_path / "m.fmu", "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'<DefaultExperiment startTime="0"', b'<DefaultExperiment startTime="2" tolerance="1e-7"')
                assert b'startTime="2"' in data
            zout.writestr(item, data)
    for params, start in [({}, 2.0), ({"start_time": 0.5}, 0.5)]:
        node = FmuNode("plant", FmuNode.Params(fmu=str(tmp_path / "m.fmu"), **params))
        with Harness(node) as h:
            h.run(until="3ms")  # steps at 0, 1, 2 ms: the FMU advanced to 2 ms past its start
            assert node.model.time == pytest.approx(start + 0.002, abs=1e-12)
            assert node.model.tolerance == 1e-7


def test_hil_fmu_info_shows_array_dimensions():
    buf = io.StringIO()
    assert info("all_types_fmi3", Console(file=buf, width=300)) == 0
    rows = {line.split("│")[1].strip(): line for line in buf.getvalue().splitlines() if line.count("│") > 3}
    assert "Float64[3]" in rows["vec_in"] and "Int16[2]" in rows["offsets"] and "Float64[3]" in rows["gains"]
    assert rows["integral"].split("│")[4].strip() == "Float64"  # a scalar has no dimensions
