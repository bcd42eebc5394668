"""FMI conformance: the ``fmu`` node against ``fmpy.simulate_fmu`` on FMUs built from ``fmus/`` that exercise
every FMI 3.0 type, arrays, events and discrete inputs in model exchange, and a terminate request.

The conformance FMUs (``bouncing_ball_fmi3``, ``van_der_pol_fmi3``, ``all_types_fmi3``) are written on
``fmus/common/fmi3_frame.h``, which enforces what an importer must do: a discrete input set in
continuous-time mode, a fixed parameter set after initialization, a value of the wrong type or size, an
unknown log category — each is an fmi3Error with the reason in the FMU's log.
"""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from rich.console import Console

from hil.drivers.plant.build import fmu_path
from hil.drivers.fmu.info import info
from hil.drivers.plant.model import FmuError, FmuModel
from hil.record import RecordingSignals
from hil.runner import run
from hil.scenario.errors import ScenarioError
from hil.scenario.loader import validate


def _doc(fmu: str, params: dict | None = None, *, duration="1s", period="1ms", signals=None, wiring=(),
         timeline=(), name="plant") -> dict:
    node = {"name": name, "type": "fmu", "period": period, "params": {"fmu": fmu, **(params or {})}}
    return {"name": "conformance", "duration": duration, "rig": {"nodes": [node]}, "signals": signals or {},
            "wiring": list(wiring), "timeline": list(timeline), "outputs": {"junit": False, "report": False}}


def _run(doc: dict, tmp_path, sub="out", layout="inproc"):
    return run(validate(doc), layout=layout, out_dir=str(tmp_path / sub), console=Console(file=io.StringIO()))


def _signals(res) -> RecordingSignals:
    return RecordingSignals.from_file(res.recording)


def _bounce_times(t, bounces) -> np.ndarray:
    return np.asarray(t)[1:][np.diff(np.asarray(bounces)) > 0]


def _fmpy_me(fmu: str, **kw):
    """``fmpy.simulate_fmu`` in model exchange. fmpy 0.3.32 re-applies discrete inputs in its root function, in
    continuous-time mode, which FMI forbids (the conformance frame refuses it); between events they keep
    their value, so the instance handed to fmpy drops just those calls."""
    from fmpy import extract, read_model_description, simulate_fmu
    from fmpy.fmi2 import FMU2Model
    from fmpy.fmi3 import FMU3Model

    md = read_model_description(fmu)
    fmi3 = md.fmiVersion.startswith("3")
    # (FMI 2.0 value references are per type; these FMUs use Real references no discrete input shares)
    discrete = {(v.type, v.valueReference) for v in md.modelVariables if v.causality == "input" and
                (v.variability != "continuous" or v.type not in ("Float32", "Float64", "Real"))}
    unzipped = extract(fmu)
    cls = FMU3Model if fmi3 else FMU2Model
    inst = cls(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.modelExchange.modelIdentifier)
    inst.instantiate()
    mode = {"continuous": False}

    def tracking(fn, continuous):
        def call(*a):
            mode["continuous"] = continuous
            return fn(*a)
        return call

    def guarded(fn, type_):
        def call(component, vrs, n, *values):
            if mode["continuous"] and all((type_, vrs[k]) in discrete for k in range(n)):
                return 0
            return fn(component, vrs, n, *values)
        return call

    inst.enterEventMode = tracking(inst.enterEventMode, False)
    inst.enterContinuousTimeMode = tracking(inst.enterContinuousTimeMode, True)
    for t in (("Float64", "Int32", "Boolean") if fmi3 else ("Real", "Integer", "Boolean")):
        name = f"fmi3Set{t}" if fmi3 else f"fmi2Set{t}"
        setattr(inst, name, guarded(getattr(inst, name), t))
    try:
        return simulate_fmu(fmu, fmi_type="ModelExchange", fmu_instance=inst, **kw)
    finally:
        inst.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)


# -- item 7: model exchange with discrete inputs ----------------------------------------------------------
BALLS = ["bouncing_ball", "bouncing_ball_fmi3"]  # FMI 2.0 (Real, Integer, Boolean, String) and FMI 3.0


@pytest.mark.parametrize("ball", BALLS)
def test_me_wiring_one_continuous_input_sets_only_it(tmp_path, ball):
    """Only the wired continuous input changes, so only it is set; the discrete inputs (e, max_bounces,
    sticky, label) are left alone in continuous-time mode (setting them there is an FMI error)."""
    doc = _doc(ball, {"interface": "me"}, duration="0.5s", signals={"push": {"initial": 0.0}},
               wiring=["timeline/push -> plant/push"], timeline=[{"at": "0.1s", "set": {"push": 4.0}}])
    res = _run(doc, tmp_path)
    assert res.exit_code == 0, res.error
    t, h = _signals(res).series("plant/h")
    # free fall to 0.101 s, then g - 4 (the node sees the push one period after the timeline set it)
    k = int(np.searchsorted(t, 300_000_000))
    t1 = 0.101
    expected = 1 - 9.81 * t1 ** 2 / 2 - 9.81 * t1 * (0.3 - t1) - (9.81 - 4.0) * (0.3 - t1) ** 2 / 2
    assert h[k] == pytest.approx(expected, abs=1e-4)  # CVode at its default tolerance, 1e-5


@pytest.mark.parametrize("ball", BALLS)
def test_me_discrete_inputs_change_at_events_like_fmpy(tmp_path, ball):
    """Discrete Real, Integer, Boolean and String inputs change during a model-exchange run; each change
    is an event. The bounces match fmpy's own model-exchange run with the same input changes."""
    signals = {"e": {"initial": 0.7}, "sticky": {"initial": 0}, "max_bounces": {"initial": 1000}}
    doc = _doc(ball, {"interface": "me", "outputs": ["h", "v", "bounces", "label_length"]},
               duration="3s", signals=signals,
               wiring=["timeline/e -> plant/e", "timeline/sticky -> plant/sticky",
                       "timeline/max_bounces -> plant/max_bounces"],
               timeline=[{"at": "1.2s", "set": {"e": 0.9}},
                         {"at": "0.5s", "param": {"plant.label": "bouncing"}},
                         {"at": "2.0s", "set": {"max_bounces": 5}}])
    res = _run(doc, tmp_path)
    assert res.exit_code == 0, res.error
    rs = _signals(res)
    t, bounces = rs.series("plant/bounces")
    _, label_length = rs.series("plant/label_length")
    assert label_length[int(np.searchsorted(t, 400_000_000))] == 4      # "ball"
    assert label_length[int(np.searchsorted(t, 600_000_000))] == 8      # "bouncing", set at an event
    # max_bounces = 5 at 2.0 s (visible at 2.001 s), when 4 bounces are done: the 5th ends the simulation
    assert bounces[-1] == 5
    assert any("requested the end of its simulation" in text for _, text in _logs(rs))
    # the same changes in fmpy's own ME run: discrete inputs at 1.201 s and 2.001 s
    table = np.array([(0.0, 0.7, 1000), (1.201, 0.7, 1000), (1.201, 0.9, 1000), (2.001, 0.9, 1000),
                      (2.001, 0.9, 5), (3.0, 0.9, 5)], dtype=[("time", float), ("e", float), ("max_bounces", np.int32)])
    ref = _fmpy_me(str(fmu_path(ball)), stop_time=3.0, output_interval=1e-3, input=table,
                   output=["h", "bounces"], record_events=False)
    ours, theirs = _bounce_times(t, bounces), _bounce_times(np.round(ref["time"] * 1e9), ref["bounces"])
    assert len(theirs) == 4 and len(ours) == 5  # fmpy stops at the 5th bounce before recording it
    np.testing.assert_array_equal(ours[:4], theirs)  # in the same sample
    t_h, h = rs.series("plant/h")
    assert np.all(h[t_h >= ours[-1]] == h[-1])  # held after the end of the model's simulation
    n = len(ref["h"])
    np.testing.assert_allclose(h[:n], ref["h"], atol=1e-3)


def _rows(rs: RecordingSignals, topic: str) -> list[tuple[int, dict]]:
    """(t_ns, decoded message) of every sample on ``topic``."""
    import msgspec

    return [(t, msgspec.json.decode(data)) for t, _, data in rs.samples.get(topic, [])]


def _logs(rs: RecordingSignals) -> list[tuple[int, str]]:
    return [(t, m["text"]) for t, m in _rows(rs, "plant/log")]


# -- item 8: model-exchange accuracy -----------------------------------------------------------------------
def test_me_van_der_pol_is_as_accurate_as_fmpy_me(tmp_path):
    """CVode keeps its state across communication steps: the node is at least as accurate as fmpy's own
    model-exchange run at the same tolerance (both against a run at 1e-11). Restarting the solver at every
    step made it about 90 times less accurate."""
    from fmpy import simulate_fmu

    fmu = str(fmu_path("van_der_pol_fmi3"))
    res = _run(_doc("van_der_pol_fmi3", {"interface": "me", "tolerance": 1e-5}, duration="10s", period="10ms"),
               tmp_path)
    assert res.exit_code == 0, res.error
    t, x0 = _signals(res).series("plant/x0")
    kw = dict(fmi_type="ModelExchange", stop_time=10.0, output_interval=0.01, output=["x0"])
    exact = simulate_fmu(fmu, relative_tolerance=1e-11, **kw)["x0"]
    theirs = simulate_fmu(fmu, relative_tolerance=1e-5, **kw)["x0"]
    assert len(x0) == len(exact) == 1001
    err_ours, err_fmpy = np.abs(x0 - exact).max(), np.abs(theirs - exact).max()
    assert err_ours <= 2 * err_fmpy, (err_ours, err_fmpy)


def test_me_bounce_times_match_fmpy(tmp_path):
    from fmpy import simulate_fmu

    res = _run(_doc("bouncing_ball_fmi3", {"interface": "me"}, duration="3s"), tmp_path)
    assert res.exit_code == 0, res.error
    t, bounces = _signals(res).series("plant/bounces")
    ref = simulate_fmu(str(fmu_path("bouncing_ball_fmi3")), fmi_type="ModelExchange", stop_time=3.0,
                       output_interval=1e-3, output=["h", "bounces"], record_events=False)
    ours, theirs = _bounce_times(t, bounces), _bounce_times(np.round(ref["time"] * 1e9), ref["bounces"])
    assert len(ours) == len(theirs) == 7
    np.testing.assert_array_equal(ours, theirs)  # each bounce in the same sample
    assert ours[0] / 1e9 == pytest.approx(np.sqrt(2 / 9.81), abs=1e-3)
    _, h = _signals(res).series("plant/h")
    np.testing.assert_allclose(h, ref["h"], atol=1e-4)


# -- item 9: every FMI 3.0 type, arrays ----------------------------------------------------------------------
TYPES = ["Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Boolean",
         "Enumeration"]
STARTS = {"Float32_in": 0.25, "Float64_in": -3.5, "Int8_in": -128, "UInt8_in": 255, "Int16_in": 32767,
          "UInt16_in": 65535, "Int32_in": -2**31, "UInt32_in": 2**32 - 1, "Int64_in": 2**63 - 1,
          "UInt64_in": 2**64 - 1, "Boolean_in": False, "Enumeration_in": 3, "String_in": "héllo",
          "Binary_in": "deadbeef", "vec_in": [0.5, -1.0, 2.0]}


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_model_reads_and_writes_every_fmi3_type(kind):
    with FmuModel(fmu_path("all_types_fmi3"), kind=kind, start_values={**STARTS, "gains": [2, 3, 4]}) as m:
        m.initialize(0.0)
        for name, value in STARTS.items():
            out = m.get(name.replace("_in", "_out"))
            if name == "Binary_in":
                assert out == bytes.fromhex(value)
            elif name == "vec_in":
                assert m.get("vec_out") == [1.0, -3.0, 8.0]
            else:
                assert out == value and type(out) is type(value), name  # exact: Int64 2^63-1, UInt64 2^64-1
        assert m.get("shifted") == [100 + 32767 - 2**16, -100 + 32767]  # Int16 wraps inside the FMU, as C does
        assert m.get_many(["gains", "offsets"]) == [[2.0, 3.0, 4.0], [100, -100]]


@pytest.mark.parametrize("name, value, match", [
    ("Int8_in", 128, r"Int8 variable 'Int8_in': 128 is out of range \(-128 to 127\)"),
    ("UInt16_in", -1, r"UInt16 variable 'UInt16_in': -1 is out of range"),
    ("Int64_in", 2**63, r"Int64 variable 'Int64_in': 9223372036854775808 is out of range"),
    ("Int32_in", 1.5, r"Int32 variable 'Int32_in': 1.5 is not an integer"),
    ("vec_in", [1.0, 2.0], r"Float64 variable 'vec_in': it has 3 element\(s\), got 2"),
    ("Binary_in", "xyz", r"Binary variable 'Binary_in'"),
])
def test_a_value_that_does_not_fit_names_the_variable(name, value, match):
    """Never a silent wrap (ctypes truncates integers) nor a bare ctypes error."""
    with FmuModel(fmu_path("all_types_fmi3")) as m:
        with pytest.raises(FmuError, match=match):
            m.set(name, value)


def test_node_publishes_every_numeric_type_and_arrays_like_fmpy(tmp_path):
    """Default outputs: every numeric output (String and Binary left out), arrays as Vector ports; the
    recording equals fmpy's co-simulation with the same start values and a tunable array parameter change."""
    from fmpy import simulate_fmu

    starts = {k: v for k, v in STARTS.items() if k not in ("Int64_in", "UInt64_in")}
    doc = _doc("all_types_fmi3", {"start_values": starts, "parameters": {"gains": [2, 3, 4]}}, duration="0.1s",
               period="10ms", timeline=[{"at": "50ms", "param": {"plant.parameters": {"offsets": [1, 2]}}}])
    loaded = validate(doc)
    outputs = loaded.manifests["plant"]["outputs"]
    assert "String_out" not in outputs and "Binary_out" not in outputs
    assert outputs["vec_out"]["schema"] == "hil.Vector" and outputs["Int8_out"]["schema"] == "hil.Scalar"
    res = _run(doc, tmp_path)
    assert res.exit_code == 0, res.error
    rs = _signals(res)
    ref = simulate_fmu(str(fmu_path("all_types_fmi3")), stop_time=0.1, output_interval=0.01,
                       start_values={**starts, "gains": [2, 3, 4]})
    for t in TYPES:
        if t in ("Int64", "UInt64"):
            continue
        _, ours = rs.series(f"plant/{t}_out")
        np.testing.assert_array_equal(ours, np.asarray(ref[f"{t}_out"], dtype=float), err_msg=t)
    _, integral = rs.series("plant/integral")
    np.testing.assert_allclose(integral, ref["integral"], rtol=0, atol=1e-12)
    vec = [m["values"] for _, m in _rows(rs, "plant/vec_out")]
    assert len(vec) == 11 and vec[0] == [1.0, -3.0, 8.0]
    shifted = [m["values"] for _, m in _rows(rs, "plant/shifted")]
    # offsets change at 50 ms and show from the next sample (10 ms period)
    assert shifted[5] == [100 + 32767 - 2**16, -100 + 32767] and shifted[6] == [1 + 32767 - 2**16, 2 + 32767 - 2**16]


def test_array_and_type_mistakes_are_scenario_errors_with_their_place():
    for params, where, text in [
        ({"parameters": {"gains": 2.0}}, "params.parameters.gains", "gains is an array of 3: give a list"),
        ({"parameters": {"gains": [1, 2]}}, "params.parameters.gains", "gains has 3 elements, got 2"),
        ({"start_values": {"UInt8_in": 256}}, "params.start_values.UInt8_in", "256 is out of range (0 to 255)"),
        ({"start_values": {"Float64_in": "x"}}, "params.start_values.Float64_in", "Float64 takes a number"),
        ({"start_values": {"nope": 1}}, "params.start_values.nope", "has no variable 'nope'"),
        ({"outputs": ["String_out"]}, "params.outputs", "'String_out' is a String variable"),
    ]:
        with pytest.raises(ScenarioError) as exc:
            validate(_doc("all_types_fmi3", params))
        assert exc.value.path == f"rig.nodes[0].{where}" and text in exc.value.message, (params, exc.value)


# -- item 10: fmi_logging --------------------------------------------------------------------------------------
def test_fmi_logging_turns_on_the_fmus_categories(tmp_path):
    """fmpy's categories are objects: their names are passed (the frame rejects an unknown category)."""
    with FmuModel(fmu_path("all_types_fmi3"), fmi_logging=True, start_values={"stop_at": 0.25}) as m:
        m.initialize(0.0)
        assert any("debug logging on" in line for line in m.log)
    res = _run(_doc("dc_motor", {"fmi_logging": True}, duration="10ms"), tmp_path)
    assert res.exit_code == 0, res.error


# -- item 11: a binary that does not load ---------------------------------------------------------------------
def _rewrite(src, dst, change):
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            out = change(item.filename, data)
            if out is not None:
                zout.writestr(out[0], out[1])
    return dst


def test_corrupt_and_foreign_binaries_are_runtime_faults_naming_the_platforms(tmp_path):
    src = fmu_path("dc_motor")
    corrupt = _rewrite(src, tmp_path / "corrupt.fmu",
                       lambda n, d: (n, b"\x7fELF garbage" if n.endswith(".so") else d))
    foreign = _rewrite(src, tmp_path / "foreign.fmu",
                       lambda n, d: (n.replace("binaries/linux64/", "binaries/darwin64/").replace(".so", ".dylib"), d))
    for path, text in [(corrupt, "its binary binaries/linux64/dc_motor.so does not load here"),
                       (foreign, "it has no binary for this platform (linux64)")]:
        cwd = os.getcwd()
        with pytest.raises(FmuError) as exc:
            FmuModel(path)
        assert os.getcwd() == cwd  # fmpy's chdir into the (deleted) binaries folder is undone
        assert str(path) in str(exc.value) and text in str(exc.value)
        assert "the FMU has: " in str(exc.value) and "sources" in str(exc.value)
        buf = io.StringIO()
        assert info(str(path), Console(file=buf, width=300)) == 3
        assert text in buf.getvalue()


def test_cli_run_with_a_corrupt_binary_exits_3_and_writes_error_log_under_a_relative_out(tmp_path):
    corrupt = _rewrite(fmu_path("dc_motor"), tmp_path / "corrupt.fmu",
                       lambda n, d: (n, b"not a library" if n.endswith(".so") else d))
    (tmp_path / "s.yaml").write_text(
        "name: corrupt\nduration: 10ms\nrig:\n  nodes:\n    - {name: motor, type: fmu, period: 1ms, "
        f"params: {{fmu: {corrupt.name}}}}}\n")
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "run", "s.yaml", "--out", "out"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 3, proc.stdout + proc.stderr
    assert "corrupt.fmu" in proc.stdout + proc.stderr and "Traceback" not in proc.stdout + proc.stderr
    assert (tmp_path / "out" / "error.log").is_file()


# -- item 12 ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["cs", "me"])
def test_terminate_request_ends_the_models_simulation_normally(tmp_path, kind):
    """all_types requests termination at stop_at (a time event): the run ends normally (exit 0), the
    outputs hold from there, and the node says so in its log — in co-simulation and model exchange."""
    doc = _doc("all_types_fmi3", {"interface": kind, "parameters": {"stop_at": 0.0505}}, duration="0.1s",
               period="1ms")
    res = _run(doc, tmp_path)
    assert res.exit_code == 0, res.error
    rs = _signals(res)
    t, integral = rs.series("plant/integral")
    assert len(t) == 101  # 0 to 0.1 s
    assert integral[50] == pytest.approx(2.5 * 0.050, abs=1e-9)
    assert np.all(integral[51:] == pytest.approx(2.5 * 0.0505, abs=1e-9))  # reached 50.5 ms, then held
    logs = _logs(rs)
    assert len(logs) == 1 and logs[0][0] == 51_000_000 and "t = 0.0505 s" in logs[0][1]


def test_fmi2_discard_with_terminated_status_ends_the_models_simulation(tmp_path):
    """fmi2DoStep's discard with fmi2Terminated (the tank ran dry at 0.4 s) is the end of the model's
    simulation, not "fmi2DoStep returned discard" (exit 3); the recording equals fmpy's up to there."""
    from fmpy import simulate_fmu

    res = _run(_doc("tank", duration="0.6s"), tmp_path)
    assert res.exit_code == 0, res.error
    rs = _signals(res)
    t, h = rs.series("plant/h")
    ref = simulate_fmu(str(fmu_path("tank")), stop_time=0.6, output_interval=1e-3, output=["h"])
    assert len(ref) == 401 and ref["time"][-1] == pytest.approx(0.4)  # fmpy stops where the slave did
    np.testing.assert_allclose(h[:401], ref["h"], rtol=0, atol=1e-12)
    assert len(h) == 601 and np.all(h[401:] == h[400]) and abs(h[400]) < 1e-9
    logs = _logs(rs)
    assert len(logs) == 1 and "t = 0.4 s" in logs[0][1] and "tank.fmu" in logs[0][1]


def test_scheduled_execution_only_fmu_says_what_it_has(tmp_path):
    def se_only(name, data):
        if name == "modelDescription.xml":
            text = data.decode()
            text = text.replace('<ModelExchange modelIdentifier="all_types_fmi3" canGetAndSetFMUState="true" '
                                'canSerializeFMUState="true"/>', "")
            start = text.index("<CoSimulation")
            end = text.index("/>", start) + 2
            text = text[:start] + '<ScheduledExecution modelIdentifier="all_types_fmi3"/>' + text[end:]
            return name, text.encode()
        return name, data

    path = _rewrite(fmu_path("all_types_fmi3"), tmp_path / "se.fmu", se_only)
    with pytest.raises(ScenarioError) as exc:  # (scheduled execution runs: see test_fmu_clocks.py)
        validate(_doc(str(path)))
    assert "offers scheduled execution but has no input clock" in exc.value.message
    with pytest.raises(FmuError, match=r"no co-simulation \(cs\) interface \(it has scheduled execution"):
        FmuModel(path, kind="cs")


def test_validate_names_the_place_of_an_fmu_mistake(tmp_path):
    """`hil validate` reads the FMU: a wrong start value name is an error at its line (exit 2), before a run."""
    scn = tmp_path / "s.yaml"
    scn.write_text("name: s\nduration: 10ms\nrig:\n  nodes:\n    - name: motor\n      type: fmu\n      period: 1ms\n"
                   "      params:\n        fmu: dc_motor\n        start_values:\n          omega_strat: 1\n")
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "validate", str(scn)], capture_output=True, text=True,
                          timeout=120)
    out = " ".join((proc.stdout + proc.stderr).split())
    assert proc.returncode == 2, out
    assert "s.yaml:11" in out and "start_values.omega_strat" in out and "no variable 'omega_strat'" in out
