"""``hil import ssp``: SSP 1.0 systems written here (SystemStructure.ssd per the SSP 1.0 schema, FMUs built
from fmus/, .ssv and .ssm files) become scenarios that validate and run like hand-written ones; what hil
cannot express is an error naming the file, the line and the element."""

from __future__ import annotations

import io
import os
import subprocess
import sys
import zipfile

import pytest
from rich.console import Console

from hil.drivers.plant.build import fmu_path
from hil.drivers.fmu.ssp import SspError, import_ssp
from hil.record import RecordingSignals
from hil.runner import run
from hil.scenario.loader import load, validate

NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
      'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"')

#: Two tanks in cascade at the root (upper.q_out -> lower.q_in through the root's connectors), and a nested
#: system "drive": a DC motor whose speed drives wheel a of the omni base (rad/s -> rad/s). Parameters:
#: inline (the upper tank's inflow, a start value), an .ssv with a prefix and an .ssm renaming one with a
#: linear transformation (the lower tank's area), a system-level binding (the motor's voltage).
SSD = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} version="1.0" name="plant_system">
  <ssd:System name="root">
    <ssd:Elements>
      <ssd:Component name="upper" type="application/x-fmu-sharedlibrary" source="resources/tank.fmu" implementation="CoSimulation">
        <ssd:Connectors>
          <ssd:Connector name="q_in" kind="input"><ssc:Real unit="m3/s"/></ssd:Connector>
          <ssd:Connector name="q_out" kind="output"><ssc:Real unit="m3/s"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="inflow">
                <ssv:Parameters>
                  <ssv:Parameter name="q_in"><ssv:Real value="0.002"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="lower" source="resources/tank.fmu">
        <ssd:Connectors>
          <ssd:Connector name="q_in" kind="input"><ssc:Real unit="m3/s"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/lower.ssv" prefix="lower_">
            <ssd:ParameterMapping source="resources/lower.ssm"/>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:System name="drive">
        <ssd:Connectors>
          <ssd:Connector name="wheel_speed" kind="output"><ssc:Real unit="rad/s"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:Elements>
          <ssd:Component name="motor" source="resources/dc_motor.fmu">
            <ssd:Connectors>
              <ssd:Connector name="omega" kind="output"><ssc:Real unit="rad/s"/></ssd:Connector>
            </ssd:Connectors>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>
          <ssd:Connection startElement="motor" startConnector="omega" endConnector="wheel_speed"/>
        </ssd:Connections>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="supply">
                <ssv:Parameters>
                  <ssv:Parameter name="motor.V"><ssv:Real value="6"/></ssv:Parameter>
                  <ssv:Parameter name="motor.R"><ssv:Real value="2.5"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:System>
      <ssd:Component name="base" source="resources/omni_base.fmu">
        <ssd:Connectors>
          <ssd:Connector name="omega_a" kind="input"><ssc:Real unit="rad/s"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="upper" startConnector="q_out" endElement="lower" endConnector="q_in"/>
      <ssd:Connection startElement="drive" startConnector="wheel_speed" endElement="base" endConnector="omega_a"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.5"/>
</ssd:SystemStructureDescription>
"""
SSV = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet {NS} version="1.0" name="lower">
  <ssv:Parameters>
    <ssv:Parameter name="lower_area_cm2"><ssv:Real value="5000"/></ssv:Parameter>
    <ssv:Parameter name="other_thing"><ssv:Real value="1"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""
SSM = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping {NS} version="1.0">
  <ssm:MappingEntry source="area_cm2" target="A"><ssc:LinearTransformation factor="0.0001" offset="0"/></ssm:MappingEntry>
</ssm:ParameterMapping>
"""


def _ssp(tmp_path, ssd=SSD, name="system.ssp", extra=None):
    path = tmp_path / name
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        zf.writestr("resources/lower.ssv", SSV)
        zf.writestr("resources/lower.ssm", SSM)
        for fmu in ("tank", "dc_motor", "omni_base"):
            zf.write(fmu_path(fmu), f"resources/{fmu}.fmu")
        for k, v in (extra or {}).items():
            zf.writestr(k, v)
    return path


def test_import_writes_a_scenario_that_runs_like_the_hand_written_one(tmp_path):
    ssp = _ssp(tmp_path)
    doc = import_ssp(str(ssp), str(tmp_path / "plant.yaml"))
    nodes = {n["name"]: n for n in doc["rig"]["nodes"]}
    assert set(nodes) == {"upper", "lower", "drive_motor", "base"}
    assert sorted(doc["wiring"]) == ["drive_motor/omega -> base/omega_a", "upper/q_out -> lower/q_in"]
    assert nodes["upper"]["params"] == {"fmu": "plant_fmus/resources/tank.fmu", "interface": "cs",
                                        "start_values": {"q_in": 0.002}}
    assert nodes["lower"]["params"]["parameters"] == {"A": pytest.approx(0.5)}  # 5000 cm2 through the .ssm
    assert nodes["drive_motor"]["params"]["parameters"] == {"R": 2.5}
    assert nodes["drive_motor"]["params"]["start_values"] == {"V": 6.0}
    assert doc["duration"] == "0.5s" and (tmp_path / "plant_fmus" / "resources" / "tank.fmu").is_file()
    imported = run(load(tmp_path / "plant.yaml"), out_dir=str(tmp_path / "a"), console=Console(file=io.StringIO()))
    assert imported.exit_code == 0, imported.error
    # the same system written by hand
    fm = {n: str(fmu_path(n)) for n in ("tank", "dc_motor", "omni_base")}
    hand = {"name": "plant_system", "duration": "0.5s", "rig": {"nodes": [
        {"name": "upper", "type": "fmu", "period": "1ms", "params": {"fmu": fm["tank"], "interface": "cs", "start_values": {"q_in": 0.002}}},
        {"name": "lower", "type": "fmu", "period": "1ms", "params": {"fmu": fm["tank"], "parameters": {"A": 0.5}}},
        {"name": "drive_motor", "type": "fmu", "period": "1ms", "params": {"fmu": fm["dc_motor"], "parameters": {"R": 2.5}, "start_values": {"V": 6.0}}},
        {"name": "base", "type": "fmu", "period": "1ms", "params": {"fmu": fm["omni_base"]}}]},
        "wiring": ["upper/q_out -> lower/q_in", "drive_motor/omega -> base/omega_a"]}
    written = run(validate(hand), out_dir=str(tmp_path / "b"), console=Console(file=io.StringIO()))
    a, b = RecordingSignals.from_file(imported.recording), RecordingSignals.from_file(written.recording)
    for ref in ("lower/h", "upper/h", "drive_motor/omega", "base/x", "base/psi"):
        assert list(a.series(ref)[1]) == list(b.series(ref)[1]), ref
    # the wire through the nested system's connector: the wheel turns with the motor (6 V, R = 2.5)
    assert a.series("drive_motor/omega")[1][-1] > 1 and abs(a.series("base/psi")[1][-1]) > 1e-3


def test_cli_import_then_validate(tmp_path):
    ssp = _ssp(tmp_path)
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "import", "ssp", str(ssp), "-o", "s.yaml"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "s.yaml: 4 fmu node(s), 2 wire(s), duration 0.5s" in proc.stdout
    assert "# node drive_motor: SSP component root.drive.motor" in (tmp_path / "s.yaml").read_text()
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "validate", "s.yaml"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def _line_of(text: str, needle: str) -> int:
    return next(k for k, line in enumerate(text.splitlines(), 1) if needle in line)


@pytest.mark.parametrize("change, needle, what", [
    (('<ssd:Connection startElement="upper" startConnector="q_out" endElement="lower" endConnector="q_in"/>',
      '<ssd:Connection startElement="upper" startConnector="q_out" endElement="lower" endConnector="q_in">'
      '<ssc:LinearTransformation factor="2"/></ssd:Connection>'), "ssc:LinearTransformation",
     "LinearTransformation is not supported"),
    (('<ssd:Connector name="omega_a" kind="input"><ssc:Real unit="rad/s"/>',
      '<ssd:Connector name="omega_a" kind="input"><ssc:Real unit="rpm"/>'), 'name="omega_a"',
     "connector 'omega_a' has unit 'rpm', its FMU variable 'rad/s'"),
    (('startElement="drive" startConnector="wheel_speed" endElement="base" endConnector="omega_a"',
      'startElement="upper" startConnector="q_out" endElement="base" endConnector="omega_a"'), 'endConnector="omega_a"',
     "unit 'm3/s' to 'rad/s'; hil does not convert units"),
    (('source="resources/omni_base.fmu"', 'type="application/x-ssp-package" source="resources/omni_base.fmu"'),
     'name="base"', "type 'application/x-ssp-package': hil imports FMUs"),
    (('<ssv:Parameter name="motor.R">', '<ssv:Parameter name="motor.Rx">'), 'name="motor.Rx"' , None),
])
def test_what_hil_cannot_express_is_an_error_at_its_line(tmp_path, monkeypatch, change, needle, what):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    _check_errors(tmp_path, change, needle, what)
    assert list((tmp_path / "tmp").iterdir()) == []  # no temporary copy of the FMUs left behind


def _check_errors(tmp_path, change, needle, what):
    ssd = SSD.replace(*change)
    assert ssd != SSD
    if what is None:  # a parameter the FMU does not have: named with its component's line
        with pytest.raises(SspError, match=r"system\.ssp!SystemStructure\.ssd:\d+: component 'root\.drive\.motor': "
                                           r"parameter 'Rx' is no variable"):
            import_ssp(str(_ssp(tmp_path, ssd)), str(tmp_path / "s.yaml"))
        return
    with pytest.raises(SspError) as exc:
        import_ssp(str(_ssp(tmp_path, ssd)), str(tmp_path / "s.yaml"))
    assert what in str(exc.value)
    assert str(exc.value).startswith(f"{tmp_path / 'system.ssp'}!SystemStructure.ssd:{_line_of(ssd, needle)}:")


def test_a_broken_archive_is_a_clear_error(tmp_path):
    with pytest.raises(SspError, match="SystemStructure.ssd is not in the archive"):
        import_ssp(str(_empty(tmp_path)), str(tmp_path / "s.yaml"))
    with pytest.raises(SspError, match=r"bad\.ssp!SystemStructure\.ssd:\d+: not well-formed XML"):
        import_ssp(str(_ssp(tmp_path, SSD.replace("<ssd:Elements>", "<ssd:Elements", 1), name="bad.ssp")), str(tmp_path / "s.yaml"))
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "import", "ssp", str(_empty(tmp_path)), "-o", "s.yaml"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "not in the archive" in proc.stdout + proc.stderr and "Traceback" not in proc.stderr


def _empty(tmp_path):
    path = tmp_path / "empty.ssp"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("README.txt", "no system here")
    return path


# -- hil run SYSTEM.ssp ------------------------------------------------------------------------------------
def test_hil_run_takes_the_ssp_itself(tmp_path, monkeypatch):
    """``load("system.ssp")`` (so ``hil run``/``hil validate``) runs what ``hil import ssp`` writes: the same
    signals; the import is made once, in a cache folder named after the archive's SHA-256."""
    monkeypatch.setenv("HIL_SSP_CACHE", str(tmp_path / "cache"))
    ssp = _ssp(tmp_path)
    direct = run(load(ssp), out_dir=str(tmp_path / "a"), console=Console(file=io.StringIO()))
    import_ssp(str(ssp), str(tmp_path / "plant.yaml"))
    imported = run(load(tmp_path / "plant.yaml"), out_dir=str(tmp_path / "b"), console=Console(file=io.StringIO()))
    assert direct.exit_code == imported.exit_code == 0
    a, b = RecordingSignals.from_file(direct.recording), RecordingSignals.from_file(imported.recording)
    for ref in ("lower/h", "upper/h", "drive_motor/omega", "base/x", "base/psi"):
        assert list(a.series(ref)[1]) == list(b.series(ref)[1]), ref
    (cached,) = (tmp_path / "cache").iterdir()  # one folder, nothing half-written beside it
    assert (cached / "system.yaml").is_file() and (cached / "system_fmus" / "resources" / "tank.fmu").is_file()
    mtime = (cached / "system.yaml").stat().st_mtime_ns
    load(ssp)
    assert (cached / "system.yaml").stat().st_mtime_ns == mtime  # (reused, not imported again)


def test_hil_run_on_an_ssp_hil_cannot_express_exits_2_at_its_line(tmp_path):
    env = {**os.environ, "HIL_SSP_CACHE": str(tmp_path / "cache")}
    ssd = SSD.replace('<ssd:Connection startElement="upper" startConnector="q_out" endElement="lower" endConnector="q_in"/>',
                      '<ssd:Connection startElement="upper" startConnector="q_out" endElement="lower" endConnector="q_in">'
                      '<ssc:LinearTransformation factor="2"/></ssd:Connection>')
    bad = _ssp(tmp_path, ssd, name="bad.ssp")
    for command in ("validate", "run"):
        proc = subprocess.run([sys.executable, "-m", "hil.cli", command, str(bad)], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=120)
        out = proc.stdout + proc.stderr
        assert proc.returncode == 2 and "Traceback" not in out, out
        assert f"bad.ssp!SystemStructure.ssd:{_line_of(ssd, 'ssc:LinearTransformation')}:" in out
        assert "LinearTransformation is not supported" in out
    proc = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(_empty(tmp_path)), "-q"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "not in the archive" in proc.stdout + proc.stderr
    assert list((tmp_path / "cache").iterdir()) == []  # no half import left in the cache


# -- an SSP written by another tool ----------------------------------------------------------------------
def _pyssp_tanks(tmp_path):
    """Two tanks in cascade written with pyssp_standard (a Python SSP library from the package index, its
    own writer: generationTool="pyssp_standard"): an .ssv bound at the system, names ``<element>.<var>``."""
    pyssp = pytest.importorskip("pyssp_standard.ssp", reason="pyssp-standard (the dev extra) is not installed")
    from pyssp_standard.common_content_ssc import TypeReal
    from pyssp_standard.ssd import Component, Connection, Connector, DefaultExperiment, ParameterBinding, System
    from pyssp_standard.ssv import SSV

    with SSV(tmp_path / "tanks.ssv", mode="w") as ssv:
        ssv.add_parameter("upper.q_in", value=0.002, unit="m3/s")
        ssv.add_parameter("lower.A", value=0.5, unit="m2")
    path = tmp_path / "tanks.ssp"
    with pyssp.SSP(path, mode="w") as ssp:
        ssp.add_resource(fmu_path("tank"))
        ssp.add_resource(tmp_path / "tanks.ssv")
        with ssp.system_structure as ssd:
            ssd.name, ssd.version = "tanks", "1.0"
            system = System(name="root")
            for name, connectors in (("upper", [("q_in", "input", "m3/s"), ("q_out", "output", "m3/s")]),
                                     ("lower", [("q_in", "input", "m3/s"), ("h", "output", "m")])):
                c = Component()
                c.name, c.source, c.implementation = name, "resources/tank.fmu", "CoSimulation"
                c.component_type = "application/x-fmu-sharedlibrary"
                c.connectors = [Connector(name=n, kind=k, type_=TypeReal(unit)) for n, k, unit in connectors]
                system.elements.append(c)
            system.connections.append(Connection(start_element="upper", start_connector="q_out",
                                                 end_element="lower", end_connector="q_in"))
            system.parameter_bindings = [ParameterBinding(source="resources/tanks.ssv")]
            ssd.system = system
            ssd.default_experiment = DefaultExperiment()
            ssd.default_experiment.start_time, ssd.default_experiment.stop_time = 0.0, 0.5
    return path


def test_an_ssp_written_by_pyssp_standard_runs_like_the_hand_written_system(tmp_path, monkeypatch):
    monkeypatch.setenv("HIL_SSP_CACHE", str(tmp_path / "cache"))
    path = _pyssp_tanks(tmp_path)
    with zipfile.ZipFile(path) as zf:
        assert b'generationTool="pyssp_standard"' in zf.read("SystemStructure.ssd")
    from fmpy.ssp.ssd import read_ssd

    read_ssd(str(path), validate=True)  # (fmpy checks it against the SSP 1.0 schema: the file is standard)
    loaded = load(path)
    fmu = str(fmu_path("tank"))
    hand = {"name": "tanks", "duration": "0.5s", "outputs": {"junit": False, "report": False},
            "rig": {"nodes": [
                {"name": "upper", "type": "fmu", "period": "1ms", "params": {"fmu": fmu, "start_values": {"q_in": 0.002}}},
                {"name": "lower", "type": "fmu", "period": "1ms", "params": {"fmu": fmu, "parameters": {"A": 0.5}}}]},
            "wiring": ["upper/q_out -> lower/q_in"]}
    a = run(loaded, out_dir=str(tmp_path / "a"), console=Console(file=io.StringIO()))
    b = run(validate(hand), out_dir=str(tmp_path / "b"), console=Console(file=io.StringIO()))
    sa, sb = RecordingSignals.from_file(a.recording), RecordingSignals.from_file(b.recording)
    for ref in ("upper/h", "upper/q_out", "lower/h"):
        assert list(sa.series(ref)[1]) == list(sb.series(ref)[1]), ref
    doc = import_ssp(str(path), str(tmp_path / "t.yaml"))  # (the bindings, through the system's .ssv)
    params = {n["name"]: n["params"] for n in doc["rig"]["nodes"]}
    assert params["upper"]["start_values"] == {"q_in": 0.002} and params["lower"]["parameters"] == {"A": 0.5}
