"""The runner's router on one Zenoh thread (``hil.bus.session.zenoh_runtime``), in a fresh process each: Zenoh
reads ``ZENOH_RUNTIME`` once, when a process first uses it."""

import json
import os
import subprocess
import sys

PROBE = r"""
import json, os, sys, time
import zenoh
from hil.bus.session import ONE_THREAD, BusConfig, free_tcp_endpoint, make_config, zenoh_runtime

endpoint = free_tcp_endpoint()
with zenoh_runtime(ONE_THREAD):
    router = zenoh.open(make_config(BusConfig(mode="router", listen=[endpoint])))
env_after = os.environ.get("ZENOH_RUNTIME")
client = zenoh.open(make_config(BusConfig(mode="client", listen=[], connect=[endpoint])))
sub = router.declare_subscriber("probe/x", zenoh.handlers.FifoChannel(16))
time.sleep(0.3)
client.put("probe/x", b"1")
got = sub.recv().payload.to_bytes()
names = sorted({open(f"/proc/self/task/{t}/comm").read().strip().rsplit("-", 1)[0]
                for t in os.listdir("/proc/self/task")} & {"rx", "tx", "acc", "net", "app"})
print(json.dumps({"got": got.decode(), "env_after": env_after, "zenoh_threads": names}))
client.close()
router.close()
"""


def probe(**env):
    full = {k: v for k, v in os.environ.items() if k != "ZENOH_RUNTIME"} | env
    out = subprocess.run([sys.executable, "-c", PROBE], env=full, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_router_runs_on_one_zenoh_thread_and_child_processes_keep_the_default():
    r = probe()
    assert r["got"] == "1"
    assert r["zenoh_threads"] == ["app"]  # Zenoh's default has rx, tx, acc and net threads besides
    assert r["env_after"] is None  # processes started afterwards (the node processes) get Zenoh's default


def test_a_zenoh_runtime_of_the_users_own_wins():
    r = probe(ZENOH_RUNTIME="(rx: (worker_threads: 1))")
    assert r["got"] == "1"
    assert "rx" in r["zenoh_threads"] and r["env_after"] == "(rx: (worker_threads: 1))"
