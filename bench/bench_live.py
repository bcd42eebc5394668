"""What the live view (``hil run --live``) costs a virtual-time run: the default scenario run in this
process without it, with it and no client, and with one client (another process) subscribed to every
channel and reading everything, interleaved so that the machine's load drifts alike over the three.

    python bench/bench_live.py [--repeats 7] [--scenario scenarios/motor_speed_pid.yaml]

Wall time of ``hil.runner.run`` (the reports excluded: ``reports=False``); the ratio is against the run
without the live view. Targets (issue 23): no client within 3 %; one client within 1.5x.
"""

from __future__ import annotations

import argparse
import json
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

#: The client: the test suite's protocol client, subscribing to everything and reading until the server closes.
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
    print(len(c.receive(timeout=30)), flush=True)
""")


def one(loaded, waiting, mode: str, tmp: str) -> tuple[float, int]:
    """(wall s, messages the client got) of one run in ``mode``: off, idle (no client), client. With a
    client the run waits (``live.wait``) for it to subscribe; the wall time counts from the run's start."""
    if mode == "off":
        return run(loaded, out_dir=tmp, reports=False).wall_s, 0
    if mode == "idle":
        return run(loaded, out_dir=tmp, reports=False, live="127.0.0.1:0").wall_s, 0
    with socket.socket() as s:  # a free port for the client to find (the server takes it a moment later)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    client = subprocess.Popen([sys.executable, "-c", CLIENT, f"ws://127.0.0.1:{port}", str(ROOT)],
                              stdout=subprocess.PIPE, text=True)
    res = run(waiting, out_dir=tmp, reports=False, live=f"127.0.0.1:{port}")
    got = int(client.communicate(timeout=60)[0].strip() or 0)
    return res.wall_s, got


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "motor_speed_pid.yaml"))
    args = ap.parse_args()
    loaded = load(args.scenario)
    waiting = load(args.scenario, overrides=["live.wait=60"])
    modes = ("off", "idle", "client")
    walls: dict[str, list[float]] = {m: [] for m in modes}
    got: list[int] = []
    with tempfile.TemporaryDirectory() as tmp:
        one(loaded, waiting, "off", tmp + "/warm")  # imports, FMU build, caches
        for i in range(args.repeats):
            for m in modes:
                w, n = one(loaded, waiting, m, f"{tmp}/{m}{i}")
                walls[m].append(w)
                if m == "client":
                    got.append(n)
    base = median(walls["off"])
    rows = [(m, spread(walls[m], "{:.3f}"), f"{median(walls[m]) / base:.3f}x") for m in modes]
    t = table(f"live view cost, {Path(args.scenario).name}, {args.repeats} repeats (median [min-max] wall s)",
              ["mode", "wall s", "vs off"], rows,
              caption=f"{machine()}; {load_line()}; client received {median(got):.0f} messages (median)")
    show(t)
    print(markdown(t))
    print(json.dumps({m: walls[m] for m in modes}))


if __name__ == "__main__":
    main()
