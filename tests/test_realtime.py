"""Real time that says whether it held: the OS settings asked vs got (and refused without a traceback),
the budget's verdict (REALTIME_LOST, exit 4, checks not judged), a step past its budget ending the run
naming the node, and lateness that does not add up along a tick."""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys

import pytest

from hil.runner import PASSED, REALTIME_LOST, run
from hil.scenario import load
from hil.scenario.errors import ScenarioError
from hil.time.realtime import Budget, StepStats, allowance
from hil.time.rtsettings import locked_kib
from tests.conftest import ROOT, real_time_run

QUIET = """\
name: quiet
duration: 300ms
clock: realtime
rig:
  nodes:
    - {name: a, type: "tests.nodes:Counter", period: 1ms}
    - {name: b, type: "tests.nodes:Counter", period: 1ms}
wiring:
  - a/out -> b/inp
checks:
  - {name: a counts, kind: bounds, signal: a/out, min: 0, max: 1000}
"""

#: A node that computes ~5-10x its 1 ms period every step (no clock read: it burns by arithmetic).
BURN = QUIET.replace('{name: b, type: "tests.nodes:Counter", period: 1ms}',
                     '{name: hot, type: "tests.nodes:Burn", period: 1ms, params: {iterations: 100000}}').replace(
    "wiring:\n  - a/out -> b/inp\n", "")

ROOT_ONLY = pytest.mark.skipif(os.geteuid() != 0, reason="needs root (SCHED_FIFO, mlockall) to apply the settings")
#: Keep a CPU free for everything else: the loop goes on the last one.
LAST_CPU = max(os.sched_getaffinity(0))


def test_share_and_count_budgets():
    assert allowance(0, 1000) == 0 and allowance(5, 1000) == 5
    assert allowance("1%", 1000) == 10 and allowance("0.5%", 1001) == 5
    with pytest.raises(ValueError):
        allowance("ten", 10)
    b = Budget("1%", None, {"pid": (0, 200_000)})
    assert b.lateness_ns("pid", 1_000_000) == 200_000 and b.lateness_ns("other", 1_000_000) == 1_000_000
    held = {"steps": 990, "skipped": 10, "late": 10, "overruns": 0}
    assert b.judge({"other": held}) == []
    lost = b.judge({"pid": dict(held, late=11)})
    assert len(lost) == 1 and "'pid' 11 of 1000 steps late" in lost[0]


def test_statistics_are_preallocated_and_count_late_steps():
    st = StepStats(1_000_000, 1_000_000, capacity=2, max_lateness_ns=100_000)
    st.add(50_000, 100_000, 150_000)  # on time
    st.add(150_000, 100_000, 900_000)  # started late
    st.add(10_000, 100_000, 1_200_000)  # ended past the deadline (grows beyond the planned capacity)
    st.skipped += 1
    s = st.summary()
    assert s["steps"] == 3 and s["late"] == 3 and s["overruns"] == 1 and s["skipped"] == 1
    assert list(st.lateness) == [50_000, 150_000, 10_000] and s["response_max_us"] == 1200.0


def test_a_node_too_slow_for_its_period_loses_real_time(write_scenario, tmp_path):
    res = run(load(write_scenario(BURN)), out_dir=str(tmp_path / "o"))
    assert res.exit_code == REALTIME_LOST == 4, res.error
    assert "real time lost" in res.error and "'hot'" in res.error
    report = (tmp_path / "o/report.md").read_text().splitlines()
    assert report[2].startswith("**Result: REAL TIME LOST**")  # first, under the title
    assert "## Real time" in report[4] and "| hot |" in "\n".join(report[:15])
    assert [r.verdict for r in res.results] == ["NOT JUDGED"]  # not a failure of the checks
    assert "not judged (real time lost)" in res.results[0].message
    junit = (tmp_path / "o/junit.xml").read_text()
    assert "<skipped" in junit and "<failure" not in junit
    from mcap.reader import make_reader

    with open(tmp_path / "o/recording.mcap", "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert meta["hil.realtime"]["verdict"].startswith("real time lost") and "node.hot" in meta["hil.realtime"]


def test_a_quiet_run_holds_its_budget_and_says_so(write_scenario, tmp_path):
    extra = f"realtime: {{priority: 80, cpus: [{LAST_CPU}], gc: slack}}\n" if os.geteuid() == 0 else ""
    path = write_scenario(QUIET + extra)
    res = real_time_run(lambda i: run(load(path), out_dir=str(tmp_path / f"o{i}")), lambda r: r.exit_code == PASSED)
    assert res.exit_code == PASSED, res.error
    report = (res.out_dir and open(os.path.join(res.out_dir, "report.md")).read())
    assert "**Result: PASSED**" in report and "Real time held: every node within its budget" in report
    assert res.stats["b"]["late"] <= 3 and res.realtime_lost == []


@ROOT_ONLY
def test_settings_are_applied_reported_and_undone(write_scenario, tmp_path):
    before = os.sched_getscheduler(0), os.sched_getaffinity(0), gc.isenabled()
    path = write_scenario(QUIET + f"realtime: {{priority: 80, cpus: [{LAST_CPU}], mlock: true, gc: slack}}\n")
    res = run(load(path), out_dir=str(tmp_path / "o"))
    assert res.exit_code in (PASSED, REALTIME_LOST), res.error
    lines = res.realtime["runner"]["settings"]
    assert "scheduling: asked SCHED_FIFO 80, got SCHED_FIFO 80" in lines
    assert f"cpus: asked {LAST_CPU}, got {LAST_CPU}" in lines
    assert any(line.startswith("mlock: asked") and "MiB locked" in line for line in lines)
    assert any(line.startswith("watchdog: asked SCHED_FIFO 81, got SCHED_FIFO 81") for line in lines)
    assert res.realtime["runner"]["warnings"] == [] and res.warnings == []
    assert "scheduling: asked SCHED_FIFO 80" in (tmp_path / "o/report.md").read_text()
    # Undone for whatever runs next in this process.
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0), gc.isenabled()) == before
    assert locked_kib() == 0 and gc.get_freeze_count() == 0


_UNPRIVILEGED = r"""
import ctypes, json, resource, sys
# Root without CAP_SYS_NICE and CAP_IPC_LOCK, and no real-time or locked-memory allowance: a plain user's lot.
class Header(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]
class Data(ctypes.Structure):
    _fields_ = [("effective", ctypes.c_uint32), ("permitted", ctypes.c_uint32), ("inheritable", ctypes.c_uint32)]
libc = ctypes.CDLL(None, use_errno=True)
h, d = Header(0x20080522, 0), (Data * 2)()
assert libc.capget(ctypes.byref(h), d) == 0
for bit in (23, 14):  # CAP_SYS_NICE, CAP_IPC_LOCK
    d[0].effective &= ~(1 << bit); d[0].permitted &= ~(1 << bit)
assert libc.capset(ctypes.byref(h), d) == 0, ctypes.get_errno()
resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
resource.setrlimit(resource.RLIMIT_MEMLOCK, (64 << 10, 64 << 10))
from hil.runner import run
from hil.scenario import load
res = run(load(sys.argv[1]), out_dir=None)
print(json.dumps({"code": res.exit_code, "error": res.error, "realtime": res.realtime}))
"""


@ROOT_ONLY
def test_refused_settings_are_one_line_warnings_and_the_run_goes_on(write_scenario):
    path = write_scenario(QUIET + "realtime: {priority: 80, mlock: true}\n")
    proc = subprocess.run([sys.executable, "-c", _UNPRIVILEGED, str(path)], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    out = json.loads(proc.stdout.splitlines()[-1])
    assert out["code"] in (PASSED, REALTIME_LOST), out
    warnings = out["realtime"]["runner"]["warnings"]
    assert len(warnings) == 2 and all("\n" not in w for w in warnings)
    assert warnings[0].startswith("realtime.policy/priority: SCHED_FIFO 80 refused") and "CAP_SYS_NICE" in warnings[0]
    assert "setcap cap_sys_nice+ep" in warnings[0]
    assert warnings[1].startswith("realtime.mlock: mlockall refused") and "RLIMIT_MEMLOCK" in warnings[1]
    assert "scheduling: asked SCHED_FIFO 80, got SCHED_OTHER" in out["realtime"]["runner"]["settings"]


def test_a_step_past_its_budget_ends_the_run_naming_the_node(write_scenario, tmp_path):
    path = write_scenario(BURN.replace("iterations: 100000", "iterations: 1000000000").replace(
        "clock: realtime\n", "clock: realtime\nrealtime: {step_budget: 200ms}\n"))
    res = run(load(path), out_dir=str(tmp_path / "o"))
    assert res.exit_code == REALTIME_LOST, res.error
    assert res.error.startswith("real time lost: node 'hot'") and "step budget of 0.2 s" in res.error
    assert [r.verdict for r in res.results] == ["NOT JUDGED"] and res.wall_s < 5


def test_lateness_does_not_add_up_along_a_tick(write_scenario, tmp_path):
    """A slow node first in the tick: the node after it starts later by the slow step, which is its
    response, not its lateness (that is the machine's and the loop's: docs/engine.md, "Lateness")."""
    slow = QUIET.replace('{name: a, type: "tests.nodes:Counter", period: 1ms}',
                         '{name: a, type: "tests.nodes:Burn", period: 1ms, params: {iterations: 3000}}').replace(
        "wiring:\n  - a/out -> b/inp\n", "").replace("checks:\n  - {name: a counts, kind: bounds, signal: a/out, min: 0, max: 1000}\n", "")
    res = run(load(write_scenario(slow + "realtime: {max_late_steps: 100%}\n")), out_dir=None)
    a, b = res.stats["a"], res.stats["b"]
    assert a["step_mean_us"] > 50  # the slow step
    # b's response includes a's step; its lateness does not.
    assert b["response_p99_us"] > a["step_mean_us"]
    assert b["jitter_p50_us"] < a["jitter_p50_us"] + a["step_mean_us"] / 2


@pytest.mark.parametrize("text, where, words", [
    ("realtime: {nodes: {nosuch: {max_late_steps: 0}}}", "realtime.nodes.nosuch", "no node named 'nosuch'"),
    ("realtime: {max_late_steps: lots}", "realtime.max_late_steps", "a count of steps or a share"),
    ("realtime: {max_late_steps: -1}", "realtime.max_late_steps", "zero or more"),
    ("realtime: {cpus: {nosuch: [0]}}", "realtime.cpus.nosuch", "no process group named 'nosuch'"),
    ("realtime: {policy: other, priority: 10}", "realtime.priority", "needs policy fifo or rr"),
    ("realtime: {priority: 120}", "realtime.priority", "<= 99"),
    ("realtime: {gc: sometimes}", "realtime.gc", "Invalid enum value"),
])
def test_bad_realtime_settings_name_file_line_and_path(write_scenario, text, where, words):
    path = write_scenario(QUIET + text + "\n")
    with pytest.raises(ScenarioError) as info:
        load(path)
    msg = str(info.value)
    assert f"{path}:" in msg and where in msg and words in msg, msg


def test_a_tick_runs_its_steps_by_deadline_in_real_time(write_scenario):
    """Nodes due together step earliest deadline first in real time (declared order in virtual time): the
    1 ms node, declared after the 2 ms one, goes first."""
    from hil.engine.clock import PacedClock
    from hil.runner.run import InprocExecutor
    from hil.scenario.plan import make_plan

    text = QUIET.replace("period: 1ms}\n    - {name: b", "period: 2ms}\n    - {name: b")
    plan = make_plan(load(write_scenario(text)), run_id="order", seed=0, clock="realtime", layout="inproc",
                     out_dir=None)
    ex = InprocExecutor(plan, None, None)
    ex.build()
    engine = ex.engine
    names = [h.name for h in engine.hosts]
    assert names == ["timeline", "a", "b"]
    engine.start(0)
    assert [names[i] for i in engine._order] == ["timeline", "a", "b"]  # virtual time: as declared
    engine.clock = PacedClock(plan.system.pacing, {h.name: h.member.period_ns for h in engine.hosts})
    engine.start(0)
    assert [names[i] for i in engine._order] == ["timeline", "b", "a"]  # 1 ms deadlines first, then 2 ms


def test_hil_run_exits_4_when_real_time_is_lost_and_takes_the_flags(write_scenario, tmp_path):
    from tests.conftest import hil_cli

    path = write_scenario(BURN)
    proc = hil_cli("run", path, "--out", tmp_path / "o", "--max-late-steps", "0", "--gc", "slack", "-q")
    assert proc.returncode == 4, proc.stderr
    assert "REALTIME_LOST: real time lost: node " in proc.stderr and "node 'hot'" in proc.stderr
    assert "the checks are not judged" in proc.stderr
    resolved = (tmp_path / "o/scenario.yaml").read_text()
    assert "max_late_steps: 0" in resolved and "gc: slack" in resolved
    assert "gc: asked frozen after setup" in proc.stderr  # asked vs got, on the console
