"""Every node is declared (its ``setup()`` run) once per run in the process that hosts it: a node process
builds its nodes from the plan's manifests, without declaring the others or re-validating any. Validation
in the runner's process may declare each once more (that is where ``hil validate`` finds a bad wire)."""

from __future__ import annotations

import os
from collections import Counter

import pytest

from hil.node import Node, Params
from hil.runner import PASSED, run
from hil.scenario import load


class SetupCounter(Node):
    """Appends "<name> <pid>" to the file ``log`` each time its setup runs; passes its input on."""

    class Params(Params):
        log: str

    def setup(self):
        with open(self.params.log, "a") as f:
            f.write(f"{self.name} {os.getpid()}\n")
        self.inp = self.input("inp")
        self.out = self.output("out")

    def step(self, t_ns):
        self.out.publish(value=(self.inp.value if self.inp.msg is not None else 0.0) + 1.0)


SCENARIO = """\
name: declare_once
duration: 10ms
rig:
  nodes:
    - {{name: a, type: "tests.test_declare_once:SetupCounter", period: 1ms, params: {{log: "{log}"}}{pa}}}
    - {{name: b, type: "tests.test_declare_once:SetupCounter", period: 1ms, params: {{log: "{log}"}}{pb}}}
    - {{name: c, type: "tests.test_declare_once:SetupCounter", period: 2ms, params: {{log: "{log}"}}{pc}}}
wiring:
  - a/out -> b/inp
  - b/out -> c/inp
outputs:
  record: ["*"]
"""


def _setups(log) -> dict[str, Counter]:
    """Node -> how many times its setup ran in each process (pid -> count)."""
    out: dict[str, Counter] = {}
    for line in log.read_text().splitlines():
        name, pid = line.split()
        out.setdefault(name, Counter())[int(pid)] += 1
    return out


@pytest.mark.parametrize("groups", [(None, None, None), ("g", "g", None)], ids=["one-a-process", "groups"])
def test_each_node_is_declared_once_in_the_process_that_hosts_it(write_scenario, tmp_path, groups):
    log = tmp_path / "setups.txt"
    proc = [f", process: {g}" if g else "" for g in groups]
    path = write_scenario(SCENARIO.format(log=log, pa=proc[0], pb=proc[1], pc=proc[2]))
    res = run(load(path), layout="procs", out_dir=str(tmp_path / "o"))
    assert res.exit_code == PASSED, res.error
    setups = _setups(log)
    assert sorted(setups) == ["a", "b", "c"]
    hosts = {}
    for name, by_pid in setups.items():
        elsewhere = {pid: n for pid, n in by_pid.items() if pid != os.getpid()}
        assert by_pid[os.getpid()] == 1, (name, by_pid)  # validation, in this (the runner's) process
        assert list(elsewhere.values()) == [1], (name, by_pid)  # and once where it runs, nowhere else
        hosts[name] = next(iter(elsewhere))
    assert (hosts["a"] == hosts["b"]) == (groups[0] is not None) and hosts["c"] not in (hosts["a"], hosts["b"])


def test_inproc_declares_each_node_once_besides_validation(write_scenario, tmp_path):
    log = tmp_path / "setups.txt"
    path = write_scenario(SCENARIO.format(log=log, pa="", pb="", pc=""))
    assert run(load(path), out_dir=str(tmp_path / "o")).exit_code == PASSED
    assert {name: dict(c) for name, c in _setups(log).items()} == {n: {os.getpid(): 2} for n in "abc"}
