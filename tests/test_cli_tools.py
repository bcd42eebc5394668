"""The CLI's other verbs against real runs and a real Zenoh router: list, replay, bus echo, router."""

from __future__ import annotations

import subprocess
import sys
import time

from hil.bus.session import free_tcp_endpoint
from hil.record import read_samples
from hil.runner import PASSED, run
from hil.scenario import load
from tests.conftest import ROOT, SCENARIOS, hil_cli


def _cli(*args):
    return subprocess.Popen([sys.executable, "-m", "hil.cli", *map(str, args)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def test_list_shows_node_types_and_scenarios():
    proc = hil_cli("list")
    assert proc.returncode == 0, proc.stderr
    for expected in ("pid", "can.bridge", "encoder.speed", "motor_speed_pid.yaml"):
        assert expected in proc.stdout


def _wait_line(stream, text: str) -> None:
    """Read ``stream`` until a line has ``text`` (the process says it is ready); fail at its end."""
    for line in stream:
        if text in line:
            return
    raise AssertionError(f"the process ended without printing {text!r}")


def test_router_echo_and_replay(tmp_path):
    res = run(load(SCENARIOS / "first_order_pid.yaml", overrides=["duration=0.2s", "checks=[]"]), out_dir=str(tmp_path / "r"))
    assert res.exit_code == PASSED
    endpoint = free_tcp_endpoint()
    router = _cli("router", "--listen", endpoint)
    try:
        _wait_line(router.stdout, "hil router listening")  # each says when it is up: no guessed sleeps
        echo = _cli("bus", "echo", "hil/replayed/plant/y", "--connect", endpoint, "--count", "5", "--duration", "60")
        _wait_line(echo.stderr, "listening on hil/replayed/plant/y")
        time.sleep(0.5)  # the subscription reaches the router
        replay = hil_cli("replay", tmp_path / "r", "--connect", endpoint, "--run", "replayed", "--speed", "0")
        assert replay.returncode == 0, replay.stderr
        out, err = echo.communicate(timeout=60)
        assert echo.returncode == 0, err
        lines = [line for line in out.splitlines() if line.startswith("hil/replayed/plant/y")]
        assert len(lines) == 5
        assert "src=plant" in lines[0] and "seq=" in lines[0] and '"value"' in lines[0]
    finally:
        router.terminate()
        router.wait(10)


def test_replay_checks_reevaluates(tmp_path):
    res = run(load(SCENARIOS / "first_order_pid.yaml"), out_dir=str(tmp_path / "r"))
    assert res.exit_code == PASSED
    proc = hil_cli("replay", tmp_path / "r", "--checks", SCENARIOS / "first_order_pid.yaml")
    assert proc.returncode == 0 and "PASS" in proc.stdout
    assert len(read_samples(res.recording)["plant/y"]) == 2001


def test_run_prints_an_output_folder_with_markup_characters_verbatim(tmp_path):
    """`[/]` in --out used to reach rich as markup after the run (MarkupError, a traceback at the end)."""
    out = tmp_path / "a[/]b [bold]c"
    proc = hil_cli("run", SCENARIOS / "first_order_pid.yaml", "--out", out, "-q")
    assert proc.returncode == 0, proc.stderr
    assert f"outputs in {out}" in proc.stdout.replace("\n", "")
    assert "Traceback" not in proc.stderr and (out / "recording.mcap").exists()


def test_the_command_line_parser_does_not_load_plotting():
    """Every `hil` command, a procs run's node processes (`hil node`) included, builds the parser first: it
    must not import matplotlib, scipy's statistics or python-control (seconds of start-up for each node
    process on this machine; the paper registry the parser reads once pulled in scipy.stats)."""
    heavy = ("matplotlib", "scipy.stats", "control", "dask", "pymavlink", "fmpy")
    code = ("import sys, hil.cli; hil.cli.build_parser(); "
            f"print(sorted(m for m in sys.modules if m.split('.')[0] in {heavy!r} or m.startswith('scipy.stats')))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
