"""What a node process's frames carry (``hil.engine.remote.crossing``): only the samples that leave it -- read
by a node of another process, or recorded by the runner -- and the recording is the same bytes as in one
process whatever ``outputs.record`` keeps."""

from __future__ import annotations

from hil.engine.remote import crossing
from hil.runner import PASSED, run
from hil.scenario import load
from hil.scenario.plan import make_plan
from tests.conftest import ROOT

SLICE = ROOT / "scenarios" / "motor_speed_pid.yaml"
GROUPS = ["rig.nodes.motor.process=plant", "rig.nodes.bridge.process=plant", "rig.nodes.speed.process=control",
          "rig.nodes.pid.process=control"]


def test_only_the_wires_between_processes_cross_without_a_recording():
    plan = make_plan(load(SLICE, overrides=GROUPS), run_id="t", layout="procs")
    leaves = crossing(plan.system, None)
    outputs = {f"{n}/{p}" for n, man in plan.loaded.manifests.items() for p in man["outputs"]}
    assert {t for t in outputs if leaves(t)} == {"bridge/EncoderFeedback.Count", "bridge/EncoderFeedback.stamp",
                                                 "pid/u", "timeline/speed_ref"}
    recorded = crossing(plan.system, plan.records)  # the default records everything
    assert all(recorded(t) for t in outputs)


def test_a_narrowed_recording_is_the_same_bytes_across_processes(tmp_path):
    """Only pid/* and the checked signals recorded: the node processes send those and the wires between them;
    the leader waits for exactly those, and the file is the one process's, byte for byte."""
    loaded = load(SLICE, overrides=[*GROUPS, "duration=400ms", "checks=[]", 'outputs.record=["pid/*"]', "outputs.plots=[]"])
    a = run(loaded, layout="inproc", out_dir=str(tmp_path / "inproc"), reports=False)
    b = run(loaded, layout="procs", out_dir=str(tmp_path / "procs"), reports=False)
    assert a.exit_code == b.exit_code == PASSED, (a.error, b.error)
    assert 0 < a.samples == b.samples
    assert (tmp_path / "inproc/recording.mcap").read_bytes() == (tmp_path / "procs/recording.mcap").read_bytes()


def test_a_run_without_a_recording_ends_across_processes():
    """Nothing recorded: only the three samples a step between the groups travel, and the run ends (the
    leader waits for no sample it will not get)."""
    res = run(load(SLICE, overrides=[*GROUPS, "duration=300ms", "checks=[]"]), layout="procs", out_dir=None, reports=False)
    assert res.exit_code == PASSED, res.error
    assert res.sim_s == 0.3
