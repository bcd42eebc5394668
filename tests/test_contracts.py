"""The engine's contracts: ports known before anything opens, devices as plugins the framework opens and
closes, a wire checked at validation, every device closed after any failure."""

from __future__ import annotations

import os

import subprocess
import sys

import can.interfaces.virtual as virtual_can
import msgspec
import numpy as np
import pytest

from hil import devices
from hil.devices import DeviceKind
from hil.record import RecordingSignals
from hil.runner.run import FAULT, PASSED, run
from hil.scenario.errors import ScenarioError
from hil.scenario.loader import load, validate
from tests import nodes
from tests.conftest import ROOT

SLICE = ROOT / "scenarios" / "motor_speed_pid.yaml"


def _hil(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_validate_rejects_a_misspelt_wire_and_opens_nothing():
    before = set(virtual_can.channels)
    with pytest.raises(ScenarioError) as exc:
        load(SLICE, overrides=["wiring[2]=speed/speed -> pid/measurment"])
    err = exc.value
    assert err.path == "wiring[2]" and err.line is not None
    assert "measurment" in err.message and "setpoint, measurement" in err.message  # the ports that exist
    assert set(virtual_can.channels) == before  # no CAN bus was opened to find that out
    res = _hil("validate", str(SLICE), "--set", "wiring[2]=speed/speed -> pid/measurment")
    assert res.returncode == 2 and "Traceback" not in res.stderr and "measurment" in res.stderr


def test_a_wire_between_different_units_or_schemas_is_invalid():
    doc = {"name": "u", "duration": "10ms", "signals": {"ref": {"unit": "rad/s"}},
           "rig": {"nodes": [{"name": "lag", "type": "tests.nodes:FirstOrder", "period": "1ms"}]},
           "wiring": ["timeline/ref -> lag/u"]}
    validate(doc)  # FirstOrder's input has no unit: anything goes
    doc["rig"]["nodes"].append({"name": "pid", "type": "pid", "period": "1ms"})
    doc["wiring"].append("lag/log -> pid/setpoint")
    with pytest.raises(ScenarioError) as exc:
        validate(doc)
    assert exc.value.path == "wiring[1]" and "hil.Log" in exc.value.message and "hil.Scalar" in exc.value.message


def test_every_opened_device_is_closed_after_a_failure(tmp_path):
    """The motor ECU and the bridge open the CAN bus; a node after them cannot open its hardware: the run
    is a fault (exit 3) naming it, and the buses opened before are shut (no channel left behind)."""
    doc = load(SLICE).document
    doc["rig"]["nodes"].append({"name": "broken", "type": "tests.nodes:FailOpen", "period": "1ms"})
    res = run(validate(doc, file=str(SLICE)), out_dir=str(tmp_path / "out"))
    assert res.exit_code == FAULT and "broken" in res.error and "adapter not found" in res.error
    assert not [c for c in virtual_can.channels if res.plan.run_id in c]


def test_hil_list_shows_a_types_parameters_and_ports():
    res = _hil("list", "pid")
    assert res.returncode == 0, res.stderr
    for word in ("kp", "derivative_tau", "setpoint", "measurement", "hil.Scalar"):
        assert word in res.stdout
    bridge = _hil("list", "can.bridge", "--param", "device=can0", "--param", "dbc=motor", "--param", "node=ControllerECU")
    assert bridge.returncode == 0 and "EncoderFeedback.Count" in bridge.stdout and "MotorCommand.Voltage" in bridge.stdout
    x3d = _hil("list", "mavlink.x3d")  # its device is emulated for the listing, of the kind it asks for
    assert x3d.returncode == 0 and "armed" in x3d.stdout and "x_enu" in x3d.stdout


# -- a device kind of the user's own ------------------------------------------------------------------
class LampConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    lamp: str
    brightness: float = 1.0


class Lamp:
    def __init__(self, brightness: float):
        self.brightness, self.is_open = brightness, False

    def open(self):
        nodes.LAMP_EVENTS.append(("device", "open"))
        self.is_open = True

    def close(self):
        nodes.LAMP_EVENTS.append(("device", "close"))
        self.is_open = False


class LampKind(DeviceKind):
    name = "lamp"
    Config = LampConfig

    def handle(self, device, node, **options):
        return Lamp(device["brightness"])


@pytest.fixture
def lamp_kind():
    devices.register("lamp", LampKind)
    nodes.LAMP_EVENTS.clear()
    yield
    devices._REGISTERED.pop("lamp", None)
    devices._LOADED.pop("lamp", None)


LAMP = {"name": "lamp", "duration": "3ms", "rig": {"devices": {"lamp0": {"lamp": "emulated", "brightness": 0.5}},
                                                   "nodes": [{"name": "n", "type": "tests.nodes:LampNode", "period": "1ms"}]},
        "checks": [{"kind": "bounds", "signal": "n/level", "min": 0.5, "max": 0.5}]}


def test_a_users_device_kind_plugs_in_without_touching_hil(lamp_kind, tmp_path):
    loaded = validate(LAMP)
    assert loaded.manifests["n"]["devices"] == {"lamp0": "lamp"}
    assert nodes.LAMP_EVENTS == []  # validation declared the node; nothing opened
    res = run(loaded, out_dir=str(tmp_path / "out"))
    assert res.exit_code == PASSED, res.error
    assert nodes.LAMP_EVENTS == [("device", "open"), ("start", "open"), ("stop", "open"), ("device", "close")]


def test_a_device_kinds_config_errors_name_the_place(lamp_kind):
    bad = {**LAMP, "rig": {**LAMP["rig"], "devices": {"lamp0": {"lamp": "emulated", "brightnes": 2}}}}
    with pytest.raises(ScenarioError) as exc:
        validate(bad)
    assert exc.value.path.startswith("rig.devices.lamp0") and "brightnes" in exc.value.message
    unknown = {**LAMP, "rig": {**LAMP["rig"], "devices": {"lamp0": {"lantern": "emulated"}}}}
    with pytest.raises(ScenarioError) as exc:
        validate(unknown)
    assert exc.value.path == "rig.devices.lamp0" and "lamp" in exc.value.message and "can" in exc.value.message


@pytest.mark.parametrize("layout", ["inproc", "procs"])
def test_a_nan_on_a_wire_is_delivered_and_a_node_raising_on_it_is_a_named_fault(tmp_path, layout):
    """Non-finite samples are the nodes' business: they arrive (JSON's null read back as NaN), in every
    layout; a node that raises on one is a run-time fault (exit 3) naming it, never a traceback."""
    doc = {"name": "nan", "duration": "20ms",
           "rig": {"nodes": [{"name": "src", "type": "tests.nodes:NanSource", "period": "1ms"},
                             {"name": "plant", "type": "tests.nodes:FirstOrder", "period": "1ms"},
                             {"name": "careful", "type": "tests.nodes:Finite", "period": "1ms"}]},
           "wiring": ["src/out -> plant/u", "src/out -> careful/inp"],
           "checks": [{"kind": "bounds", "signal": "plant/y", "min": -1, "max": 1}]}
    relaxed = {**doc, "rig": {"nodes": doc["rig"]["nodes"][:2]}, "wiring": doc["wiring"][:1]}
    res = run(validate(relaxed), out_dir=str(tmp_path / "relaxed"), layout=layout)
    assert res.exit_code in (0, 1) and res.error is None  # the plant took the NaN and computed on
    y = RecordingSignals.from_file(res.recording, res.plan.end_ns).series("plant/y.value")[1]
    assert np.isfinite(y[:5]).all() and np.isnan(y[6:]).all()
    res = run(validate(doc), out_dir=str(tmp_path / "strict"), layout=layout)
    assert res.exit_code == FAULT
    assert "'careful'" in res.error and "non-finite input nan" in res.error and "t=5ms" in res.error


def test_a_long_runs_checks_spill_to_the_run_folder_with_the_same_results(tmp_path, monkeypatch):
    """Checked signals are kept as compact columns, at most a block of them in memory; beyond it they spill
    to unlinked files in the run folder (so memory does not grow with the run's length), with the same
    results -- the same as the checks evaluated on the recording read back."""
    import hil.checks.store as store
    from hil.checks import evaluate
    from hil.record import RecordingSignals

    loaded = load(SLICE, overrides=["duration=1.5s"])
    short = run(loaded, out_dir=str(tmp_path / "memory"))
    monkeypatch.setattr(store, "SPILL_BLOCK", 100)
    long = run(loaded, out_dir=str(tmp_path / "spilled"))
    results = [(r.name, r.passed, r.value) for r in short.results]
    assert results == [(r.name, r.passed, r.value) for r in long.results]
    back = evaluate(list(loaded.scenario.checks), RecordingSignals.from_file(long.recording, long.plan.end_ns))
    assert results == [(r.name, r.passed, r.value) for r in back]
    assert short.exit_code == long.exit_code
    assert not [f for f in os.listdir(tmp_path / "spilled") if f.startswith(".signal-")]  # nothing left behind
