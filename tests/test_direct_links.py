"""Direct links between node processes (``hil.engine.direct``, ``HIL_NODE_LINKS=direct``): which processes
link, when a run may use them, and a run over them records the same bytes as one process."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from hil.engine import direct, sockets
from hil.scenario.loader import load
from hil.scenario.plan import make_plan
from tests.conftest import ROOT

SLICE = ROOT / "scenarios" / "motor_speed_pid.yaml"
GROUPS = ["rig.nodes.motor.process=plant", "rig.nodes.bridge.process=plant", "rig.nodes.speed.process=control",
          "rig.nodes.pid.process=control"]


def _system(overrides=()):
    return make_plan(load(SLICE, overrides=list(overrides)), run_id="t-direct").system


def test_linked_processes_are_the_pairs_that_exchange_frames():
    one = _system()  # one node a process: the wires bridge -> speed -> pid -> bridge, the bus motor <-> bridge
    assert direct.linked(one, "bridge") == {"motor", "speed", "pid"}
    assert direct.linked(one, "motor") == {"bridge"}  # (its only peer is the bus)
    assert direct.linked(one, "pid") == {"speed", "bridge"}  # (the timeline's process is not one)
    for p in ("motor", "bridge", "speed", "pid"):
        for q in direct.linked(one, p):
            assert p in direct.linked(one, q)
    groups = _system(GROUPS)
    assert direct.linked(groups, "plant") == {"control"} and direct.linked(groups, "control") == {"plant"}
    links = {"control": "tcp/127.0.0.1:1", "plant": "tcp/127.0.0.1:2"}
    assert direct.connects(groups, "plant", links) == ["tcp/127.0.0.1:1"]  # the later name connects
    assert direct.connects(groups, "control", links) == []


def test_direct_links_only_when_asked_for_and_everything_is_local(monkeypatch):
    monkeypatch.delenv(direct.LINKS_ENV, raising=False)
    assert not direct.usable("tcp/127.0.0.1:7447", [], {}, set())  # the default: sockets (or the router)
    assert sockets.usable("tcp/127.0.0.1:7447", [], {}, set()) == (direct.DEFAULT_LINKS == "unix")
    monkeypatch.setenv(direct.LINKS_ENV, "direct")
    assert direct.usable("tcp/127.0.0.1:7447", [], {}, set())
    assert not direct.usable("tcp/10.0.0.2:7447", [], {}, set())  # a node on another host must reach it
    assert not direct.usable("tls/127.0.0.1:7447", [], {}, set())
    assert not direct.usable("tcp/127.0.0.1:7447", ["tcp/127.0.0.1:9000"], {}, set())  # a rig's own router
    assert not direct.usable("tcp/127.0.0.1:7447", [], {"transport/auth/usrpwd/user": "u"}, set())
    assert not direct.usable("tcp/127.0.0.1:7447", [], {}, {"pid"})  # a node run by hand


@pytest.mark.parametrize("links", ["direct", "router"])
@pytest.mark.parametrize("groups", [False, True], ids=["one node a process", "two process groups"])
def test_a_run_over_direct_links_records_the_bytes_of_one_process(tmp_path, groups, links):
    """Over direct links, and through the runner's router (``router``, which sockets replaced as the default,
    and what a rig across hosts always uses)."""
    def run(out, *extra, env=None):
        args = [a for o in (GROUPS if groups and "procs" in extra else []) for a in ("--set", o)]
        return subprocess.run([sys.executable, "-m", "hil.cli", "run", str(SLICE), "--set", "duration=300ms",
                               "--set", "checks=[]", "--out", str(out), "-q", *extra, *args], cwd=ROOT,
                              env=dict(os.environ, **(env or {})), capture_output=True, text=True, timeout=240)

    linked = run(tmp_path / "direct", "--layout", "procs", env={direct.LINKS_ENV: links})
    assert linked.returncode == 0, linked.stderr
    one = run(tmp_path / "inproc")
    assert one.returncode == 0, one.stderr
    plan = json.loads((tmp_path / "direct" / "plan.json").read_text())
    linked_processes = {"plant", "control"} if groups else {"motor", "bridge", "speed", "pid"}
    assert set(plan.get("links") or ()) == (linked_processes if links == "direct" else set())
    assert (tmp_path / "direct" / "recording.mcap").read_bytes() == (tmp_path / "inproc" / "recording.mcap").read_bytes()
