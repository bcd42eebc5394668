"""FMI 3.0 clocks and event mode in the ``fmu`` node, on ``clocks_fmi3`` (fmus/clocks: a periodic, a
triggered and a countdown input clock, two output clocks, clocked variables; co-simulation in event mode
and scheduled execution). The FMU refuses what an importer must not do (a doStep over a tick, a clock
ticked off its time, a clocked input set while its clock is silent), so a run that passes drove it right.

The references are loops written here on fmpy's own FMU3 API (``FMU3Slave`` instantiated with event mode:
``doStep``, ``enterEventMode``, ``setClock``, ``updateDiscreteStates``, ``getClock``,
``getIntervalDecimal``, ``enterStepMode``; ``FMU3ScheduledExecution.activateModelPartition``), following
the standard step by step -- fmpy's ``simulate_fmu`` itself ticks no clocks (it refuses clocked FMUs) --
and the counts the model description documents, worked out by hand.
"""

from __future__ import annotations

import io
import shutil

import numpy as np
import pytest
from rich.console import Console

from hil.drivers.plant.build import fmu_path
from hil.record import RecordingSignals
from hil.runner import run
from hil.scenario.errors import ScenarioError
from hil.scenario.loader import validate

FMU = "clocks_fmi3"
VR = {"u": 1, "x": 2, "delay": 4, "sample_in": 6, "held": 7, "ticks": 8, "triggers": 9, "countdowns": 10,
      "alarms": 11, "crossings": 12}
TICK, TRIGGER, COUNTDOWN, ALARM, CROSSING = 1001, 1002, 1003, 1004, 1005
INTS = ["ticks", "triggers", "countdowns", "alarms", "crossings"]


def _doc(params: dict, *, duration="0.1s", interface=None, nodes=(), wiring=(), signals=None, timeline=()):
    node = {"name": "c", "type": "fmu", "period": "1ms",
            "params": {"fmu": FMU, **({"interface": interface} if interface else {}), **params}}
    return {"name": "clocks", "duration": duration, "rig": {"nodes": [node, *nodes]}, "wiring": list(wiring),
            "signals": signals or {}, "timeline": list(timeline), "outputs": {"junit": False, "report": False}}


def _run(doc, tmp_path, sub="out", layout="inproc"):
    res = run(validate(doc), layout=layout, out_dir=str(tmp_path / sub), console=Console(file=io.StringIO()))
    assert res.exit_code == 0, res.error
    return res, RecordingSignals.from_file(res.recording)


def _reference_cs(stop_ms: int, u: float, triggers_ms: list[int], delay: float = 0.025):
    """The standard's co-simulation algorithm with event mode, on fmpy's FMU3Slave, 1 ms steps: outputs at
    each ms after the events at that instant."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave, fmi3Clock, fmi3Float64, fmi3IntervalQualifier, fmi3ValueReference

    path = str(fmu_path(FMU))
    md = read_model_description(path)
    unzipped = extract(path)
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="clocks_fmi3", instanceName="ref")
    fmu.instantiate(eventModeUsed=True)
    fmu.setFloat64([VR["u"], VR["delay"]], [u, delay])
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    countdown_due, rows = None, {}

    def event(t_ms, ticking):
        nonlocal countdown_due
        if ticking:
            vrs = sorted(ticking)  # tick (priority 0), trigger (1), countdown (2)
            fmu.fmi3SetClock(fmu.component, (fmi3ValueReference * len(vrs))(*vrs), len(vrs),
                             (fmi3Clock * len(vrs))(*[True] * len(vrs)))
            if TRIGGER in ticking:
                fmu.setFloat64([VR["sample_in"]], [t_ms / 1000.0])
        while fmu.updateDiscreteStates()[0]:
            pass
        fmu.getClock([ALARM, CROSSING])
        iv, q = (fmi3Float64 * 1)(), (fmi3IntervalQualifier * 1)()
        fmu.getIntervalDecimal((fmi3ValueReference * 1)(COUNTDOWN), iv, q)
        if q[0] == 2:
            countdown_due = t_ms + round(iv[0] * 1000)
        fmu.enterStepMode()

    def due(t_ms):
        out = {TICK} if t_ms % 10 == 0 else set()
        if t_ms in triggers_ms:
            out.add(TRIGGER)
        if countdown_due == t_ms:
            out.add(COUNTDOWN)
        return out

    def sample(t_ms):
        rows[t_ms] = [fmu.getFloat64([VR["x"], VR["held"]]), fmu.getInt32([VR[n] for n in INTS])]

    event(0, due(0))  # (the FMU is in event mode after initialization)
    sample(0)
    for k in range(stop_ms):
        ev = fmu.doStep(k / 1000.0, 1e-3)[0]
        t = k + 1
        ticking = due(t)
        if ticking or ev:
            if countdown_due == t:
                countdown_due = None
            fmu.enterEventMode()
            event(t, ticking)
        sample(t)
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(unzipped, ignore_errors=True)
    return rows


def _node_rows(sig: RecordingSignals):
    series = {n: sig.series(f"c/{n}") for n in ["x", "held", *INTS]}
    t = series["x"][0]
    return {int(round(ts / 1e6)): [[series["x"][1][k], series["held"][1][k]], [int(series[n][1][k]) for n in INTS]]
            for k, ts in enumerate(t)}


def test_co_simulation_ticks_every_clock_kind_like_the_reference_loop(tmp_path):
    """Timeline signal ``s`` feeds the clocked input ``sample_in``; the node sets it only at ``trigger``'s
    ticks (the schedule: 5 and 42 ms). Outputs at every ms equal the reference loop's, and the counts are
    the hand-worked ones: tick at 0, 10, ... 100 ms (11); countdown 25 ms after each trigger (30, 67);
    alarm every 5th input tick (at 30, 60, 100 ms); crossing when x = 20 t crosses 1 and 2 (50, 100 ms)."""
    doc = _doc({"clock_ticks": {"trigger": ["5ms", "42ms"]}, "start_values": {"u": 20.0}},
               signals={"s": {"initial": 0.0}}, wiring=["timeline/s -> c/sample_in"],
               timeline=[{"at": "3ms", "set": {"s": 0.005}}, {"at": "40ms", "set": {"s": 0.042}}])
    _, sig = _run(doc, tmp_path)
    node = _node_rows(sig)
    ref = _reference_cs(100, 20.0, [5, 42])
    # (the reference sets sample_in = t/1000 at each trigger: the node's input, visible one period after the
    #  timeline set it and held until the tick, is 0.005 at 5 ms and 0.042 at 42 ms -- the same values)
    for t_ms in (0, 4, 5, 6, 29, 30, 31, 42, 50, 60, 67, 99, 100):
        assert node[t_ms][1] == ref[t_ms][1], t_ms
        assert node[t_ms][0] == pytest.approx(ref[t_ms][0], abs=1e-12), t_ms
    assert node == {k: [pytest.approx(v[0], abs=1e-12), v[1]] for k, v in ref.items()}
    assert node[100][1] == [11, 2, 2, 3, 2]
    assert node[42][0][1] == pytest.approx(0.084) and node[41][0][1] == pytest.approx(0.01)
    # output clocks as events: the tick count, published only at the steps where the clock ticked
    t, alarms = sig.series("c/alarm")
    assert list(t) == [30_000_000, 60_000_000, 100_000_000] and list(alarms) == [1, 2, 3]
    assert list(sig.series("c/crossing")[0]) == [50_000_000, 100_000_000]


def _reference_se(stop_ms: int, triggers_ms: list[int], delay: float):
    """Scheduled execution on fmpy's FMU3ScheduledExecution: partitions in priority order at each instant."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3ScheduledExecution, fmi3Float64, fmi3IntervalQualifier, fmi3ValueReference

    path = str(fmu_path(FMU))
    md = read_model_description(path)
    unzipped = extract(path)
    fmu = FMU3ScheduledExecution(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="clocks_fmi3", instanceName="ref")
    fmu.instantiate()
    fmu.setFloat64([VR["delay"]], [delay])
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    due, rows = None, {}
    for t in range(stop_ms + 1):
        ticking = ([TICK] if t % 10 == 0 else []) + ([TRIGGER] if t in triggers_ms else []) + \
                  ([COUNTDOWN] if due == t else [])
        done = set()
        while ticking:
            clock = ticking.pop(0)
            done.add(clock)
            if clock == COUNTDOWN:
                due = None
            fmu.activateModelPartition(clock, t / 1000.0)
            if clock == TRIGGER:  # (fmpy's clockUpdate is a no-op: the reference asks after every trigger)
                iv, q = (fmi3Float64 * 1)(), (fmi3IntervalQualifier * 1)()
                fmu.getIntervalDecimal((fmi3ValueReference * 1)(COUNTDOWN), iv, q)
                due = t + round(iv[0] * 1000)
                if due == t and COUNTDOWN not in done:  # an interval of 0: after the partitions due now
                    ticking = sorted(ticking + [COUNTDOWN])
        rows[t] = fmu.getInt32([VR[n] for n in INTS])
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(unzipped, ignore_errors=True)
    return rows


@pytest.mark.parametrize("delay", [0.025, 0.0])
def test_scheduled_execution_activates_partitions_like_the_reference_loop(tmp_path, delay):
    """The same FMU through its scheduled-execution interface: tick's partitions every 10 ms, trigger's at
    the schedule, countdown's ``delay`` after each trigger -- with delay 0 at the trigger's own instant,
    after it (the case of the Reference FMUs' ``Clocks``, whose countdown clock ticks at the instant of the
    partition that sets it)."""
    doc = _doc({"clock_ticks": {"trigger": ["5ms", "42ms", "60ms"]}, "parameters": {"delay": delay}}, interface="se")
    _, sig = _run(doc, tmp_path)
    series = {n: sig.series(f"c/{n}") for n in INTS}
    node = {int(round(t / 1e6)): [int(series[n][1][k]) for n in INTS] for k, t in enumerate(series["ticks"][0])}
    ref = _reference_se(100, [5, 42, 60], delay)
    assert node == ref
    if delay == 0:
        # at 60 ms: tick (6 + 3 = 9th input tick), trigger (10th: alarm), countdown (11th) -- one instant
        assert node[60][:3] == [7, 3, 3] and node[59][:3] == [6, 2, 2]
        assert node[100] == [11, 3, 3, 3, 0]  # 17 input ticks: alarms at the 5th, 10th, 15th
    else:  # countdowns at 30 ms (5 + 25) and 85 ms: the trigger at 60 ms re-set the one due at 67 ms
        assert node[100] == [11, 3, 2, 3, 0] and node[29][2] == 0 and node[30][2] == 1
        assert node[84][2] == 1 and node[85][2] == 2


def test_an_output_clock_ticks_another_fmus_input_clock_over_the_bus(tmp_path):
    """``c/alarm -> b/trigger``: c's alarms (its 5th and 10th tick: 40 and 90 ms) reach b at its next step
    (sampled data), where its trigger ticks after its outputs are published: b's count shows it one more
    period later (42, 92 ms); b's countdown follows 25 ms after the tick (66 ms)."""
    b = {"name": "b", "type": "fmu", "period": "1ms", "params": {"fmu": FMU}}
    doc = _doc({}, nodes=[b], wiring=["c/alarm -> b/trigger"])
    _, sig = _run(doc, tmp_path)
    t, trig = sig.series("b/triggers")
    changes = [int(t[k]) for k in range(1, len(t)) if trig[k] != trig[k - 1]]
    assert list(sig.series("c/alarm")[0]) == [40_000_000, 90_000_000]
    assert changes == [42_000_000, 92_000_000]
    t, cd = sig.series("b/countdowns")
    assert [int(t[k]) for k in range(1, len(t)) if cd[k] != cd[k - 1]] == [66_000_000]


def test_clocks_are_identical_across_runs_and_layouts(tmp_path):
    b = {"name": "b", "type": "fmu", "period": "2ms", "params": {"fmu": FMU, "interface": "se"}}
    doc = _doc({"clock_ticks": {"trigger": ["5ms", "42ms"]}, "step_size": "500us", "start_values": {"u": 30.0}},
               nodes=[b], wiring=["c/alarm -> b/trigger", "timeline/s -> c/sample_in"],
               signals={"s": {"initial": 0.5}}, timeline=[{"at": "20ms", "set": {"s": 2.0}}])
    a1, _ = _run(doc, tmp_path, "a1")
    a2, _ = _run(doc, tmp_path, "a2")
    p, _ = _run(doc, tmp_path, "p", layout="procs")
    data = open(a1.recording, "rb").read()
    assert data == open(a2.recording, "rb").read() == open(p.recording, "rb").read()


def test_step_size_is_cut_at_ticks_off_its_grid(tmp_path):
    """step_size 3 ms does not reach the 10 ms ticks: the communication step is cut there (the FMU can
    change its step size), so the FMU never refuses a doStep and the counts are those of 1 ms steps."""
    doc = _doc({"clock_ticks": {"trigger": ["5ms"]}, "step_size": "3ms"}, duration="0.03s")
    doc["rig"]["nodes"][0]["period"] = "3ms"
    _, sig = _run(doc, tmp_path)
    t, ticks = sig.series("c/ticks")
    assert int(ticks[-1]) == 3 + 1  # at 0, 10, 20 ms, and 30 ms (the run's end is a step at 30 ms)


@pytest.mark.parametrize("params, where, what", [
    ({"clock_ticks": {"tick": ["5ms"]}}, "clock_ticks.tick", "no triggered input clock"),
    ({"clock_ticks": {"nope": ["5ms"]}}, "clock_ticks.nope", "triggered input clocks: trigger"),
    ({"inputs": ["trigger"]}, "inputs", "is a clock"),
    ({"interface": "me"}, "interface", "no model exchange"),
])
def test_clock_parameters_are_validated(params, where, what):
    with pytest.raises(ScenarioError, match=rf"params\.{where}: .*{what}"):
        validate(_doc(params))


def test_co_simulation_without_event_mode_is_refused_by_the_fmu_and_hil_uses_event_mode():
    """The FMU refuses an instance without event mode (clocks need it); hil's instance has it."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    from hil.drivers.plant.model import FmuModel

    md = read_model_description(str(fmu_path(FMU)))
    unzipped = extract(str(fmu_path(FMU)))
    lines = []
    try:
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="clocks_fmi3", instanceName="no_events")
        with pytest.raises(Exception, match="Failed to instantiate"):
            fmu.instantiate(eventModeUsed=False, logMessage=lambda env, st, cat, msg: lines.append(msg))
        assert lines == [b"this FMU has clocks: instantiate it with eventModeUsed = true"]
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)
    m = FmuModel(fmu_path(FMU))
    try:
        assert m.event_mode and set(m.clocks) == {"tick", "trigger", "countdown", "alarm", "crossing"}
        assert m.clocks["tick"].interval == 0.01 and m.clocks["countdown"].priority == 2
    finally:
        m.close()
