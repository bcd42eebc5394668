"""What the live view (``hil run --live``) costs a virtual-time run: the default scenario run in this
process without it, with it and no client, and with one client (another process) subscribed to every
channel and reading everything, interleaved so that the machine's load drifts alike over the three.

    python bench/bench_live.py [--repeats 7] [--scenario scenarios/motor_speed_pid.yaml] [--clock realtime]

Wall time of ``hil.runner.run`` (the reports excluded: ``reports=False``) and the CPU time of this process
(every thread: the server's own included; the client's process excluded, which on a 2-core machine
competes for the CPUs and so shows in the wall time); ratios against the run without the live view.
Targets (issue 23): no client within 3 %; one client within 1.5x.
"""

from __future__ import annotations

import argparse
import json
import resource
import socket
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import ROOT, console, load_line, machine, markdown, median, show, spread, table  # noqa: E402

from hil.runner.run import run  # noqa: E402
from hil.scenario import load  # noqa: E402

#: The client: the test suite's protocol client, subscribing to everything and reading every frame until the
#: server closes.
CLIENT = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[2])
    from tests.foxglove_client import FoxgloveClient
    import time
    for _ in range(200):  # until the server listens
        try:
            c = FoxgloveClient(sys.argv[1]); break
        except OSError:
            time.sleep(0.05)
    c.handshake(until_channels=5); c.subscribe_all()
    n = 0
    try:  # frames counted, not decoded: the client's CPU is not the server's cost
        while True:
            c.ws.recv(timeout=30); n += 1
    except Exception:
        pass
    print(n, flush=True)
""")


def _cpu() -> float:
    """CPU seconds of this process, every thread (the SDK's server threads too)."""
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime


def one(loaded, waiting, mode: str, tmp: str) -> tuple[object, float, int]:
    """(the run's result, CPU s of this process, messages the client got) of one run in ``mode``: off, idle (no
    client), client. With a client the run waits (``live.wait``) for it to subscribe; the wall time counts
    from the run's start, the CPU time includes the wait (idle: nothing)."""
    c0 = _cpu()
    if mode == "off":
        return run(loaded, out_dir=tmp, reports=False), _cpu() - c0, 0
    if mode == "idle":
        return run(loaded, out_dir=tmp, reports=False, live="127.0.0.1:0"), _cpu() - c0, 0
    with socket.socket() as s:  # a free port for the client to find (the server takes it a moment later)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    client = subprocess.Popen([sys.executable, "-c", CLIENT, f"ws://127.0.0.1:{port}", str(ROOT)],
                              stdout=subprocess.PIPE, text=True)
    c0 = _cpu()
    res = run(waiting, out_dir=tmp, reports=False, live=f"127.0.0.1:{port}")
    cpu = _cpu() - c0
    got = int(client.communicate(timeout=60)[0].strip() or 0)
    return res, cpu, got


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "motor_speed_pid.yaml"))
    ap.add_argument("--clock", choices=["virtual", "realtime"], default="virtual",
                    help="realtime: the same, paced (1 kHz nodes), with each run's worst jitter p99")
    args = ap.parse_args()
    loaded = load(args.scenario, overrides=[f"clock={args.clock}"])
    waiting = load(args.scenario, overrides=[f"clock={args.clock}", "live.wait=60"])
    modes = ("off", "idle", "client")
    walls: dict[str, list[float]] = {m: [] for m in modes}
    cpus: dict[str, list[float]] = {m: [] for m in modes}
    p99: dict[str, list[float]] = {m: [] for m in modes}
    got: list[int] = []
    with tempfile.TemporaryDirectory() as tmp:
        one(loaded, waiting, "off", tmp + "/warm")  # imports, FMU build, caches
        for i in range(args.repeats):
            for m in modes:
                res, c, n = one(loaded, waiting, m, f"{tmp}/{m}{i}")
                walls[m].append(res.wall_s)
                cpus[m].append(c)
                if res.stats:  # real time: the worst node's lateness
                    p99[m].append(max(v["jitter_p99_us"] for v in res.stats.values()))
                if m == "client":
                    got.append(n)
    base, cbase = median(walls["off"]), median(cpus["off"])
    rows = [(m, spread(walls[m], "{:.3f}"), f"{median(walls[m]) / base:.3f}x", spread(cpus[m], "{:.3f}"),
             f"{median(cpus[m]) / cbase:.3f}x", spread(p99[m], "{:.0f}") if p99[m] else "-") for m in modes]
    t = table(f"live view cost, {Path(args.scenario).name} ({args.clock}), {args.repeats} repeats (median [min-max])",
              ["mode", "wall s", "vs off", "run's CPU s", "vs off", "jitter p99 µs (worst node)"], rows,
              caption=f"{machine()}; {load_line()}; client received {median(got):.0f} messages (median)")
    show(t)
    print(markdown(t))
    print(json.dumps({"wall": walls, "cpu": cpus, "jitter_p99_us": p99}))


if __name__ == "__main__":
    main()
