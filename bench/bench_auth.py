"""What authenticating a procs run's frames costs: tag, verify and decode of one acknowledgement frame.

    python bench/bench_auth.py [--repeats 5] [--number 100000]

A frame as a node process sends it after a step (``hil.engine.protocol.Frame``: one node, a Scalar output
and a log line). ``tag``: the sender's MAC (keyed BLAKE2b, ``hil.bus.auth``); ``verify``: the receiver's
check; ``hmac-sha256``: the same tag as HMAC-SHA256, for comparison; ``decode``: the typed decode every
frame had before. Medians of ``--repeats`` with [min-max], µs per frame, all in one run (compare ratios).
"""

from __future__ import annotations

import argparse
import hashlib
import hmac
import sys
import timeit
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import console, machine, median, show, spread, table  # noqa: E402

import msgspec  # noqa: E402

from hil.bus.auth import RunSecret  # noqa: E402
from hil.engine import protocol  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--number", type=int, default=100_000)
    args = ap.parse_args()
    secret = RunSecret.new()
    signer = secret.signer()
    ack = protocol.Ack(node="pid", t=123_456_789, samples=[
        ("u", 123_456_789, 42, msgspec.Raw(b'{"value":0.123456789}')),
        ("log", 123_456_789, 2, msgspec.Raw(b'{"level":"info","text":"step"}'))], seqs={"u": 42, "log": 2})
    payload = protocol.encode(protocol.Frame(acks=[ack]))
    key = "hil/run-1234abcd/@ack/pid"
    tag = signer.tag(key, payload)
    hkey = hashlib.sha256(secret.password.encode()).digest()
    cases = {
        "tag (keyed BLAKE2b)": lambda: signer.tag(key, payload),
        "verify": lambda: signer.verify(key, payload, tag),
        "hmac-sha256 (for comparison)": lambda: hmac.digest(hkey, key.encode() + b"\0" + payload, "sha256"),
        "decode (before and after)": lambda: protocol.decode_frame(payload),
    }
    runs: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(args.repeats):
        for name, fn in cases.items():
            runs[name].append(timeit.timeit(fn, number=args.number) / args.number * 1e6)
    console.print(machine())
    show(table(f"one acknowledgement frame ({len(payload)} B), µs per frame", ["operation", "median µs", "[min-max]"],
               [(name, f"{median(xs):.2f}", spread(xs, "{:.2f}")) for name, xs in runs.items()]))


if __name__ == "__main__":
    main()
