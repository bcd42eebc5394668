"""The FMU's bound hot calls (drivers/plant/calls.py): compiled, straight through the library's function pointers;
as Python, through ctypes. Both give fmpy's own values bit for bit, and a failing status is the same FmuError."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from hil.drivers.plant import calls
from hil.drivers.plant.build import fmu_path
from hil.drivers.plant.model import FmuError, FmuModel

STEPS = 200
H = 1e-3
#: Stepped here and by fmpy's wrappers: an FMI 2 and an FMI 3 co-simulation FMU, inputs varied each step.
FMUS = ["dc_motor", "dc_motor_fmi3"]


def _inputs(k: int) -> list[float]:
    return [12.0 * (1 + (k % 7) / 10), 0.001 * (k % 3)]


def _ours(name: str) -> list[list[float]]:
    with FmuModel(fmu_path(name)) as m:
        m.initialize(0.0)
        inputs, outputs = m.block(["V", "tau_load"]), m.block(["omega", "theta", "i"])
        rows = []
        for k in range(STEPS):
            inputs.set(_inputs(k))
            m.do_step(k * H, H)
            rows.append(outputs.get())
        return rows


def _fmpys(name: str) -> list[list[float]]:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    path = str(fmu_path(name))
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmi3 = md.fmiVersion.startswith("3")
    fmu = (FMU3Slave if fmi3 else FMU2Slave)(guid=md.guid, unzipDirectory=extract(path),
                                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ref")
    fmu.instantiate()
    if not fmi3:
        fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    set_, get = (fmu.setFloat64, fmu.getFloat64) if fmi3 else (fmu.setReal, fmu.getReal)
    rows = []
    for k in range(STEPS):
        set_([vr["V"], vr["tau_load"]], _inputs(k))
        fmu.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
        rows.append(list(get([vr["omega"], vr["theta"], vr["i"]])))
    fmu.terminate()
    fmu.freeInstance()
    return rows


@pytest.mark.parametrize("name", FMUS)
def test_the_bound_calls_give_fmpys_values_bit_for_bit(name):
    ours, ref = _ours(name), _fmpys(name)
    assert ours == ref and len({r[0] for r in ours}) > STEPS // 2  # (the state moves: a real comparison)


def test_the_compiled_and_the_python_calls_give_the_same_bits():
    """This process's path (compiled when built) against a pure-Python process's, value for value."""
    code = ("import json, sys; sys.path[:0] = [sys.argv[1]]; import test_fmu_calls as t; "
            "print(json.dumps([t.calls.COMPILED, {n: [[v.hex() for v in r] for r in t._ours(n)] for n in t.FMUS}]))")
    env = {**os.environ, "HIL_PURE_PYTHON": "1"}
    proc = subprocess.run([sys.executable, "-c", code, os.path.dirname(__file__)], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    compiled, pure = json.loads(proc.stdout)
    assert compiled is False
    assert {n: [[v.hex() for v in r] for r in _ours(n)] for n in FMUS} == pure


def test_a_failing_status_is_an_fmu_error_naming_the_call_and_its_variables():
    with FmuModel(fmu_path("dc_motor")) as m:
        m.initialize(0.0)
        inputs = m.block(["V", "tau_load"])
        m.terminate()  # (the reference-style FMU answers any set or step after fmi2Terminate with fmi2Error)
        with pytest.raises(FmuError, match=r"fmi2SetReal\(V, tau_load\) returned error at t = 0 s; FMU log: "
                                           r"\[ERROR\] logStatusError: fmi2SetReal called after"):
            inputs.set([1.0, 0.0])
        with pytest.raises(FmuError, match=r"fmi2DoStep returned error at t = 0 s"):
            m.do_step(0.0, H)


def test_a_closed_instance_is_never_called():
    m = FmuModel(fmu_path("dc_motor"))
    m.initialize(0.0)
    inputs, outputs = m.block(["V", "tau_load"]), m.block(["omega"])
    m.close()
    for call in (lambda: inputs.set([1.0, 0.0]), outputs.get, lambda: m.do_step(0.0, H)):
        with pytest.raises(FmuError, match="the FMU instance is closed"):
            call()


def test_the_compiled_calls_are_taken_where_they_were_built():
    """Compiled (the manifest names calls and HIL_PURE_PYTHON is unset) the extension type runs; else the .py."""
    from hil.compiled import install

    chooser = install()
    assert calls.COMPILED is (chooser.choices.get("hil.drivers.plant.calls") == "compiled")
    assert calls.__file__.endswith(".py") is not calls.COMPILED
