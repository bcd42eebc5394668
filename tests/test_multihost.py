"""One rig across hosts, in network namespaces joined by veth pairs (``tests.netns``): a ``hil router`` in one,
the runner and a node process on host a, a node process on host b started by hand (``hil node run``), mutual
TLS, access control and the run's secret on. The recording is the one a run in one process makes, byte for
byte; a host whose link goes down is named as a lost process within the stall timeout."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest

from hil.record import read_samples
from hil.runner import FAULT, PASSED, run
from hil.scenario import load
from tests.netns import Rig, TlsRouter, netns_unavailable

NETNS_MISSING = netns_unavailable()
pytestmark = pytest.mark.skipif(NETNS_MISSING is not None, reason=f"network namespaces unavailable: {NETNS_MISSING}")

# A loop across the hosts: the plant and a sensor on host b (process `far`), a controller on host a (`near`),
# the timeline's step on the runner's host.
SPLIT = """\
name: split
seed: 3
duration: {duration}
stall_timeout: {stall}
rig:
  nodes:
    - {{name: plant, type: "tests.nodes:FirstOrder", period: 10ms, process: far, params: {{tau: 0.2}}}}
    - {{name: sense, type: "tests.nodes:Counter", period: 10ms, process: far}}
    - {{name: ctl, type: "tests.nodes:Counter", period: 5ms, process: near, params: {{gain: 0.5}}}}
signals:
  ref: {{initial: 0}}
timeline:
  - {{at: 0.3s, set: {{ref: 2}}}}
wiring:
  - timeline/ref -> plant/u
  - {{from: plant/y, to: ctl/inp, latency: 10ms}}
  - ctl/out -> sense/inp
"""
FAR = ["plant", "sense"]


def _wait_for(pred, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


class SplitRun:
    """The runner (procs) on host a with `near` beside it, `far` on host b, both through the router."""

    def __init__(self, rig: Rig, router: TlsRouter, scenario: Path, folder: Path):
        self.rig, self.router, self.scenario, self.folder = rig, router, scenario, folder
        self.out = folder / "out"
        self.log = folder / "runner.log"
        self.far_log = folder / "far.log"

    def start(self) -> None:
        sets = [f"bus.connect=[{self.router.listen[0]}]", f"bus.extra={json.dumps(self.router.rig_tls)}",
                *(f"rig.nodes.{n}.external=true" for n in FAR)]
        self.runner = self.rig.start("a", ["run", self.scenario, "--layout", "procs", "--out", self.out, "-q",
                                           *(a for s in sets for a in ("--set", s))], self.log)
        _wait_for(lambda: (self.out / "plan.json").exists() and (self.out / "bus.secret").exists()
                  or self.runner.poll() is not None, 60, "the runner's plan")
        assert self.runner.poll() is None, self.log.read_text()
        # (the plan and the secret reach host b as a file copy would: the namespaces share the file system)
        self.far = self.rig.start("b", ["node", "run", "--plan", self.out / "plan.json", "--secret",
                                        self.out / "bus.secret", *(a for n in FAR for a in ("--name", n)),
                                        "--connect", self.router.listen[1]], self.far_log)

    def error(self) -> str:
        err = self.out / "error.log"
        return err.read_text() if err.exists() else ""


def test_rig_over_three_namespaces_records_what_one_process_records(write_scenario, tmp_path):
    """Router, host a (runner + `near`), host b (`far`): the recording is byte-identical to the same
    scenario run in one process; the runner told how to start the external process."""
    path = write_scenario(SPLIT.format(duration="3s", stall=10))
    reference = run(load(path), out_dir=str(tmp_path / "inproc"))
    assert reference.exit_code == PASSED, reference.error
    with Rig() as rig:
        router = TlsRouter(rig, tmp_path)
        router.start()
        split = SplitRun(rig, router, path, tmp_path)
        split.start()
        assert split.runner.wait(90) == PASSED, split.log.read_text() + split.error()
        assert split.far.wait(30) == 0, split.far_log.read_text()
    said = " ".join(split.log.read_text().split())
    assert "waiting for external node(s) plant, sense" in said and "hil node run --plan" in said, said
    assert "--secret" in said and router.listen[0] in said, said
    samples = read_samples(str(split.out / "recording.mcap"))
    assert len(samples["plant/y"]) == 301 and len(samples["ctl/out"]) == 601, {k: len(v) for k, v in samples.items()}
    assert (split.out / "recording.mcap").read_bytes() == (tmp_path / "inproc" / "recording.mcap").read_bytes()


def test_a_hosts_link_cut_is_a_lost_process_within_the_stall_timeout(write_scenario, tmp_path):
    """Host b's veth goes down mid-run (nothing is closed, nothing more is sent): the runner names the lost
    process and its nodes, exits 3 within the stall timeout (Zenoh's default lease alone is as long as
    it), and the recording up to then reads back; host b's process ends too, having lost the runner."""
    stall = 6.0
    path = write_scenario(SPLIT.format(duration="3600s", stall=stall))
    with Rig() as rig:
        # The router's lease as hil's processes announce theirs (half the stall timeout): host b hears of the
        # silent link as soon (docs/multihost.md says so).
        router = TlsRouter(rig, tmp_path, extra={"transport/link/tx/lease": round(stall * 1000 / 2)})
        router.start()
        split = SplitRun(rig, router, path, tmp_path)
        split.start()
        rec = split.out / "recording.mcap"
        _wait_for(lambda: (rec.exists() and rec.stat().st_size > 30_000) or split.runner.poll() is not None, 90,
                  "the run to go through the router")
        assert split.runner.poll() is None, split.log.read_text()
        cut = time.monotonic()
        rig.ip("-n", rig.ns["b"], "link", "set", rig.dev["b"], "down")
        code = split.runner.wait(stall + 10)
        took = time.monotonic() - cut
        error = split.error()
        assert code == FAULT, split.log.read_text() + error
        assert "lost node process 'far' (nodes plant, sense)" in error, error
        assert took < stall + 2, f"took {took:.1f} s to name the lost process (stall timeout {stall:g} s): {error}"
        try:
            far_code = split.far.wait(30)
        except subprocess.TimeoutExpired:
            far_code = None
        assert far_code == FAULT and "lost the runner" in split.far_log.read_text(), split.far_log.read_text()
    samples = read_samples(str(rec))
    assert len(samples["plant/y"]) > 10 and len(samples["ctl/out"]) > 20, {k: len(v) for k, v in samples.items()}
