"""The run's report process (hil.runner.report_process): real ``hil run`` commands and real matplotlib. The same
files as drawn in the run's own process; a figure that fails, or a report process that dies, is named and
the run's outcome stands; nothing of it outlives the run, Ctrl-C included; no fork, no report process."""

from __future__ import annotations

import dataclasses
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from hil.checks import ArrayStore
from hil.record import iter_messages
from hil.report.plots import Drawing, PlotSpec, draw
from hil.runner.report_process import TITLE, ReportProcess

ROOT = Path(__file__).resolve().parents[1]
SLICE = ROOT / "scenarios" / "motor_speed_pid.yaml"
MS = 1_000_000


def _report_processes(of: int) -> list[int]:
    """Live report processes of the ``hil run`` whose pid is ``of``."""
    mark = f"{TITLE} (of hil run, pid {of})".encode()
    found = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and (entry / "cmdline").read_bytes().startswith(mark):
                if (entry / "stat").read_text().split(") ", 1)[1][0] != "Z":
                    found.append(int(entry.name))
        except OSError:
            pass
    return found


def _hil_run(out: Path, *args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hil.cli", "run", str(SLICE), "--out", str(out), "-q", *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=240, env=dict(os.environ, **(env or {})))


def _masked(report: str) -> str:
    """report.md without what differs run to run (its id, wall time and speed, the bus's multicast group)."""
    report = re.sub(r"239\.\d+\.\d+\.\d+'?, port[ =]\d+", "GROUP", report)
    report = re.sub(r"motor_speed_pid-[0-9a-f]{8}", "RUN", report)
    return re.sub(r"\| (wall|speed) \| [^|]+ \|", r"| \1 | - |", report)


@pytest.mark.parametrize("layout", ["inproc", "procs"])
def test_the_report_process_draws_the_same_files_as_the_run_itself(tmp_path, layout):
    with_it = _hil_run(tmp_path / "a", "--set", "duration=200ms", "--layout", layout)
    without = _hil_run(tmp_path / "b", "--set", "duration=200ms", "--layout", layout, env={"HIL_REPORT_PROCESS": "off"})
    assert with_it.returncode == without.returncode == 1, with_it.stderr + without.stderr  # 200 ms: checks fail
    pngs = sorted(p.name for p in (tmp_path / "a" / "plots").iterdir())
    assert pngs == ["motor_omega.value.png", "pid_u.value.png", "speed_speed.value.png"]
    for name in pngs:
        assert (tmp_path / "a" / "plots" / name).read_bytes() == (tmp_path / "b" / "plots" / name).read_bytes(), name
    a, b = ((tmp_path / d / "report.md").read_text() for d in "ab")
    assert _masked(a) == _masked(b) and "not plotted" not in a and a.count("![") == 3
    html_a, html_b = ((tmp_path / d / "report.html").read_text() for d in "ab")
    images = [re.findall(r'src="(data:image/png;base64,[^"]+)"', h) for h in (html_a, html_b)]
    assert len(images[0]) == 3 and images[0] == images[1]
    assert "warning" not in with_it.stderr


def _drawings(tmp_path: Path) -> list[Drawing]:
    t = np.arange(100, dtype=np.int64) * MS
    good = ArrayStore({"plant/speed": (t, np.sin(t / 2e7)), "timeline/ref": (t[::10], np.ones(10))})
    bad = ArrayStore({"plant/speed": (t, np.ones(99))})  # lengths that disagree: matplotlib refuses the figure
    return [Drawing(PlotSpec("plant/speed", refs=("timeline/ref.value",), windows=((10 * MS, None),)), good,
                    tmp_path / "p" / f"good{i}.png") for i in range(3)] + [
        Drawing(PlotSpec("plant/speed"), bad, tmp_path / "p" / "bad.png")]


def test_a_figure_that_fails_is_named_and_the_others_are_drawn(tmp_path):
    drawings = _drawings(tmp_path)
    here = draw(drawings[:1] + drawings[3:])
    assert here[0] is None and here[1].startswith("ValueError: ")
    expected = drawings[0].path.read_bytes()
    drawings[0].path.unlink()
    proc = ReportProcess()
    try:
        got = proc.draw(drawings)  # four figures over the cores: each process's share, in order
    finally:
        proc.stop()
    assert got[:3] == [None, None, None] and got[3] == here[1]
    assert all(d.path.read_bytes() == expected for d in drawings[:3])
    # (its pipe closed, it may have exited by itself before the kill)
    assert proc.died in ("died of SIGKILL", "exited with code 0") and _report_processes(os.getpid()) == []


def test_a_report_process_that_died_is_named_and_the_page_is_written_here(tmp_path):
    proc = ReportProcess()
    os.kill(proc.pid, signal.SIGKILL)
    got = proc.draw(_drawings(tmp_path)[:2])
    assert got == ["the report process died of SIGKILL"] * 2 and proc.lost == "died of SIGKILL"
    md = tmp_path / "report.md"
    md.write_text("# t\n\n**Result: PASSED** — all 0 checks passed.\n")
    assert proc.page(md).read_text().startswith("<!DOCTYPE html>")
    proc.stop()


def test_a_report_process_that_hangs_is_stopped_named_and_the_page_is_written_here(tmp_path, monkeypatch):
    """A drawing that never returns (the forked processes' drawing of ``hang*.png`` blocks for good): the
    request times out, the process and its drawing helper are killed and reaped, its figures are named as
    not plotted, the page is written here."""
    import hil.runner.report_process as rp

    drawn = rp._outcome
    monkeypatch.setattr(rp, "_outcome", lambda ds: signal.pause() if ds[0].path.name.startswith("hang") else drawn(ds))
    proc = ReportProcess()
    good = _drawings(tmp_path)[:2]
    assert proc.draw(good) == [None, None]  # ready (matplotlib imported), drawing in two processes
    hang = [dataclasses.replace(d, path=d.path.with_name(f"hang{i}.png")) for i, d in enumerate(good)]
    proc.timeout = 0.5
    started = time.monotonic()
    got = proc.draw(hang)
    assert time.monotonic() - started < 60  # the timeout ended it, not the drawing
    why = "did not answer within 0.5 s (HIL_REPORT_TIMEOUT) and was stopped"
    assert got == [f"the report process {why}"] * 2 and proc.lost == proc.died == why
    deadline = time.monotonic() + 10
    while _report_processes(os.getpid()) and time.monotonic() < deadline:  # its drawing helper gets SIGTERM
        time.sleep(0.05)
    assert _report_processes(os.getpid()) == []  # killed, and its drawing helper with it
    with pytest.raises(ChildProcessError):
        os.waitpid(proc.pid, os.WNOHANG)  # and reaped
    md = tmp_path / "report.md"
    md.write_text("# t\n\n**Result: PASSED** — all 0 checks passed.\n")
    assert proc.page(md).read_text().startswith("<!DOCTYPE html>")
    proc.stop()
    assert proc.died == why


@pytest.mark.parametrize("value", ["soon", "0", "-3", "inf"])
def test_a_bad_report_timeout_is_invalid_input_naming_it(tmp_path, value):
    res = _hil_run(tmp_path / "o", "--set", "duration=50ms", env={"HIL_REPORT_TIMEOUT": value})
    assert res.returncode == 2, res.stdout + res.stderr
    assert f"HIL_REPORT_TIMEOUT={value!r}: not a positive number of seconds" in res.stdout + res.stderr
    assert not (tmp_path / "o").exists()  # nothing run, nothing written


def test_a_run_whose_report_process_died_names_it_and_keeps_its_outcome(tmp_path):
    """In the run's own process (as ``hil run`` does without a watching parent), the report process killed
    before the report: every figure is listed as not plotted naming how it died, the exit code is the
    checks', and the CLI warns."""
    code = textwrap.dedent(f"""
        import os, signal, sys
        from hil import cli
        from hil.runner import report_process
        proc = report_process.start()
        assert proc is not None
        os.kill(proc.pid, signal.SIGKILL)
        args = cli.build_parser().parse_args(["run", {str(SLICE)!r}, "--set", "duration=50ms", "--out",
                                              {str(tmp_path / 'o')!r}, "-q"])
        sys.exit(cli._run_one(args, cli.load_scenario(args), {str(tmp_path / 'o')!r}))
    """)
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert res.returncode == 1, res.stderr  # the checks' verdict on 50 ms, as without the report process
    report = (tmp_path / "o" / "report.md").read_text()
    assert report.count("not plotted (the report process died of SIGKILL)") == 3, report
    assert "warning: the report process died of SIGKILL; report.md lists" in res.stderr, res.stderr
    assert (tmp_path / "o" / "report.html").is_file() and (tmp_path / "o" / "junit.xml").is_file()


def test_no_report_process_where_forking_is_unsafe(tmp_path):
    code = textwrap.dedent("""
        import threading
        from hil.report.render import HERE
        from hil.runner import report_process
        stop = threading.Event()
        threading.Thread(target=stop.wait).start()
        try:
            assert report_process.start() is None and report_process.renderer() is HERE
        finally:
            stop.set()
        print("ok")
    """)
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stderr


def test_ctrl_c_ends_the_run_with_130_its_report_drawn_and_nothing_left(tmp_path):
    """Ctrl-C at a terminal signals the whole foreground group (the run's watcher and its report process)."""
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "run", str(SLICE), "--out", str(out), "-q",
                             "--clock", "realtime", "--set", "duration=30s"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    rec = out / "recording.mcap"
    while not (rec.exists() and next(iter_messages(str(rec)), None)):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    assert len(_report_processes(proc.pid)) == 1  # it is there, idle, while the run runs
    time.sleep(1.0)  # every plotted signal has samples by then (real time)
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    report = (out / "report.md").read_text()
    assert "**Result: INTERRUPTED**" in report and report.count("![") == 3 and "not plotted" not in report, report
    assert len(list((out / "plots").glob("*.png"))) == 3
    assert _report_processes(proc.pid) == []


def test_with_a_report_process_the_run_imports_neither_matplotlib_nor_markdown_it(tmp_path):
    """What the report process is for: the run's own process never pays for the report's libraries."""
    code = textwrap.dedent(f"""
        import sys
        from hil.runner import report_process
        assert report_process.start() is not None
        from hil.scenario.loader import load
        from hil.runner.run import run
        res = run(load({str(SLICE)!r}, overrides=["duration=50ms"]), out_dir={str(tmp_path / 'o')!r})
        report_process.stop()
        print(res.exit_code, sorted(m for m in ("matplotlib", "markdown_it", "PIL") if m in sys.modules))
    """)
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert res.returncode == 0 and res.stdout.split() == ["1", "[]"], res.stdout + res.stderr
    assert len(list((tmp_path / "o" / "plots").glob("*.png"))) == 3
