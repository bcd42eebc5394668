"""scenarios/can/bus_faults.yaml: the speed slice on a faulty 1 Mbit/s emulated bus. The bridge goes
bus-off after the ISO count of errors and comes back 128 x 11 bit times later, publishes each state
change and the bus load, the report lists the counters, and the run is bit-identical across runs and
process layouts. The bus-load check is shown able to fail (its window moved over the babbling)."""

import json

import can
import pytest

from hil.record.reader import read_samples
from hil.runner import FAILED, PASSED, run
from hil.scenario import ScenarioError, load
from tests.conftest import ROOT

SCENARIO = ROOT / "scenarios" / "can" / "bus_faults.yaml"


def _failed(res):
    return res.error or [(r.name, r.message) for r in res.results if not r.passed]


def _topic(path, suffix):
    samples = read_samples(str(path / "recording.mcap"), keep=lambda t: t.endswith(suffix))
    (only,) = samples.values()
    return [(t, json.loads(d)["fields"]) for t, _, d in only]


def test_bus_off_and_recovery_identical_across_runs_and_layouts(tmp_path):
    a = run(load(str(SCENARIO)), out_dir=str(tmp_path / "a"))
    assert a.exit_code == PASSED, _failed(a)
    states = [f for _, f in _topic(tmp_path / "a", "bridge/bus_state")]
    assert [s["state"] for s in states] == ["error_passive", "bus_off", "error_active"]
    passive, off, back = states
    assert passive["tec"] == 128 and off["tec"] == 256  # 16 and 32 transmit errors of 8 each
    assert round((back["t"] - off["t"]) * 1e9) == 128 * 11 * 1000  # 1408 bit times at 1 Mbit/s
    assert back["tec"] == back["rec"] == 0
    loads = dict(_topic(tmp_path / "a", "bridge/stats"))
    assert loads[1_010_000_000]["bus_load"] == 1.0 and loads[1_020_000_000]["bus_load"] == 1.0  # babbling
    assert loads[900_000_000]["bus_load"] < 0.3
    counters = a.devices["can0.bridge"]["counters"]
    assert counters["bus_off"] == 1 and counters["recovered"] == 1 and counters["bus_errors"] >= 32
    report = (tmp_path / "a" / "report.md").read_text()
    assert "went bus-off at t=0.600" in report and "| bus_off |" in report.replace(" bus_off_dropped |", "")
    # the error frames of the ISO count are in the bridge's BLF log, ending in the bus-off report
    frames = [m for m in can.LogReader(str(tmp_path / "a" / "can" / "can0.bridge.blf")) if m.is_error_frame]
    assert len(frames) == counters["error_frames"]

    # another run, in another layout (each node in its own process, the bus a loopback udp_multicast group)
    c = run(load(str(SCENARIO)), layout="procs", out_dir=str(tmp_path / "c"))
    assert c.exit_code == PASSED, _failed(c)
    assert (tmp_path / "a" / "recording.mcap").read_bytes() == (tmp_path / "c" / "recording.mcap").read_bytes()
    for log in ("can0.bridge.log", "can0.bridge.blf"):
        assert (tmp_path / "a" / "can" / log).read_bytes() == (tmp_path / "c" / "can" / log).read_bytes()


def test_the_bus_load_check_fails_over_the_babbling(tmp_path):
    res = run(load(str(SCENARIO), overrides=["checks[1].window=[0.05s, 1.1s]", "duration=1.1s"]),
              out_dir=str(tmp_path))
    assert res.exit_code == FAILED
    (failed,) = [r for r in res.results if not r.passed]
    assert failed.name.startswith("bus load") and "bus_load = 1 at t=1.010 s is beyond max 0.3" in failed.message


@pytest.mark.parametrize("override, message", [
    ("rig.devices.can0.bitrate=null", "12: rig.devices.can0: faults need an emulated bus with a bitrate"),
    ("rig.devices.can0.faults[0].rate=2", "17: rig.devices.can0.faults[0]: bit error rate must be in [0, 1], got 2.0"),
    ("rig.devices.can0.faults[2].id=4096", "19: rig.devices.can0.faults[2]: id 0x1000 does not fit in 11 bits (standard identifier)"),
    ("rig.devices.can0.logs=[mf4]", "12: rig.devices.can0: log format 'mf4' is not one of log, asc, blf"),
])
def test_bus_settings_are_checked_where_they_are_written(override, message):
    with pytest.raises(ScenarioError) as err:
        load(str(SCENARIO), overrides=[override])
    assert str(err.value).endswith(f"bus_faults.yaml:{message}")
