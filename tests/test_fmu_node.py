"""The ``fmu`` node and ``FmuModel``: equivalence with fmpy, errors, parameters, layouts, ``hil fmu info``."""

from __future__ import annotations

import io

import numpy as np
import pytest

from hil.scenario.errors import ScenarioError
from rich.console import Console

from hil.drivers.plant.build import fmu_path
from tests.conftest import ROOT
from hil.drivers.fmu.info import info
from hil.drivers.plant.model import FmuError, FmuModel
from hil.record import RecordingSignals
from hil.runner import run
from hil.scenario.loader import validate


def _scenario(params: dict, *, duration="0.3s", timeline=(), signals=None, wiring=(), name="fmu_test",
              outputs=None) -> dict:
    node = {"name": "motor", "type": "fmu", "period": "1ms", "params": {"fmu": "dc_motor", **params}}
    return {
        "name": name, "duration": duration,
        "rig": {"nodes": [node]},
        "wiring": list(wiring), "signals": signals or {}, "timeline": list(timeline),
        "outputs": {"junit": False, "report": False},
    }


def _run(doc: dict, tmp_path, layout="inproc", sub="out"):
    loaded = validate(doc)
    res = run(loaded, layout=layout, out_dir=str(tmp_path / sub), console=Console(file=io.StringIO()))
    return res


def _series(res, ref):
    return RecordingSignals.from_file(res.recording).series(ref)


# -- FmuModel ------------------------------------------------------------------------------------------
def test_model_get_set_block_reset():
    m = FmuModel(fmu_path("dc_motor"), start_values={"R": 4.0})
    try:
        assert m.variables["V"].causality == "input" and m.variables["omega"].unit == "rad/s"
        assert m.variables["R"].tunable and not m.variables["J"].tunable
        assert m.get("R") == 4.0
        m.initialize(0.0)
        vin, vout = m.block(["V", "tau_load"]), m.block(["omega", "i"])
        assert m.block(["V", "tau_load"]) is vin
        vin.set([12.0, 0.0])
        for k in range(10):
            m.do_step(k * 1e-3, 1e-3)
        omega, i = vout.get()
        assert omega > 0 and i > 0
        assert m.get_many(["omega", "i"]) == [omega, i]
        m.reset()
        assert m.get("R") == 4.0  # start values again after reset
        m.initialize(0.0)
        assert m.get("omega") == 0.0
        with pytest.raises(FmuError) as e:
            m.set("omega", 1.0)  # an output
        assert "fmi2SetReal" in str(e.value) and "omega is an output" in str(e.value)
    finally:
        m.close()


def test_a_block_of_a_closed_model_raises_instead_of_calling_the_freed_instance():
    m = FmuModel(fmu_path("dc_motor"))
    m.initialize(0.0)
    vin, vout, one = m.block(["V", "tau_load"]), m.block(["omega", "i"]), m.block(["omega"])
    vin.set([12.0, 0.0])
    m.do_step(0.0, 1e-3)
    assert vout.get()[0] > 0
    m.close()
    for call in (lambda: vin.set([1.0, 0.0]), vout.get, one.get):
        with pytest.raises(FmuError, match="closed"):
            call()


def test_model_invalid_parameter_names_file_call_time_and_log():
    m = FmuModel(fmu_path("x3d"), start_values={"mass": -1.0})
    with pytest.raises(FmuError) as e:
        m.initialize(0.0)
    m.close()
    msg = str(e.value)
    assert "x3d.fmu" in msg and "fmi2ExitInitializationMode" in msg and "t = 0 s" in msg
    assert "mass = -1 kg: must be > 0" in msg


def test_model_not_an_fmu(tmp_path):
    bad = tmp_path / "bogus.fmu"
    bad.write_text("not a zip")
    with pytest.raises(FmuError, match="not an FMU"):
        FmuModel(bad)


# -- the node equals fmpy.simulate_fmu -------------------------------------------------------------
@pytest.mark.parametrize("step_size", [None, "100us"])
def test_node_equals_simulate_fmu(tmp_path, step_size):
    """The recording equals ``simulate_fmu`` on the same FMU, inputs and step, sample for sample.

    One offset, from the sampled-data semantics: the timeline sets V = 12 at 0.1 s, and the node sees it
    from its next step (0.101 s), where it holds it over [0.101, 0.102) and so on. So the reference gets
    its input step at 0.101 s. Both then record, at each communication point t, the outputs at t, which
    depend on the inputs up to t - 1 ms (simulate_fmu samples before it applies the inputs at t).
    """
    from fmpy import simulate_fmu

    params = {"parameters": {"R": 2.5}, "start_values": {"omega_start": 1.0}}
    if step_size:
        params["step_size"] = step_size
    doc = _scenario(params, signals={"V": {"initial": 0}}, wiring=["timeline/V -> motor/V"],
                    timeline=[{"at": "0.1s", "set": {"V": 12.0}}])
    res = _run(doc, tmp_path)
    assert res.exit_code == 0, res.error
    t_ns, omega = _series(res, "motor/omega")
    _, current = _series(res, "motor/i")
    assert t_ns[0] == 0 and np.all(np.diff(t_ns) == 1_000_000) and len(t_ns) == 301
    assert t_ns[-1] == 300_000_000  # the state at t = duration is recorded

    h = 1e-4 if step_size else 1e-3
    # Linear interpolation between table rows: exactly 0 up to 0.1005 s and 12 from 0.101 s; the
    # communication points in between (h = 0.1 ms) must see the step exactly at 0.101 s, so add a row
    # just before it.
    table = np.array([(0.0, 0.0), (0.101 - 1e-9, 0.0), (0.101, 12.0), (1.0, 12.0)], dtype=[("time", float), ("V", float)])
    ref = simulate_fmu(str(fmu_path("dc_motor")), stop_time=0.3, step_size=h, output_interval=1e-3,
                       input=table, output=["omega", "i"], start_values={"R": 2.5, "omega_start": 1.0})
    assert len(ref) == 301
    np.testing.assert_allclose(ref["time"], t_ns / 1e9, rtol=0, atol=1e-12)
    np.testing.assert_allclose(omega, ref["omega"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(current, ref["i"], rtol=0, atol=1e-12)
    assert omega[101] == pytest.approx(1.0 * np.exp(-0.101 / 0.0769), rel=0.05)  # free decay, tau = J R / (R b + Kt Ke)
    assert omega[102] > omega[101]  # the input change shows one period after the node saw it


# -- errors ------------------------------------------------------------------------------------------
def test_invalid_parameter_is_a_runtime_fault(tmp_path):
    doc = _scenario({"fmu": "x3d", "parameters": {"mass": -1}})
    res = _run(doc, tmp_path)
    assert res.exit_code == 3
    assert "x3d.fmu" in res.error and "fmi2ExitInitializationMode" in res.error and "t = 0 s" in res.error
    assert "mass = -1 kg: must be > 0" in res.error and "'motor'" in res.error


def test_error_mid_run_keeps_the_recording(tmp_path):
    """An invalid tunable value at 50 ms: fault at that time, the samples before it stay readable."""
    doc = _scenario({"start_values": {"V": 12.0}}, timeline=[{"at": "50ms", "param": {"motor.parameters": {"R": -1.0}}}])
    res = _run(doc, tmp_path)
    assert res.exit_code == 3, res.error
    assert "dc_motor.fmu" in res.error and "fmi2SetReal" in res.error and "t = 0.05 s" in res.error
    assert "R" in res.error.split("FMU log:")[1]
    t_ns, omega = _series(res, "motor/omega")
    assert t_ns[-1] == 50_000_000 and len(t_ns) == 51 and omega[-1] > 0


def test_not_an_fmu_file_is_a_clear_error(tmp_path):
    """Ports come from the model description, so a bad FMU is a scenario error at validation (exit 2),
    named at the node, before anything opens."""
    (tmp_path / "bogus.fmu").write_text("hello")
    doc = _scenario({"fmu": str(tmp_path / "bogus.fmu")})
    with pytest.raises(ScenarioError) as exc:
        validate(doc)
    assert exc.value.path == "rig.nodes[0]"
    assert "bogus.fmu" in exc.value.message and "not an FMU" in exc.value.message


def test_non_tunable_change_is_refused(tmp_path):
    """Validation refuses a fixed parameter in ``param: {motor.parameters: ...}`` (exit 2, its place), and the
    node itself still refuses it when a caller bypasses the loader."""
    doc = _scenario({}, timeline=[{"at": "10ms", "param": {"motor.parameters": {"J": 1.0}}}])
    with pytest.raises(ScenarioError, match=r"timeline\[0\]\.param\.motor\.parameters\.J: .*'J'.*not tunable"):
        validate(doc)
    from hil.drivers.fmu.node import FmuNode
    from hil.node import NodeError

    node = FmuNode("motor", FmuNode.Params(fmu="dc_motor"))
    node.setup()
    with pytest.raises(NodeError, match="'J'.*not tunable"):
        node.set_param("parameters", {"J": 1.0})


@pytest.mark.parametrize("change, where, what", [
    ({"Q": 1.0}, "Q", "no variable 'Q' .tunable: R, b."),
    ({"R": "x"}, "R", "takes a number"),
])
def test_validate_checks_each_name_and_value_of_a_parameters_change(change, where, what):
    doc = _scenario({}, timeline=[{"at": "10ms", "param": {"motor.parameters": change}}])
    with pytest.raises(ScenarioError, match=rf"parameters\.{where}: node 'motor': .*{what}"):
        validate(doc)


def test_validate_refuses_a_step_size_that_does_not_divide_the_period():
    with pytest.raises(ScenarioError, match=r"rig\.nodes\[0\]\.params\.step_size: .*300us does not divide .*1ms"):
        validate(_scenario({"step_size": "300us"}))
    validate(_scenario({"step_size": "250us"}))  # 4 steps a period


# -- tunable parameters from the timeline ------------------------------------------------------------
def test_tunable_change_from_timeline_takes_effect(tmp_path):
    doc = _scenario({"start_values": {"V": 12.0}}, duration="1.6s",
                    timeline=[{"at": "0.8s", "param": {"motor.parameters": {"R": 4.0}}}])
    res = _run(doc, tmp_path)
    assert res.exit_code == 0, res.error
    t_ns, omega = _series(res, "motor/omega")
    _, current = _series(res, "motor/i")
    k = int(np.searchsorted(t_ns, 800_000_000))
    assert omega[k - 1] == pytest.approx(4.8 / 0.162, abs=1e-3)   # Kt V / (R b + Kt Ke), R = 2
    assert omega[-1] == pytest.approx(4.8 / 0.164, abs=1e-3)      # R = 4
    # The change applies from the step at 0.8 s: the outputs at 0.8 s are still the R = 2 state, the
    # current drops from the next sample on (its electrical time constant is 0.25-0.5 ms).
    assert current[k] == pytest.approx(current[k - 1], abs=1e-6)
    assert current[k + 1] < current[k] - 1e-3


# -- layouts -------------------------------------------------------------------------------------------
def test_inproc_and_procs_recordings_are_byte_identical(tmp_path):
    doc = _scenario({"step_size": "500us"}, duration="0.2s", signals={"V": {"initial": 0}},
                    wiring=["timeline/V -> motor/V"],
                    timeline=[{"at": "20ms", "ramp": {"V": 12.0}, "over": "50ms"},
                              {"at": "0.1s", "param": {"motor.parameters": {"b": 0.01}}}])
    a = _run(doc, tmp_path, "inproc", "a")
    b = _run(doc, tmp_path, "procs", "b")
    assert a.exit_code == 0 and b.exit_code == 0, (a.error, b.error)
    assert open(a.recording, "rb").read() == open(b.recording, "rb").read()


# -- hil fmu info ----------------------------------------------------------------------------------------
def test_info(tmp_path):
    buf = io.StringIO()
    assert info("x3d", Console(file=buf, width=200)) == 0
    text = buf.getvalue()
    assert "2.0" in text and "co-simulation (x3d)" in text and "thrust_cmd" in text and "stepSize 0.001" in text
    (tmp_path / "x.fmu").write_text("no")
    buf = io.StringIO()
    assert info(str(tmp_path / "x.fmu"), Console(file=buf, width=200)) == 2
    assert "not an FMU" in buf.getvalue()


# -- devices ---------------------------------------------------------------------------------------------
def test_device_param(tmp_path):
    """``device:`` names a rig device ``{fmu: ...}``; an ``emulated`` one falls back to the node's ``fmu:``."""
    doc = _scenario({"fmu": None, "device": "plant", "start_values": {"V": 12.0}}, duration="20ms")
    doc["rig"]["devices"] = {"plant": {"fmu": "dc_motor"}}
    res = _run(doc, tmp_path, sub="a")
    assert res.exit_code == 0, res.error
    assert _series(res, "motor/omega")[1][-1] > 0
    doc["rig"]["devices"] = {"plant": {"fmu": "missing/plant.fmu"}}
    with pytest.raises(ScenarioError) as exc:  # found at validation: its ports cannot be known
        validate(doc)
    assert "plant.fmu" in exc.value.message and "no such file" in exc.value.message
    doc["rig"]["devices"] = {"plant": {"fmu": "emulated"}}
    doc["rig"]["nodes"][0]["params"]["fmu"] = "dc_motor"
    res = _run(doc, tmp_path, sub="c")
    assert res.exit_code == 0, res.error


def test_logs_go_to_their_instance_and_fmpy_default_logging_survives(capsys):
    """fmpy's C logger proxy keeps one process-wide logger: each model must get its own lines, and
    fmpy's default callbacks must keep printing after our models are gone (no dangling callback)."""
    import gc

    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave

    a, b = FmuModel(fmu_path("dc_motor"), instance_name="a"), FmuModel(fmu_path("dc_motor"), instance_name="b")
    a.initialize(0.0)
    b.initialize(0.0)
    with pytest.raises(FmuError):
        a.set("omega", 1.0)
    assert any("omega is an output" in line for line in a.log) and not b.log
    a.close()
    b.close()
    del a, b
    gc.collect()
    path = str(fmu_path("dc_motor"))
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier="dc_motor", instanceName="raw")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        fmu.setReal([md.modelVariables[[v.name for v in md.modelVariables].index("omega")].valueReference], [1.0])
    assert "omega is an output" in capsys.readouterr().out
    fmu.terminate()
    fmu.freeInstance()


def test_timeline_names_fmu_tunables_directly(tmp_path):
    """`param: {node.<tunable>: value}` reaches the FMU; a fixed or unknown variable is invalid input."""
    from hil.scenario import ScenarioError, load
    from hil.scenario.loader import validate

    base = load(ROOT / "scenarios/plants/dc_motor_open_loop.yaml")
    assert any(ev.param == {"motor.b": 0.01} for ev in base.scenario.timeline)
    for bad, words in (("J", "not tunable"), ("nosuch", "no variable")):
        doc = dict(base.document)
        doc["timeline"] = [{"at": "1s", "param": {f"motor.{bad}": 1.0}}]
        with pytest.raises(ScenarioError) as exc:
            validate(doc, file=base.file)
        assert words in str(exc.value) and f"timeline[0].param.motor.{bad}" in str(exc.value)


def test_fmi3_plant_runs_in_the_node_like_its_fmi2_twin(tmp_path):
    """fmus/dc_motor/fmi3 (FMI 3.0 CS) validates, and the fmu node gives the FMI 2.0 twin's samples bit for bit."""
    from fmpy.validation import validate_fmu

    from hil.record import read_samples
    from hil.scenario import load

    assert validate_fmu(str(fmu_path("dc_motor_fmi3"))) == []
    base = ROOT / "scenarios/plants/dc_motor_open_loop.yaml"
    same = ["timeline=[{at: 0.1s, set: {V: 12}}]", "checks=[]", "rig.nodes.motor.params.parameters={J: 0.005}"]
    runs = {}
    for name in ("dc_motor", "dc_motor_fmi3"):
        loaded = load(base, overrides=same + [f"rig.nodes.motor.params.fmu={name}"])
        res = run(loaded, out_dir=str(tmp_path / name))
        assert res.exit_code == 0, res.error
        runs[name] = read_samples(res.recording)
    for port in ("omega", "theta", "i"):
        assert runs["dc_motor"][f"motor/{port}"] == runs["dc_motor_fmi3"][f"motor/{port}"]
    omega = [float(p.split(b":")[1].rstrip(b"}")) for _, _, p in runs["dc_motor_fmi3"]["motor/omega"]]
    assert abs(omega[-1] - 0.4 * 12 / (2 * 0.001 + 0.4 * 0.4)) < 1e-3


def test_fmi3_invalid_parameter_is_a_fault_with_the_fmu_log(tmp_path):
    from hil.scenario import load

    base = ROOT / "scenarios/plants/dc_motor_open_loop.yaml"
    loaded = load(base, overrides=["rig.nodes.motor.params.fmu=dc_motor_fmi3", "timeline=[]", "checks=[]",
                                   "rig.nodes.motor.params.parameters={J: -1}"])
    res = run(loaded, out_dir=str(tmp_path / "bad"))
    assert res.exit_code == 3
    assert "dc_motor_fmi3.fmu" in res.error and "J must be > 0" in res.error


@pytest.mark.parametrize("solver, tol", [("euler", 2e-3), ("cvode", 1e-4)])
def test_model_exchange_with_a_solver_from_the_scenario(tmp_path, solver, tol):
    """`interface: me` steps the FMU's derivatives with the scenario's solver; it tracks the co-simulation
    run and reaches the closed-form steady state."""
    from hil.record import RecordingSignals
    from hil.scenario import load

    base = ROOT / "scenarios/plants/dc_motor_open_loop.yaml"
    same = ["timeline=[{at: 0.1s, set: {V: 12}}]", "checks=[]", "rig.nodes.motor.params.fmu=dc_motor_fmi3",
            "rig.nodes.motor.params.parameters={J: 0.005}"]
    series = {}
    for name, extra in (("cs", ["rig.nodes.motor.params.interface=cs"]),
                        ("me", ["rig.nodes.motor.params.interface=me", f"rig.nodes.motor.params.solver={solver}",
                                "rig.nodes.motor.params.solver_step=10us", "rig.nodes.motor.params.tolerance=1e-8"])):
        res = run(load(base, overrides=same + extra), out_dir=str(tmp_path / name))
        assert res.exit_code == 0, res.error
        series[name] = RecordingSignals.from_file(res.recording).series("motor/omega")
    (tc, wc), (tm, wm) = series["cs"], series["me"]
    assert np.array_equal(tc, tm)
    assert np.max(np.abs(wc - wm)) < tol * 30
    assert abs(wm[-1] - 0.4 * 12 / (2 * 0.001 + 0.4 * 0.4)) < tol * 30
