"""A user's mistake gets exit code 2 and a message with file, line and document path, never a traceback."""

from hil.scenario import ScenarioError, load
from tests.conftest import hil_cli

import pytest

GOOD = """\
name: t
duration: 1s
rig:
  nodes:
    - {name: a, type: "tests.nodes:Counter", period: 1ms}
    - name: b
      type: "tests.nodes:Counter"
      period: 2ms
wiring:
  - a/out -> b/inp
"""


def _error(write_scenario, text):
    path = write_scenario(text)
    with pytest.raises(ScenarioError) as exc:
        load(path)
    return exc.value, path


def test_wrong_type_names_line_and_path(write_scenario):
    err, path = _error(write_scenario, GOOD.replace("period: 2ms", "period: [2]"))
    assert err.path == "rig.nodes[1].period"
    assert err.line == 8
    assert str(err).startswith(f"{path}:8: rig.nodes[1].period:")


def test_bad_duration_text(write_scenario):
    err, _ = _error(write_scenario, GOOD.replace("period: 2ms", "period: 2 parsecs"))
    assert (err.path, err.line) == ("rig.nodes[1].period", 8)
    assert "duration" in err.message


def test_unknown_field_and_unknown_type(write_scenario):
    err, _ = _error(write_scenario, GOOD.replace("period: 2ms", "perod: 2ms"))
    assert err.path == "rig.nodes[1]" and "perod" in err.message
    err, _ = _error(write_scenario, GOOD.replace('type: "tests.nodes:Counter"\n', "type: nosuch\n"))
    assert err.path == "rig.nodes[1].type" and err.line == 7 and "known types" in err.message


def test_bad_param_names_param_path(write_scenario):
    err, _ = _error(write_scenario, GOOD.replace("period: 2ms", "period: 2ms\n      params: {gain: fast}"))
    assert err.path == "rig.nodes[1].params.gain" and err.line == 9


def test_wiring_to_unknown_node(write_scenario):
    err, _ = _error(write_scenario, GOOD.replace("a/out -> b/inp", "a/out -> c/inp"))
    assert err.path == "wiring[0]" and err.line == 10 and "'c'" in err.message


def test_yaml_syntax_error_has_line(write_scenario):
    err, _ = _error(write_scenario, GOOD + "checks: [\n")
    assert err.line is not None and "YAML" in err.message


def test_timeline_event_must_do_one_thing(write_scenario):
    text = GOOD + "signals: {r: {}}\ntimeline:\n  - {at: 1s}\n"
    err, _ = _error(write_scenario, text)
    assert err.path == "timeline[0]" and "exactly one" in err.message


def test_cli_exit_2_without_traceback(write_scenario):
    path = write_scenario(GOOD.replace("period: 2ms", "period: -2ms"))
    proc = hil_cli("run", path, "--out", path.parent / "out")
    assert proc.returncode == 2
    assert "rig.nodes[1].period" in proc.stderr and f"{path.name}:8" in proc.stderr.replace("\n", "")
    assert "Traceback" not in proc.stderr + proc.stdout


def test_cli_unknown_port_is_invalid_input(write_scenario):
    path = write_scenario(GOOD.replace("a/out -> b/inp", "a/nope -> b/inp"))
    proc = hil_cli("run", path, "--out", path.parent / "out")
    assert proc.returncode == 2, proc.stderr
    assert "wiring[0]" in proc.stderr and "no output 'nope'" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_validate_and_set_override(write_scenario):
    path = write_scenario(GOOD)
    proc = hil_cli("validate", path)
    assert proc.returncode == 0 and "valid" in proc.stdout
    proc = hil_cli("validate", path, "--set", "rig.nodes.b.period=fast")
    assert proc.returncode == 2 and "rig.nodes[1].period" in proc.stderr
    loaded = load(path, overrides=["rig.nodes.b.params.gain=3"])
    assert loaded.node_params["b"].gain == 3.0


def test_rig_file_swaps_a_device_in_one_line(tmp_path):
    """A rig file turns the emulated CAN bus into a real interface: the emulator leaves the run, its wires
    vanish, and the driver gets the interface."""
    from hil.scenario.plan import make_plan
    from tests.conftest import ROOT

    rig = tmp_path / "bench.yaml"
    rig.write_text("can0: {can: pcan, channel: PCAN_USBBUS1, bitrate: 500000}\n")
    emulated = load(ROOT / "scenarios/motor_speed_pid.yaml")
    real = load(ROOT / "scenarios/motor_speed_pid.yaml", rig=rig)
    assert [n.name for n in emulated.active_nodes] == ["motor", "bridge", "speed", "pid"]
    assert [n.name for n in real.active_nodes] == ["bridge", "speed", "pid"]
    plan = make_plan(real, run_id="t")
    dev = plan.devices["can0"]
    assert (dev.kind, dev.emulated) == ("can", False)
    assert dev.settings == {"options": {}, "interface": "pcan", "channel": "PCAN_USBBUS1", "bitrate": 500000, "fd": False}
    assert plan.system.member("bridge").manifest["devices"] == {"can0": "can"}
    assert plan.system.member("bridge").exchanges == ["can0"]
    bad = tmp_path / "bad.yaml"
    bad.write_text("can0: {can: pcan, chanel: X}\n")
    with pytest.raises(ScenarioError) as exc:
        load(ROOT / "scenarios/motor_speed_pid.yaml", rig=bad)
    assert exc.value.file == str(bad) and exc.value.line == 1 and exc.value.path == "can0"
    assert "chanel" in exc.value.message


def test_bad_device_in_scenario_is_named(write_scenario):
    err, _ = _error(write_scenario, GOOD.replace("rig:\n", "rig:\n  devices:\n    can0: {can: emulated, bitrat: 5}\n"))
    assert err.path == "rig.devices.can0" and err.line == 5 and "bitrat" in err.message


def test_a_structs_own_check_names_the_fields_line(write_scenario):
    """A value refused by a struct's own check (not its type) is reported at the field's own line."""
    err, _ = _error(write_scenario, GOOD + "signals: {r: {initial: .inf}}\n")
    assert (err.path, err.line) == ("signals.r.initial", 11) and "finite" in err.message
    err, _ = _error(write_scenario, GOOD.replace("duration: 1s", "duration: 1e999"))
    assert (err.path, err.line) == ("duration", 2)


def test_bad_override_and_rig_file_are_named(write_scenario, tmp_path):
    path = write_scenario(GOOD)
    with pytest.raises(ScenarioError) as exc:
        load(path, overrides=["rig.nodes.a.period=[1,"])
    assert "not YAML" in exc.value.message
    rig = tmp_path / "rig.yaml"
    rig.write_bytes(b"can0: {can: emulated}\nx: \xff\n")
    with pytest.raises(ScenarioError) as exc:
        load(path, rig=rig)
    assert exc.value.file == str(rig) and exc.value.line == 2


def test_validate_a_trajectory_ruckig_cannot_plan_is_invalid_input(write_scenario):
    """max_velocity 1e-300 is positive, so the schema takes it; ruckig raises RuckigError (was a traceback)."""
    text = GOOD + ("signals: {r: {initial: 0}}\n"
                   "timeline:\n  - {at: 0.1s, trajectory: {r: {to: 5, max_velocity: 1.0e-300, max_acceleration: 200, "
                   "max_jerk: 4000}}}\n")
    proc = hil_cli("validate", write_scenario(text))
    assert proc.returncode == 2, proc.stderr
    assert "timeline[0]" in proc.stderr and "ruckig cannot plan a move from 0 to 5 with max_velocity 1e-300" in proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout


def test_a_lone_surrogate_in_a_parameter_is_invalid_input(write_scenario):
    """YAML's "\\ud800" escape is half a UTF-16 pair, no character: a clear error at its line (was a
    UnicodeEncodeError traceback)."""
    path = write_scenario(GOOD.replace('type: "tests.nodes:Counter", period: 1ms}',
                                       'type: "tests.nodes:Counter", period: 1ms, params: {label: "x\\ud800"}}'))
    proc = hil_cli("validate", path)
    assert proc.returncode == 2, proc.stderr
    assert f"{path.name}:5" in proc.stderr and "rig.nodes[0].params.label" in proc.stderr and "U+D800" in proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout


def test_a_period_shorter_than_a_step_can_be_is_refused(write_scenario):
    """period: 1ns validated, then the run stalled at t = 12 ms (exit 3): validation says why instead."""
    path = write_scenario(GOOD.replace("period: 2ms", "period: 1ns"))
    proc = hil_cli("validate", path)
    assert proc.returncode == 2, proc.stderr
    assert "rig.nodes[1].period" in proc.stderr and "shorter than 1 µs" in proc.stderr and "1e+09 steps" in proc.stderr
    assert "Traceback" not in proc.stderr
