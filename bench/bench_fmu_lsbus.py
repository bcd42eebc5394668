"""What an FMI-LS-BUS Network FMU on a CAN device costs against a Python node sending the same frames.

    python bench/bench_fmu_lsbus.py [--steps 5000] [--repeats 5]

On hil's emulated bus with a bitrate (the medium: arbitration, wire time), in the engine (``hil.testing.
Harness``, virtual time, no recording), for 1 ms steps:

(a) a Python node that sends one 8-byte frame a step (``port.send``) and reads what the bus delivers;
(b) ``can_ecu_fmi3`` as an ``fmu`` node with ``bus: {CanChannel: can0}``, its heartbeat every 1 ms: a
    ``doStep`` a step, the event it asks for (``Tx_Clock``, ``Tx_Data`` read and parsed, the frame sent)
    and, from the second frame on, the Confirm operation of the previous one (an ``Rx_Clock`` event);
(c) the same FMU without a bus (heartbeat off): the plain co-simulation step, for scale.

Figures: median wall time per step over ``--repeats`` runs (min in brackets), and (b)/(a), the issue's
target being at most 2x.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import can


def _python_node():
    from hil.node import Node

    class Sender(Node):
        def setup(self):
            self.port = self.device("can0", "can", log=False)
            self.k = 0

        def step(self, t_ns):
            self.port.receive()
            self.k += 1
            self.port.send(can.Message(arbitration_id=0x300, is_extended_id=False,
                                       data=[self.k & 0xFF, (self.k >> 8) & 0xFF, 0, 0, 0, 0, 0, 0]), t_ns)

    return Sender("sender")


def _fmu_node(bus: bool):
    from hil.drivers.fmu.node import FmuNode

    params = {"fmu": "can_ecu_fmi3", "parameters": {"heartbeat_period": 0.001 if bus else 0.0}, "outputs": []}
    if bus:
        params["bus"] = {"CanChannel": "can0"}
    return FmuNode("ecu", FmuNode.Params(**params))


def _per_step(make, steps: int) -> float:
    from hil.testing import Harness

    with Harness(make(), devices={"can0": {"can": "emulated", "bitrate": 500000}}, keep=False) as h:
        h.run(until="2ms")  # start-up out of the figure
        t0 = time.perf_counter()
        h.run(until=f"{steps + 2}ms")
        return (time.perf_counter() - t0) / steps


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    rows = {}
    for name, make in (("(a) Python node, a frame a step", _python_node),
                       ("(b) LS-BUS FMU node, a frame a step", lambda: _fmu_node(True)),
                       ("(c) the FMU node without a bus", lambda: _fmu_node(False))):
        xs = []
        for _ in range(a.repeats):  # interleaved runs would share the machine's noise; these are sequential
            xs.append(_per_step(make, a.steps))
        rows[name] = (statistics.median(xs), min(xs))
    print(f"{'what':40} {'median us/step':>15} {'min':>8}")
    for name, (med, lo) in rows.items():
        print(f"{name:40} {med * 1e6:15.1f} {lo * 1e6:8.1f}")
    (pa, _), (pb, _) = rows["(a) Python node, a frame a step"], rows["(b) LS-BUS FMU node, a frame a step"]
    print(f"(b)/(a) = {pb / pa:.2f} (target <= 2)")
    print(f"({os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f})")


if __name__ == "__main__":
    main()
