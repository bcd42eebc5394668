"""Per-frame cost of the CAN path: ``python -m hil.drivers.can.bench [frames]``; prints a table (microseconds).

* ``chain``: cantools encode (range check + ``strict=False``) + ``can.Message`` + ``CanPort.send`` +
  ``CanPort.sync`` + ``CanPort.receive`` + cantools decode, one frame at a time.
* ``chain strict=True``: the same with cantools' own strict encode.
* ``bridge tx+rx step``: a ``can.bridge`` sending EncoderFeedback (3 signals from its inputs) and another
  receiving it and publishing the 3 signals (sink: no-op), each frame a virtual-time step of both.
"""

from __future__ import annotations

import sys
import time

import can

from hil.bus.header import Header
from hil.bus import codec
from hil.bus.schemas import Scalar
from hil.drivers.can.bridge import CanBridge
from hil.drivers.can.dbc import MOTOR_DBC, load
from hil.drivers.can.port import CanPort
from hil.drivers.can.testing import context, virtual_device


def _best(f, n: int, repeat: int = 5) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        f(n)
        best = min(best, (time.perf_counter() - t0) / n * 1e6)
    return best


def chain(dev: dict, n: int, strict: bool) -> float:
    m = load(MOTOR_DBC).get_message_by_name("EncoderFeedback")
    a, b = CanPort("can0", dev), CanPort("can0", dev)
    sigs = [(s.name, s.minimum, s.maximum) for s in m.signals]
    decode, encode = m.decode, m.encode

    def run(k: int) -> None:
        for i in range(k):
            values = {"Count": i & 0x3FFF, "Fault": 0, "Counter": i & 0xF}
            if strict:
                data = encode(values, strict=True)
            else:
                for name, lo, hi in sigs:
                    v = values[name]
                    if (lo is not None and v < lo) or (hi is not None and v > hi):
                        raise ValueError
                data = encode(values, strict=False)
            a.send(can.Message(arbitration_id=0x181, is_extended_id=False, data=data, check=False), i)
            b.sync(a.sent, 1.0, i + 1)
            for f in b.receive():
                decode(f.data, decode_choices=False)

    try:
        return _best(run, n)
    finally:
        a.close()
        b.close()


def bridge_steps(n: int) -> float:
    dev = {"can0": virtual_device()}
    tx = CanBridge("tx", CanBridge.Params(device="can0", dbc=MOTOR_DBC, node="MotorECU"), context("tx", dev))
    rx = CanBridge("rx", CanBridge.Params(device="can0", dbc=MOTOR_DBC, rx=["EncoderFeedback"], stats_period=0),
                   context("rx", dev))
    for node in (tx, rx):
        node.setup()
        for port in node.outputs.values():
            port._sink = lambda port, header, payload: None
        node.start(0)
    payload = codec.encode(Scalar(value=1.0))
    for i, port in enumerate(tx.inputs.values()):
        port._deliver(0, i, Header(0, 1, "src"), payload)
        port._advance(0)
    t = [0]

    def run(k: int) -> None:
        for _ in range(k):
            t[0] += 1_000_000
            now = t[0]
            rx.port.sync(tx.port.sent, 1.0, now)
            tx.now_ns = rx.now_ns = now
            tx.step(now)
            rx.step(now)

    try:
        return _best(run, n)
    finally:
        tx.stop()
        rx.stop()


def main(argv: list[str]) -> None:
    n = int(argv[0]) if argv else 20000
    udp = {"kind": "can", "interface": "udp_multicast", "channel": "239.77.9.9", "bitrate": None, "fd": False,
           "emulated": True, "options": {"port": 47399}}
    rows = [
        ("chain, virtual", chain(virtual_device(), n, strict=False)),
        ("chain strict=True, virtual", chain(virtual_device(), n, strict=True)),
        ("chain, udp_multicast loopback (1 process)", chain(udp, max(n // 4, 1000), strict=False)),
        ("bridge tx+rx step (3 signals), virtual", bridge_steps(n)),
    ]
    print(f"{'per frame':46s} {'us':>8s}")
    for name, us in rows:
        print(f"{name:46s} {us:8.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
