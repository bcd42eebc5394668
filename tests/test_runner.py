"""Runner behaviour with real Zenoh sessions and real processes: determinism, layouts, faults, stalls."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hil.record import RecordingSignals, read_samples
from hil.runner import FAULT, INVALID, PASSED, run
from hil.scenario import load
from tests.conftest import ROOT, RT_SETTINGS, SCENARIOS, assert_held_or_lost, hil_cli, real_time_run

CHAIN = """\
name: chain
seed: 7
duration: 20ms
rig:
  nodes:
    - {name: a, type: "tests.nodes:Counter", period: 1ms}
    - {name: b, type: "tests.nodes:Counter", period: 1ms}
    - {name: c, type: "tests.nodes:Counter", period: 2ms, offset: 1ms}
wiring:
  - a/out -> b/inp
  - {from: b/out, to: c/inp, latency: 3ms}
"""


def _values(out_dir, ref):
    t, v = RecordingSignals.from_file(str(out_dir / "recording.mcap")).series(ref)
    return t, v


def test_sampled_data_semantics(write_scenario, tmp_path):
    """A sample from step t is seen strictly after t; a 3 ms link shows it 3 ms later."""
    res = run(load(write_scenario(CHAIN)), out_dir=str(tmp_path / "o"))
    assert res.exit_code == PASSED
    t, seen_b = _values(tmp_path / "o", "b/seen")
    # a publishes n at t = (n-1) ms; b at t = k ms sees a's value from (k-1) ms, i.e. k.
    assert seen_b[0] == -1.0
    np.testing.assert_array_equal(seen_b[1:], np.arange(1, len(seen_b)))
    tc, seen_c = _values(tmp_path / "o", "c/seen")
    # c steps at 1, 3, 5 ... ms; b's value published at t_pub is visible from t_pub + 3 ms, b publishes k+1 at k ms.
    expected = [-1.0 if tt < 3_000_000 else (tt - 3_000_000) // 1_000_000 + 1 for tt in tc]
    np.testing.assert_array_equal(seen_c, expected)


def test_same_scenario_twice_is_bit_identical(tmp_path):
    loaded = load(SCENARIOS / "first_order_pid.yaml")
    a = run(loaded, out_dir=str(tmp_path / "a"))
    b = run(loaded, out_dir=str(tmp_path / "b"))
    assert a.exit_code == b.exit_code == PASSED
    assert (tmp_path / "a/recording.mcap").read_bytes() == (tmp_path / "b/recording.mcap").read_bytes()


def test_inproc_and_procs_layouts_are_identical(tmp_path):
    loaded = load(SCENARIOS / "first_order_pid.yaml", overrides=["duration=0.6s", "checks=[]"])
    a = run(loaded, layout="inproc", out_dir=str(tmp_path / "inproc"))
    b = run(loaded, layout="procs", out_dir=str(tmp_path / "procs"))
    assert a.exit_code == b.exit_code == PASSED, (a.error, b.error)
    sa, sb = read_samples(a.recording), read_samples(b.recording)
    assert sorted(sa) == sorted(sb)
    for topic in sa:  # topic by topic, stamp by stamp, byte by byte
        assert sa[topic] == sb[topic], topic
    assert (tmp_path / "inproc/recording.mcap").read_bytes() == (tmp_path / "procs/recording.mcap").read_bytes()


def test_different_seed_changes_noise_faults(write_scenario, tmp_path):
    text = CHAIN + """\
signals: {}
timeline:
  - {at: 0s, fault: {on: b/inp, kind: noise, std: 0.5}}
"""
    path = write_scenario(text)
    runs = {}
    for seed in (1, 1, 2):
        out = tmp_path / f"s{seed}-{len(runs)}"
        assert run(load(path), seed=seed, out_dir=str(out)).exit_code == PASSED
        runs.setdefault(seed, []).append(_values(out, "b/seen")[1])
    np.testing.assert_array_equal(runs[1][0], runs[1][1])
    assert not np.array_equal(runs[1][0], runs[2][0])
    assert np.std(runs[1][0][1:] - np.arange(1, 21)) == pytest.approx(0.5, rel=0.5)


@pytest.mark.parametrize("fault, check", [
    ("{on: b/inp, kind: drop, probability: 1.0}", lambda t, v: np.all(v[(t > 5e6) & (t <= 10e6)] == 5)),
    ("{on: b/inp, kind: freeze}", lambda t, v: np.all(v[(t > 5e6) & (t <= 10e6)] == 5)),
    ("{on: b/inp, kind: bias, bias: 100}", lambda t, v: np.all(v[(t > 5e6) & (t <= 10e6)] == np.arange(6, 11) + 100)),
    # Delayed samples arrive 2 ms late; the one from 9 ms lands after the undelayed one from 10 ms (reordering).
    ("{on: b/inp, kind: delay, delay: 2ms}", lambda t, v: list(v[5:13]) == [5, 5, 6, 7, 8, 9, 10, 12]),
    ("{on: b/inp, kind: duplicate, probability: 1.0}", lambda t, v: np.array_equal(v[1:], np.arange(1, 21))),
])
def test_link_faults(write_scenario, tmp_path, fault, check):
    """Faults act on samples published inside [at, until): here 5 ms to 10 ms."""
    path = write_scenario(CHAIN + f"signals: {{}}\ntimeline:\n  - {{at: 5ms, until: 10ms, fault: {fault}}}\n")
    res = run(load(path), out_dir=str(tmp_path / "o"))
    assert res.exit_code == PASSED
    t, v = _values(tmp_path / "o", "b/seen")
    assert check(t, v), v
    assert v[-1] == 20  # faults end at `until`; the last step is at the end, 20 ms


def test_timeline_param_change(write_scenario, tmp_path):
    path = write_scenario(CHAIN + "timeline:\n  - {at: 10ms, param: {a.gain: 10}}\n")
    run(load(path), out_dir=str(tmp_path / "o"))
    t, v = _values(tmp_path / "o", "a/out")
    assert v[t == 9_000_000][0] == 10 and v[t == 10_000_000][0] == 110


HANG = """\
name: hang
duration: 1s
stall_timeout: 2
rig:
  nodes:
    - {name: source, type: "tests.nodes:Counter", period: 1ms}
    - {name: wedged, type: "tests.nodes:Hang", period: 1ms, params: {at_step: 50}}
wiring:
  - source/out -> wedged/inp
"""


@pytest.mark.parametrize("layout", ["inproc", "procs"])
def test_stalled_node_exit_3_names_node(write_scenario, tmp_path, layout):
    path = write_scenario(HANG.replace("wiring:\n  - source/out -> wedged/inp", "wiring: []"))
    proc = hil_cli("run", path, "--layout", layout, "--out", tmp_path / "o", "-q")
    assert proc.returncode == FAULT, proc.stderr
    assert "'wedged'" in proc.stderr and "0.049" in proc.stderr.replace("\n", "")
    assert "Traceback" not in proc.stderr
    # Everything before the stall is in the recording.
    t, v = _values(tmp_path / "o", "source/out")
    assert len(v) >= 49 and v[48] == 49


def test_crash_keeps_recording_and_exit_3(write_scenario, tmp_path):
    path = write_scenario(HANG.replace('"tests.nodes:Hang", period: 1ms, params: {at_step: 50}',
                                       '"tests.nodes:Crash", period: 1ms, params: {at_step: 30}').replace(
        "wiring:\n  - source/out -> wedged/inp", "wiring: []"))
    res = run(load(path), out_dir=str(tmp_path / "o"))
    assert res.exit_code == FAULT
    assert "wedged" in res.error and "sensor unplugged" in res.error and "29ms" in res.error
    t, v = _values(tmp_path / "o", "source/out")
    assert len(v) == 30 and (tmp_path / "o/junit.xml").exists()
    assert "sensor unplugged" in (tmp_path / "o/junit.xml").read_text()


def test_realtime_keeps_period_on_average(write_scenario, tmp_path):
    """Real time: mean step interval equals the period; jitter is measured and reported (tails not asserted)."""
    # (Any number of late steps: this is about the mean period; the budget's verdict is tests/test_realtime.py's.)
    path = write_scenario(CHAIN.replace("duration: 20ms", "duration: 1s")
                          + "clock: realtime\nrealtime: {overrun: catch_up, max_late_steps: 100%}\n")
    res = run(load(path), out_dir=str(tmp_path / "o"))
    assert res.exit_code == PASSED
    assert 0.95 < res.wall_s / 1.0 < 1.6  # start-up included
    t, _ = _values(tmp_path / "o", "a/out")
    assert len(t) == 1001  # catch_up runs every step, 0 to 1 s
    stats = res.stats["a"]
    # Tails are not asserted: this machine class is descheduled for milliseconds at a time.
    assert stats["steps"] == 1001 and 0 <= stats["jitter_p50_us"] <= stats["jitter_p99_us"] <= stats["jitter_max_us"]
    assert "lateness p50" in (tmp_path / "o/report.md").read_text()


def test_realtime_procs_start_is_told_on_the_wall_clock_another_machine_can_use(write_scenario, tmp_path,
                                                                                 monkeypatch):
    """The runner's monotonic clock means nothing on another host: go carries epoch ns, and each node process
    turns it into its own monotonic clock (a wrong conversion would wait decades, or start at once)."""
    import time

    from hil.engine.leader import ZenohLeader
    from hil.time.realtime import epoch_to_monotonic, monotonic_to_epoch

    mono = time.monotonic_ns()
    assert abs(epoch_to_monotonic(monotonic_to_epoch(mono)) - mono) < 1_000_000
    said = []
    say = ZenohLeader.say
    monkeypatch.setattr(ZenohLeader, "say", lambda self, op, t0_wall=0: (said.append((op, t0_wall)),
                                                                           say(self, op, t0_wall))[1])
    path = write_scenario(CHAIN.replace("duration: 20ms", "duration: 300ms") + "clock: realtime\n")
    res = real_time_run(lambda i: run(load(path, overrides=RT_SETTINGS), layout="procs", out_dir=str(tmp_path / f"o{i}")),
                        lambda r: r.exit_code == PASSED)
    assert_held_or_lost(res)  # a machine too busy for 1 kHz says so (REALTIME_LOST); the start is what is tested
    t0 = next(t for op, t in said if op == "go")
    assert abs(t0 - time.time_ns()) < 60e9  # an epoch instant of this run, not a monotonic one
    recording = RecordingSignals.from_file(str(Path(res.out_dir) / "recording.mcap"))  # readable either way
    if res.exit_code == PASSED:
        t, _ = recording.series("a/out")
        assert len(t) >= 250 and 0.3 <= res.wall_s < 30
    else:  # lost: a node may have been stopped before its first sample reached the recording
        assert res.wall_s < 30


def test_sweep_runs_each_point(write_scenario, tmp_path):
    path = write_scenario(CHAIN + "sweep:\n  rig.nodes.a.params.gain: [1, 2]\n")
    proc = hil_cli("run", path, "--out", tmp_path / "o", "-q")
    assert proc.returncode == 0, proc.stderr
    for i, gain in enumerate((1, 2)):
        t, v = _values(tmp_path / f"o/points/{i:04d}", "a/out")
        assert v[0] == gain
    assert "sweep" in proc.stdout


def test_json_schema_covers_node_params():
    proc = hil_cli("schema")
    assert proc.returncode == 0
    import json

    doc = json.loads(proc.stdout)
    text = json.dumps(doc)
    assert '"const": "pid"' in text and "derivative_tau" in text
    kinds = doc["$defs"]["Rig"]["properties"]["devices"]["additionalProperties"]["anyOf"]
    assert {"$ref": "#/$defs/CanConfig"} in kinds and "bitrate" in doc["$defs"]["CanConfig"]["properties"]


def test_external_node_joins_and_matches_inproc(write_scenario, tmp_path):
    """A node the runner does not start (`external: true`) joins by `hil node run`; results are unchanged."""
    import subprocess
    import sys
    import threading
    import time

    from hil.bus.session import free_tcp_endpoint

    endpoint = free_tcp_endpoint()
    path = write_scenario(CHAIN)
    reference = run(load(path), out_dir=str(tmp_path / "ref"))
    loaded = load(path, overrides=["rig.nodes.b.external=true", f"bus.listen=[{endpoint}]"])
    out = tmp_path / "ext"
    box = {}
    thread = threading.Thread(target=lambda: box.setdefault("res", run(loaded, layout="procs", out_dir=str(out))))
    thread.start()
    deadline = time.monotonic() + 60
    while not (out / "plan.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    node = subprocess.Popen([sys.executable, "-m", "hil.cli", "node", "run", "--plan", str(out / "plan.json"),
                             "--name", "b", "--connect", endpoint])
    thread.join(120)
    assert node.wait(30) == 0
    assert box["res"].exit_code == PASSED, box["res"].error
    assert (out / "recording.mcap").read_bytes() == (tmp_path / "ref/recording.mcap").read_bytes()
    # An external node in one process is a mistake, named as such.
    res = run(loaded, layout="inproc", out_dir=None)
    assert res.exit_code == INVALID and "rig.nodes[1].external" in res.error


def test_killed_run_leaves_readable_recording(tmp_path):
    """SIGKILL mid-run (no chance to finish the file): everything up to the last complete chunk reads back."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "run", str(SCENARIOS / "first_order_pid.yaml"), "--out",
                             str(out), "--set", "duration=600s", "-q"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rec = out / "recording.mcap"
    deadline = time.monotonic() + 60
    while (not rec.exists() or rec.stat().st_size < 600_000) and time.monotonic() < deadline:
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    samples = read_samples(str(rec))
    assert len(samples["plant/y"]) > 1000
    t = [s[0] for s in samples["plant/y"]]
    assert t == sorted(t) and t[0] == 0


@pytest.mark.parametrize("layout", ["inproc", "procs"])
def test_log_lines_are_recorded_in_both_layouts(write_scenario, tmp_path, layout):
    path = write_scenario(CHAIN.replace("wiring:", '    - {name: talk, type: "tests.nodes:Chatty", period: 1ms}\nwiring:'))
    res = run(load(path), layout=layout, out_dir=str(tmp_path / layout))
    assert res.exit_code == PASSED, res.error
    logs = read_samples(res.recording)["talk/log"]
    assert [t for t, _, _ in logs] == [5_000_000, 15_000_000]
    assert b"step at 5000000 ns" in logs[0][2]


def test_record_selects_topics_but_keeps_checked_signals(write_scenario, tmp_path):
    text = CHAIN + """\
outputs: {record: ["a/*"], junit: false}
checks:
  - {kind: bounds, signal: c/seen, min: -1, max: 100}
"""
    res = run(load(write_scenario(text)), out_dir=str(tmp_path / "o"))
    assert res.exit_code == PASSED
    assert sorted(read_samples(res.recording)) == ["a/out", "a/seen", "c/seen"]
    assert not (tmp_path / "o/junit.xml").exists() and (tmp_path / "o/report.md").exists()


def test_process_groups_share_a_process_and_change_nothing(write_scenario, tmp_path):
    """`process: <name>` puts several nodes in one `hil node run` process; the recording is unchanged."""
    path = write_scenario(CHAIN)
    ref = run(load(path), out_dir=str(tmp_path / "ref"))
    grouped = load(path, overrides=["rig.nodes.a.process=left", "rig.nodes.b.process=left"])
    res = run(grouped, layout="procs", out_dir=str(tmp_path / "grouped"))
    assert res.exit_code == ref.exit_code == PASSED, res.error
    assert sorted(p.name for p in (tmp_path / "grouped/logs").iterdir()) == ["c.log", "left.log"]
    assert (tmp_path / "grouped/recording.mcap").read_bytes() == (tmp_path / "ref/recording.mcap").read_bytes()


def test_faults_are_identical_across_layouts(write_scenario, tmp_path):
    """Seeded faults (jitter, drop, noise, duplicate) give the same samples in one process and in many."""
    path = write_scenario(CHAIN.replace("duration: 20ms", "duration: 60ms") + """\
timeline:
  - {at: 5ms, until: 40ms, fault: {on: b/inp, kind: jitter, jitter: 3ms}}
  - {at: 10ms, until: 50ms, fault: {on: c/inp, kind: drop, probability: 0.4}}
  - {at: 0ms, fault: {on: b/inp, kind: noise, std: 0.2}}
  - {at: 20ms, until: 30ms, fault: {on: c/inp, kind: duplicate, probability: 0.5}}
""")
    a = run(load(path), layout="inproc", out_dir=str(tmp_path / "a"))
    b = run(load(path), layout="procs", out_dir=str(tmp_path / "b"))
    assert a.exit_code == b.exit_code == PASSED, b.error
    assert (tmp_path / "a/recording.mcap").read_bytes() == (tmp_path / "b/recording.mcap").read_bytes()
    seen = [v for _, v in zip(*_values(tmp_path / "a", "b/seen"))]
    assert len(set(seen)) > 40  # the noise really is in there


SLOW_CONSUMER = """\
name: slow_consumer
duration: 3s
rig:
  nodes:
    - {name: a, type: "tests.nodes:Counter", period: 10ms}
    - {name: b, type: "tests.nodes:Busy", period: 10ms, params: {work: 20000}}
wiring:
  - a/out -> b/inp
"""


def test_a_producer_runs_at_most_the_lead_window_ahead_of_a_slow_consumer(write_scenario, tmp_path):
    """Virtual time, procs: a waits on nobody and b is much slower a step, each in its own process. a runs
    ahead, but never more than the lead window beyond what the runner has recorded (before, it ran to the end
    of the run while b was a fraction of the way: its samples queued in b's process and in the runner, growing
    with the run); the recording is still the one of one process."""
    from hil.engine.remote import LEAD_WINDOW_NS

    path = write_scenario(SLOW_CONSUMER)
    ref = run(load(path), out_dir=str(tmp_path / "inproc"))
    res = run(load(path), layout="procs", out_dir=str(tmp_path / "procs"))
    assert res.exit_code == ref.exit_code == PASSED, res.error
    assert LEAD_WINDOW_NS // 2 < res.lead_ns <= LEAD_WINDOW_NS, res.lead_ns  # it ran ahead, as far as allowed
    assert (tmp_path / "procs/recording.mcap").read_bytes() == (tmp_path / "inproc/recording.mcap").read_bytes()


def test_stall_is_caught_when_the_process_ignores_sigint(write_scenario, tmp_path):
    """A run started by a parent that ignores SIGINT (it is inherited) still names the stalled node and
    keeps its recording: the watchdog interrupts with a signal of its own."""
    path = write_scenario(HANG.replace("wiring:\n  - source/out -> wedged/inp", "wiring: []"))
    code = ("import runpy, signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); "
            f"sys.argv = ['hil', 'run', {str(path)!r}, '--out', {str(tmp_path / 'o')!r}, '-q']; "
            "runpy.run_module('hil.cli', run_name='__main__')")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == FAULT, proc.stderr
    assert "'wedged'" in proc.stderr and "ignores interruption" not in proc.stderr
    t, v = _values(tmp_path / "o", "source/out")
    assert len(v) >= 49 and v[48] == 49
