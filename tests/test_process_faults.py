"""Process faults: a node that raises, hangs, exits or dies in each phase, in each layout and clock; a run
interrupted (Ctrl-C, SIGTERM) or killed; a full disk, an unwritable folder, taken ports. Every case ends with
the right exit code, its outputs written, and no process left behind. Real processes, real Zenoh."""

from __future__ import annotations

import os
import resource
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from hil.record import iter_messages, read_samples
from hil.runner import FAULT, INTERRUPTED, run
from hil.runner.report_process import TITLE
from hil.runner.run import INVALID
from hil.scenario import load
from hil.scenario.errors import ScenarioError
from tests.conftest import ROOT, SCENARIOS, hil_cli

FAULTY = """\
name: faulty
duration: {duration}
stall_timeout: 0.3
clock: {clock}
rig:
  nodes:
    - {{name: good, type: "tests.nodes:Counter", period: 1ms}}
    - {{name: bad, type: "tests.nodes:Fault", period: 1ms, params: {{phase: {phase}, do: {do}, at_step: {at_step}}}}}
wiring:
  - good/out -> good/inp
"""

def _scenario(tmp_path, *, phase="step", do="raise", clock="virtual", duration="100ms", at_step=10, **nodes) -> Path:
    text = FAULTY.format(phase=phase, do=do, clock=clock, duration=duration, at_step=at_step)
    if clock == "realtime":  # (about the faults, not the pacing: a busy machine may skip steps)
        text += "realtime: {max_late_steps: 100%}\n"
    if nodes.get("alone"):  # only the faulty node (one node process in procs)
        text = text.replace('    - {name: good, type: "tests.nodes:Counter", period: 1ms}\n', "").replace(
            "  - good/out -> good/inp\n", "").replace("wiring:\n", "wiring: []\n")
    path = tmp_path / f"{phase}-{do}-{clock}.yaml"
    path.write_text(text)
    return path


def _strictly_readable(path) -> int:
    """Messages in a recording opened by the strict reader (it wants the summary a finished file has)."""
    with open(path, "rb") as f:
        return make_reader(f).get_summary().statistics.message_count


def _outputs_written(out: Path, error_words: list[str]) -> None:
    junit, report = (out / "junit.xml").read_text(), (out / "report.md").read_text()
    for words in error_words:
        assert words in junit and words in report, (words, report[:400])
    assert (out / "error.log").exists() or "interrupted" in report


def _left_behind(out: Path) -> list[int]:
    """Processes of a run still alive: the node processes name its plan file on their command line."""
    plan = str(out / "plan.json").encode()
    pids = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and plan in (entry / "cmdline").read_bytes():
                pids.append(int(entry.name))
        except OSError:
            pass
    return pids


def _args(pid: int) -> list[bytes]:
    """A process's command line as words: NUL-separated when exec'd, one title when forked (setproctitle)."""
    return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b" ", b"\0").split(b"\0")


def _gone(out: Path, within_s: float) -> list[int]:
    deadline = time.monotonic() + within_s
    while (left := _left_behind(out)) and time.monotonic() < deadline:
        time.sleep(0.05)
    return left


# -- one process: every phase, both clocks --------------------------------------------------------------


@pytest.mark.parametrize("clock", ["virtual", "realtime"])
@pytest.mark.parametrize("phase,do", [(p, d) for p in ("open", "start", "step", "stop") for d in ("raise", "hang")]
                         + [("step", "exit")])
def test_a_fault_in_any_phase_is_exit_3_with_outputs(tmp_path, clock, phase, do):
    out = tmp_path / "o"
    res = run(load(_scenario(tmp_path, phase=phase, do=do, clock=clock)), out_dir=str(out))
    assert res.exit_code == FAULT, res.error
    assert "'bad'" in res.error and phase in res.error, res.error
    words = {"raise": "injected failure", "hang": "did not return within 0.3 s", "exit": "sys.exit(5)"}[do]
    assert words in res.error
    _outputs_written(out, [words])
    assert _strictly_readable(out / "recording.mcap") == res.samples
    if phase in ("step", "stop"):  # what came before the fault is kept (real time may skip late steps)
        assert len(read_samples(res.recording)["good/out"]) >= (9 if clock == "virtual" else 1)


@pytest.mark.parametrize("phase", ["init", "setup"])
@pytest.mark.parametrize("do", ["raise", "hang"])
def test_a_fault_while_declaring_is_named_at_validation(tmp_path, phase, do):
    """Nodes are declared (constructed, set up) when the scenario is validated: a hang there is named too."""
    t0 = time.monotonic()
    with pytest.raises(ScenarioError) as info:
        load(_scenario(tmp_path, phase=phase, do=do))
    assert "rig.nodes[1]" in str(info.value) and "'bad'" in str(info.value)
    assert time.monotonic() - t0 < 5


def test_failure_in_stop_after_another_failure_is_reported_too(tmp_path):
    path = _scenario(tmp_path, phase="stop", do="raise").read_text().replace(
        "wiring:", '    - {name: crash, type: "tests.nodes:Crash", period: 1ms, params: {at_step: 5}}\nwiring:')
    (tmp_path / "both.yaml").write_text(path)
    res = run(load(tmp_path / "both.yaml"), out_dir=str(tmp_path / "o"))
    assert res.exit_code == FAULT
    assert "sensor unplugged" in res.error and "failed in stop" in res.error and "injected failure" in res.error


def test_a_node_that_ignores_interruption_gets_the_last_resort_with_outputs(tmp_path):
    """The watchdog's last resort (the node swallows its interruption) still writes junit, report and a
    recording the strict reader opens."""
    out = tmp_path / "o"
    proc = hil_cli("run", _scenario(tmp_path, do="wedge"), "--out", out, "-q", timeout=60)
    assert proc.returncode == FAULT, proc.stderr
    assert "ignores interruption" in proc.stderr
    _outputs_written(out, ["'bad'", "did not return within 0.3 s"])
    assert _strictly_readable(out / "recording.mcap") >= 18


def test_a_stalled_node_off_the_main_thread_is_exit_3_and_the_main_thread_is_left_alone(tmp_path):
    """A sweep's point runs on a Dask worker's thread: the watchdog interrupts that thread, never the main one
    (a SIGINT there took the whole worker down, and the point came back lost instead of exit 3)."""
    import threading

    got: dict = {}
    worker = threading.Thread(target=lambda: got.update(res=run(load(_scenario(tmp_path, do="spin")),
                                                                  out_dir=str(tmp_path / "o"))))
    try:
        worker.start()
        worker.join(30)
    except KeyboardInterrupt:  # what the old watchdog sent to the main thread
        pytest.fail("the watchdog interrupted the main thread")
    assert not worker.is_alive()
    res = got["res"]
    assert res.exit_code == FAULT and "'bad'" in res.error and "did not return within 0.3 s" in res.error, res.error
    _outputs_written(tmp_path / "o", ["did not return within 0.3 s"])


@pytest.mark.parametrize("do", ["abort", "hard_exit"])
def test_a_hard_exit_in_one_process_is_exit_3_with_outputs(tmp_path, do):
    """No handler sees os.abort() or os._exit(): `hil run` watches the run from a parent process, which
    writes the outputs (the recording recovered) and exits 3."""
    out = tmp_path / "o"
    proc = hil_cli("run", _scenario(tmp_path, do=do), "--out", out, "-q", timeout=60)
    assert proc.returncode == FAULT, proc.stderr
    words = "died of SIGABRT" if do == "abort" else "exited with code 7"
    assert words in " ".join(proc.stderr.split())
    _outputs_written(out, [words])
    assert _strictly_readable(out / "recording.mcap") >= 3  # the first instant's chunk at least


# -- node processes ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("phase,do", [("setup", "hang"), ("open", "raise"), ("start", "hang"), ("stop", "raise"),
                                      ("stop", "hang"), ("step", "wedge"), ("step", "abort")])
def test_a_fault_in_a_node_process_is_exit_3_and_leaves_no_process(tmp_path, phase, do):
    out = tmp_path / "o"
    path = _scenario(tmp_path, phase=phase, do=do, alone=True)
    loaded = load(path) if phase != "setup" else None
    if loaded is None:  # a setup that hangs only in the node process: validation declared it quickly
        path.write_text(path.read_text().replace("phase: setup", "phase: none"))
        loaded = load(path)
        loaded.document["rig"]["nodes"][0]["params"]["phase"] = "setup"  # what the node process sees
    res = run(loaded, layout="procs", out_dir=str(out))
    assert res.exit_code == FAULT, res.error
    assert "'bad'" in res.error, res.error
    if do == "hang" and phase == "start":  # before its first step, not "waits for bad's step -1ns"
        # whichever notices first: the node process's own hook watchdog (the phase by name) or the runner
        named = "in start did not return" in res.error or (
            "never started" in res.error and "open() or start()" in res.error)
        assert named and "-1ns" not in res.error, res.error
    _outputs_written(out, ["'bad'"])
    assert _gone(out, 3.0) == []


@pytest.mark.parametrize("do", ["raise", "kill"])
def test_realtime_node_process_fault_is_noticed_within_a_second(tmp_path, do):
    """Real time, procs: the node kills its own process (or raises) 0.3 s into a 5 s run; the runner stops
    at once, naming it, instead of at the end of the run."""
    out = tmp_path / "o"
    res = run(load(_scenario(tmp_path, do=do, clock="realtime", duration="5s", at_step=300, alone=True)),
              layout="procs", out_dir=str(out))
    assert res.exit_code == FAULT, res.error
    assert "'bad'" in res.error and ("code -9" if do == "kill" else "injected failure") in res.error, res.error
    assert res.sim_s < 0.3 + 1.0, res.sim_s
    _outputs_written(out, ["'bad'"])
    assert _gone(out, 3.0) == []


FROZEN = """\
name: frozen
duration: 600s
stall_timeout: 3
rig:
  nodes:
    - {name: a, type: "tests.nodes:Counter", period: 10ms}
    - {name: b, type: "tests.nodes:Counter", period: 10ms}
wiring:
  - a/out -> b/inp
  - b/out -> a/inp
"""
#: A chain whose consumer is much slower a step: nothing but the lead window holds the producer back.
FROZEN_CHAIN = FROZEN.replace("  - b/out -> a/inp\n", "").replace(
    '{name: b, type: "tests.nodes:Counter", period: 10ms}', '{name: b, type: "tests.nodes:Busy", period: 10ms, params: {work: 20000}}')


@pytest.mark.parametrize("wiring,frozen", [("loop", "a"), ("chain", "a"), ("chain", "b")])
def test_a_frozen_node_process_is_named_with_its_step_and_who_waits_on_it(tmp_path, wiring, frozen):
    """Virtual time, procs: a node's process is stopped (SIGSTOP: no exit, no word, its session alive) in
    the middle of a run; within the stall timeout the runner ends the run naming it, the step it did not
    finish, and what the other (in its own process) waits on; nothing is left behind. In a loop each waits on
    the other; in a chain a, which waits on nobody, runs at most the lead window ahead of what is recorded:
    without it a ran ahead of b without bound, and then b, catching up on a's backlog for longer than Zenoh's
    10 s lease, kept the run progressing until a's session was declared lost (a frozen), or a ran on to the
    end of the run before b's stall was named (b frozen)."""
    path = tmp_path / "frozen.yaml"
    path.write_text(FROZEN if wiring == "loop" else FROZEN_CHAIN)
    out = tmp_path / "o"
    proc = _start(path, out, "--layout", "procs")
    time.sleep(1.0)  # (the moment a producer left unbounded needs to be far ahead)
    (pid,) = [p for p in _left_behind(out) if frozen.encode() in _args(p)]
    os.kill(pid, signal.SIGSTOP)
    stopped = time.monotonic()
    try:
        _, stderr = proc.communicate(timeout=60)
    finally:
        try:
            os.kill(pid, signal.SIGCONT)
        except ProcessLookupError:  # the runner has ended it (SIGKILL reaches a stopped process)
            pass
    took = time.monotonic() - stopped
    error = " ".join(stderr.split())
    other = "b" if frozen == "a" else "a"
    assert proc.returncode == FAULT, stderr
    assert f"node {frozen!r} stalled at step t=" in error and "no progress within 3 s" in error, error
    waits = "for a's step" if frozen == "a" else "for the recording to reach"  # (a consumer of b, or the window)
    assert f"{other!r} waits at t=" in error and waits in error, error
    assert took < 3 + 10, took  # the stall timeout, plus the teardown on a loaded machine
    assert _gone(out, 5.0) == []


# -- interrupted and killed runs ---------------------------------------------------------------------------


def _start(path: Path, out: Path, *args: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "run", str(path), "--out", str(out), "-q", *args],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    rec = out / "recording.mcap"
    while not (rec.exists() and next(iter_messages(str(rec)), None)):  # the first chunk is out: it runs
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    return proc


@pytest.mark.parametrize("layout,sig", [("inproc", signal.SIGINT), ("inproc", signal.SIGTERM),
                                        ("procs", signal.SIGTERM)])
def test_interrupted_run_exits_130_at_the_time_reached_with_outputs(tmp_path, layout, sig):
    out = tmp_path / "o"
    proc = _start(_scenario(tmp_path, phase="none", clock="realtime", duration="20s"), out, "--layout", layout)
    time.sleep(0.3)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == INTERRUPTED, stderr
    assert "interrupted at t = " in stderr and "of 20 s planned" in stderr
    reached = float(stdout.split(" s simulated")[0].rsplit(" ", 1)[-1])
    assert 0 < reached < 20
    _outputs_written(out, ["interrupted at t = "])
    # interrupted, not an error (the design's rule): the report says so, JUnit skips the run instead of an <error>
    report, junit = (out / "report.md").read_text(), (out / "junit.xml").read_text()
    assert "**Result: INTERRUPTED** — interrupted at t = " in report and "Result: ERROR" not in report, report[:300]
    assert 'errors="0"' in junit and "<error" not in junit and '<skipped message="interrupted at t = ' in junit, junit
    assert _strictly_readable(out / "recording.mcap") > 0
    assert _gone(out, 3.0) == []


def _runner(proc: subprocess.Popen) -> int:
    """The process that runs (`hil run` watches it from its parent; its other child is the report process)."""
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
    (child,) = [c for c in children if not Path(f"/proc/{c}/cmdline").read_bytes().startswith(TITLE.encode())]
    return int(child)


def test_killed_runner_takes_its_node_processes_along_and_its_outputs_are_written(tmp_path):
    """SIGKILL to the runner (no handler runs): node processes die with it (parent-death signal); the
    watching `hil run` recovers the cut recording for strict readers and writes junit and report."""
    out = tmp_path / "o"
    path = _scenario(tmp_path, phase="none", clock="realtime", duration="20s")
    path.write_text(path.read_text() + "checks:\n  - {kind: bounds, signal: good/out, min: 0, max: 1.0e9}\n")
    proc = _start(path, out, "--layout", "procs")
    assert _left_behind(out)
    os.kill(_runner(proc), signal.SIGKILL)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == FAULT and "died of SIGKILL" in stderr
    assert _gone(out, 5.0) == []
    _outputs_written(out, ["died of SIGKILL"])
    assert _strictly_readable(out / "recording.mcap") > 0
    # the run broke: its check holds over what was recorded, but that is no verdict on a 20 s run
    junit, report = (out / "junit.xml").read_text(), (out / "report.md").read_text()
    assert 'skipped="1"' in junit and "NOT EVALUABLE" in report and "| PASS" not in report, report
    assert not (out / "bus.secret").exists()  # the run's bus credential does not outlive it


def test_a_short_run_killed_early_keeps_its_first_instant(tmp_path):
    """The first chunk is written right after the first instant, and then every 100 ms simulated: a real-time
    run killed half a second in has its data on disk, not in a 256 KB chunk still being filled."""
    out = tmp_path / "o"
    proc = _start(_scenario(tmp_path, phase="none", clock="realtime", duration="5s"), out)
    time.sleep(0.5)
    os.kill(_runner(proc), signal.SIGKILL)
    proc.communicate(timeout=30)
    samples = read_samples(str(out / "recording.mcap"))
    # real time may skip a late first step under load (the skip policy): the first kept one is early
    assert samples["good/out"][0][0] <= 50_000_000 and len(samples["good/out"]) >= 100


def test_hil_recover_rewrites_a_cut_recording_for_strict_readers(tmp_path):
    res = run(load(_scenario(tmp_path, phase="none", duration="2s")), out_dir=str(tmp_path / "o"))
    rec = Path(res.recording)
    data = rec.read_bytes()
    rec.write_bytes(data[: len(data) * 2 // 3])  # as a killed writer leaves it: no summary, a chunk cut
    with pytest.raises(Exception):
        _strictly_readable(rec)
    kept = sum(len(v) for v in read_samples(str(rec)).values())
    done = hil_cli("recover", tmp_path / "o")
    assert done.returncode == 0 and "was cut short" in done.stdout and f"{kept} messages" in done.stdout, done.stderr
    assert _strictly_readable(rec) == kept > 1000


# -- the disk, the folder, the ports -----------------------------------------------------------------------


def test_full_disk_is_exit_3_with_the_path_and_the_os_error(tmp_path):
    """A file-size limit (RLIMIT_FSIZE) stands in for a full disk: the write fails with the OS's error."""
    out = tmp_path / "o"

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (150_000, 150_000))

    proc = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(_scenario(tmp_path, phase="none", duration="60s")),
                           "--out", str(out), "-q"], cwd=ROOT, capture_output=True, text=True, preexec_fn=limit,
                          timeout=120)
    assert proc.returncode == FAULT, proc.stderr
    err = " ".join(proc.stderr.split())
    assert f"{out}/recording.mcap" in err and "File too large" in err and "Traceback" not in err
    assert "File too large" in (out / "error.log").read_text()
    assert read_samples(str(out / "recording.mcap"))["good/out"]  # what was written before stays readable
    assert (out / "junit.xml").exists()


@pytest.fixture
def small_disk(tmp_path):
    """A real file system that fills: a 3 MiB tmpfs (needs root; skipped without)."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mnt)], capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {done.stderr.strip()}")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_a_disk_that_fills_still_gets_error_log_and_report(small_disk):
    """ENOSPC, not a per-file limit: the run's disk reserve (in its lock file) is given back for its last words."""
    out = small_disk / "o"
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(_scenario(small_disk.parent, phase="none",
                           duration="600s")), "--out", str(out), "-q"], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == FAULT, proc.stderr
    assert "No space left on device" in " ".join(proc.stderr.split()) and "Traceback" not in proc.stderr
    assert "No space left on device" in (out / "error.log").read_text()
    assert "No space left on device" in (out / "junit.xml").read_text()
    assert read_samples(str(out / "recording.mcap"))["good/out"]  # what was written before stays readable


def test_unwritable_output_folder_is_exit_3_with_the_path(tmp_path):
    (tmp_path / "file").write_text("not a folder")
    res = run(load(SCENARIOS / "first_order_pid.yaml"), out_dir=str(tmp_path / "file" / "o"))
    assert res.exit_code == FAULT
    assert "Not a directory" in res.error and str(tmp_path / "file") in res.error


def test_two_runs_in_the_same_second_get_their_own_folders(tmp_path, monkeypatch):
    from hil.cli import default_out

    monkeypatch.chdir(tmp_path)
    folders = {default_out("same") for _ in range(3)}
    assert len(folders) == 3 and all(os.path.isdir(f) for f in folders)


def test_a_taken_zenoh_port_is_a_clear_error(tmp_path):
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    port = taken.getsockname()[1]
    for layout in ("inproc", "procs"):
        res = run(load(_scenario(tmp_path, phase="none"), overrides=[f"bus.listen=[tcp/127.0.0.1:{port}]"]),
                  layout=layout, out_dir=str(tmp_path / layout))
        assert res.exit_code == FAULT
        assert f"tcp/127.0.0.1:{port}" in res.error and "Address already in use" in res.error, res.error
        assert ".rs:" not in res.error
    taken.close()


def test_a_fixed_udp_port_cannot_be_bound_twice():
    """No SO_REUSEADDR on MAVLink's UDP sockets: a second bind of the same port is an error, not cross-talk."""
    from hil.drivers.mavlink.link import LinkError, UdpTransport

    first = UdpTransport(("127.0.0.1", 0), None, learn_peer=True)
    port = first.sock.getsockname()[1]
    try:
        with pytest.raises(LinkError, match=f"cannot bind UDP 127.0.0.1:{port}: Address already in use"):
            UdpTransport(("127.0.0.1", port), None, learn_peer=True)
    finally:
        first.close()



def test_a_second_run_into_the_same_folder_is_refused(tmp_path):
    """Two runs with one --out used to both exit 0 and leave a recording no reader opens: the second is refused
    (exit 2) naming the first, which runs on; the folder is free again once the first has ended."""
    out = tmp_path / "o"
    # (Long, and interrupted once the second is refused: on a loaded machine the first chunk of a 3 s run
    # came out so late that the first run ended, and freed the folder, before the second began.)
    path = _scenario(tmp_path, phase="none", clock="realtime", duration="600s")
    first = _start(path, out)
    second = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(path), "--out", str(out), "-q",
                             "--set", "duration=0.2s"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert first.poll() is None, "the first run ended before the second was tried"
    assert second.returncode == INVALID, second.stderr
    assert f"output folder {out} is in use by run " in second.stderr and "own --out" in second.stderr
    assert "Traceback" not in second.stderr
    first.send_signal(signal.SIGINT)
    stdout, stderr = first.communicate(timeout=60)
    assert first.returncode == INTERRUPTED, stderr
    assert _strictly_readable(out / "recording.mcap") > 0
    third = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(path), "--out", str(out), "-q",
                            "--set", "duration=0.2s"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert third.returncode == 0, third.stderr


def test_an_output_folder_that_cannot_be_made_is_not_reported_as_outputs(tmp_path):
    """--out names a file: exit 3 with the OS error, and no 'all 0 checks passed', no 'infx real time', no
    'outputs in' a folder that does not exist."""
    (tmp_path / "file").write_text("")
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(_scenario(tmp_path)), "--out",
                           str(tmp_path / "file")], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == FAULT, proc.stderr
    assert "cannot write" in proc.stderr and str(tmp_path / "file") in proc.stderr
    assert "checks passed" not in proc.stdout and "inf" not in proc.stdout and "outputs in" not in proc.stdout, proc.stdout
    assert "no outputs written" in proc.stdout
