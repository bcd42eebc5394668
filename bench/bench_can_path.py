"""Per-frame cost of the CAN path: ``python bench/bench_can_path.py [frames]``; prints a table (microseconds).

* ``chain``: cantools encode (range check + ``strict=False``) + ``can.Message`` + ``CanPort.send`` +
  ``CanPort.sync`` + ``CanPort.receive`` + cantools decode, one frame at a time, on an emulated device as
  one process (``hil_virtual``) or several (``hil_udp_multicast`` on loopback) see it.
* ``chain strict=True``: the same with cantools' own strict encode.
* ``chain, 1 Mbit/s medium``: the first row on a bus with a bitrate (:mod:`hil.drivers.can.medium`: wire time, arbitration,
  fault confinement in both ports' replicas).
* ``encode + decode, cantools`` / ``generated``: the slice's two messages (EncoderFeedback strict, MotorCommand
  with ``strict=False``) encoded and decoded once each, by cantools and by the codec generated per message
  (:mod:`hil.drivers.can.codec`), which gives the same bytes and values.
* ``bridge tx+rx step``: a ``can.bridge`` sending EncoderFeedback (3 signals from its inputs) and another
  receiving it and publishing the 3 signals and the stamp, each frame one virtual-time tick of both on the
  framework's engine (``hil.testing.Harness``: the engine's tick and traffic sync included, and the harness
  keeping the 4 published samples).
"""

from __future__ import annotations

import os
import sys
import time

import can

from hil import devices
from hil.devices import RunInfo
from hil.drivers.can.bridge import CanBridge
from hil.drivers.can.dbc import MOTOR_DBC, load
from hil.drivers.can.port import CanPort
from hil.testing import Harness, emulated_devices

CAN0 = {"can0": {"can": "emulated"}}


def _best(f, n: int, repeat: int = 5) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        f(n)
        best = min(best, (time.perf_counter() - t0) / n * 1e6)
    return best


def emulated(layout: str, **config) -> dict:
    """The settings of an emulated can0 as a run with this layout (``inproc``, ``procs``) resolves it."""
    if layout == "inproc":
        return emulated_devices({"can0": {"can": "emulated", **config}})["can0"].settings
    kind = devices.kind("can")
    return kind.resolve("can0", kind.Config(can="emulated", **config), RunInfo(f"can-bench-{os.getpid()}", layout))


def chain(dev: dict, n: int, strict: bool) -> float:
    m = load(MOTOR_DBC).get_message_by_name("EncoderFeedback")
    a, b = CanPort("can0", dev).open(), CanPort("can0", dev).open()
    sigs = [(s.name, s.minimum, s.maximum) for s in m.signals]
    decode, encode = m.decode, m.encode

    clock = [0]  # steps of 1 ms, on across repeats (a bus with a bitrate does not go back in time)

    def run(k: int) -> None:
        for i in range(clock[0], clock[0] + k):
            values = {"Count": i & 0x3FFF, "Fault": 0, "Counter": i & 0xF}
            if strict:
                data = encode(values, strict=True)
            else:
                for name, lo, hi in sigs:
                    v = values[name]
                    if (lo is not None and v < lo) or (hi is not None and v > hi):
                        raise ValueError
                data = encode(values, strict=False)
            a.send(can.Message(arbitration_id=0x181, is_extended_id=False, data=data, check=False), i * 1_000_000)
            b.sync(a.sent, 1.0, (i + 1) * 1_000_000)
            for f in b.receive():
                decode(f.data, decode_choices=False)
        clock[0] += k

    try:
        return _best(run, n)
    finally:
        a.close()
        b.close()


def codecs(n: int, generated: bool) -> float:
    from hil.drivers.can.codec import codec

    db = load(MOTOR_DBC)
    fb, cmd = db.get_message_by_name("EncoderFeedback"), db.get_message_by_name("MotorCommand")
    if generated:
        (fb_encode, fb_decode), (cmd_encode, cmd_decode) = ((c.encode, c.decode) for c in (codec(fb), codec(cmd)))
    else:
        fb_encode, cmd_encode = fb.encode, cmd.encode
        fb_decode, cmd_decode = (lambda d, m=m: m.decode(d, decode_choices=False) for m in (fb, cmd))

    def run(k: int) -> None:
        for i in range(k):
            fb_decode(fb_encode({"Count": i & 0x3FFF, "Fault": 0, "Counter": i & 0xF}, strict=True))
            cmd_decode(cmd_encode({"Voltage": (i % 24000) * 0.001, "Enable": 1.0}, strict=False))

    return _best(run, n)


def bridge_steps(n: int) -> float:
    tx = CanBridge("tx", CanBridge.Params(device="can0", dbc=MOTOR_DBC, node="MotorECU"))
    rx = CanBridge("rx", CanBridge.Params(device="can0", dbc=MOTOR_DBC, rx=["EncoderFeedback"], stats_period=0))
    with Harness([tx, rx], devices=CAN0, periods={"tx": "1ms", "rx": "1ms"}) as h:
        for name in tx.inputs:
            h.feed(f"tx/{name}", 1.0, at=0)  # visible from the step at 1 ms: tx sends from then on
        h.run(until=2_000_000)  # ... and rx receives a frame every tick from 2 ms on

        def run(k: int) -> None:
            h.run(until=h.now_ns + k * 1_000_000)

        best = _best(run, n)
        assert rx.stats["received"] == tx.stats["sent"] - 1 and rx.stats["unknown_id"] == 0
        return best


def main(argv: list[str]) -> None:
    n = int(argv[0]) if argv else 20000
    rows = [
        ("chain, virtual", chain(emulated("inproc"), n, strict=False)),
        ("chain strict=True, virtual", chain(emulated("inproc"), n, strict=True)),
        ("chain, virtual, 1 Mbit/s medium", chain(emulated("inproc", bitrate=1_000_000), n, strict=False)),
        ("chain, udp_multicast loopback (1 process)", chain(emulated("procs"), max(n // 4, 1000), strict=False)),
        ("encode + decode of both messages, cantools", codecs(n, generated=False)),
        ("encode + decode of both messages, generated", codecs(n, generated=True)),
        ("bridge tx+rx step (3 signals), virtual", bridge_steps(n)),
    ]
    print(f"{'per frame':46s} {'us':>8s}")
    for name, us in rows:
        print(f"{name:46s} {us:8.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
