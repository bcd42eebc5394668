"""What an FMI-LS-BUS Network FMU on a CAN device costs against a Python node sending the same frames.

    python bench/bench_fmu_lsbus.py [--steps 5000] [--repeats 5] [--instructions]

On hil's emulated bus with a bitrate (the medium: arbitration, wire time), in the engine (``hil.testing.
Harness``, virtual time, no recording), for 1 ms steps:

(a) a Python node that sends one 8-byte frame a step (``port.send``) and reads what the bus delivers;
(b) ``can_ecu_fmi3`` as an ``fmu`` node with ``bus: {CanChannel: can0}``, its heartbeat every 1 ms: a
    ``doStep`` a step, the event it asks for (``Tx_Clock``, ``Tx_Data`` read and parsed, the frame sent)
    and, from the second frame on, the Confirm operation of the previous one (an ``Rx_Clock`` event);
(c) the same FMU without a bus (heartbeat off): the plain co-simulation step, for scale.

Like with like: (a) and (b) put the same frames (id 0x300, 8 bytes, the step's count in the first two) on the
same device at the same rate, each declaring it the same way; only (b) pays what FMI-LS-BUS asks of the bus
simulation besides (the Confirm of each frame, the FMU's calls).

Figures: median wall time per step over ``--repeats`` runs (min in brackets), and (b)/(a), the issue's
target being at most 2x. ``--instructions``: instead, the machine instructions a step of each under
Valgrind's callgrind (collected only in the measured steps; they do not depend on the machine's load, which
the wall times on this shared machine do).
"""

from __future__ import annotations

import argparse
import functools
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

import can


def _python_node():
    from hil.node import Node

    class Sender(Node):
        def setup(self):
            self.port = self.device("can0", "can")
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


def _per_step(make, steps: int, counted: bool = False) -> tuple[float, float]:
    """(wall s, CPU s of this thread) a step."""
    from hil.testing import Harness

    with Harness(make(), devices={"can0": {"can": "emulated", "bitrate": 500000}}, keep=False) as h:
        h.run(until="2ms")  # start-up out of the figure
        t0, c0 = time.perf_counter(), time.thread_time()
        if counted:  # (callgrind collects inside functools.reduce only)
            functools.reduce(lambda _a, _b: h.run(until=f"{steps + 2}ms"), [0, 1])
        else:
            h.run(until=f"{steps + 2}ms")
        return (time.perf_counter() - t0) / steps, (time.thread_time() - c0) / steps


ROWS = {"(a) Python node, a frame a step": _python_node,
        "(b) LS-BUS FMU node, a frame a step": lambda: _fmu_node(True),
        "(c) the FMU node without a bus": lambda: _fmu_node(False)}


def _instructions(which: str, steps: int) -> float:
    """Run row ``which`` under callgrind: the instructions a step."""
    launcher = sys.orig_argv[1:len(sys.orig_argv) - len(sys.argv)]  # (a script this one was run through)
    with tempfile.TemporaryDirectory(prefix="bench_lsbus_cg_") as d:
        cmd = ["valgrind", "--tool=callgrind", "--collect-atstart=no", "--toggle-collect=functools_reduce",
               f"--callgrind-out-file={d}/callgrind.out", sys.executable, *launcher, __file__, "--counted", which,
               "--steps", str(steps)]
        p = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "PYTHONHASHSEED": "0"})
    collected = re.search(r"Collected : (\d+)", p.stderr)
    if p.returncode != 0 or not collected:
        raise RuntimeError(f"callgrind run of {which!r} failed: {p.stdout[-1000:]} {p.stderr[-1000:]}")
    return int(collected.group(1)) / steps


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--instructions", action="store_true", help="count instructions under callgrind instead")
    ap.add_argument("--counted", help=argparse.SUPPRESS)  # (one row, under callgrind)
    a = ap.parse_args()
    if a.counted:
        _per_step(ROWS[a.counted], a.steps, counted=True)
        return
    if a.instructions:
        counts = {name: _instructions(name, a.steps) for name in ROWS}
        print(f"{'what':40} {'k instructions/step':>20}")
        for name, n in counts.items():
            print(f"{name:40} {n / 1e3:20.1f}")
        names = list(ROWS)
        print(f"(b)/(a) = {counts[names[1]] / counts[names[0]]:.2f} (target <= 2; callgrind, {a.steps} steps)")
        return
    runs: dict[str, list[tuple[float, float]]] = {name: [] for name in ROWS}
    for _ in range(a.repeats):  # the rows interleaved, so that the shared machine's load falls on each alike
        for name, make in ROWS.items():
            runs[name].append(_per_step(make, a.steps))
    print(f"{'what':40} {'wall us/step':>13} {'min':>7} {'CPU us/step':>12} {'min':>7}")
    med = {}
    for name, xs in runs.items():
        wall, cpu = [x[0] * 1e6 for x in xs], [x[1] * 1e6 for x in xs]
        med[name] = statistics.median(wall), statistics.median(cpu)
        print(f"{name:40} {med[name][0]:13.1f} {min(wall):7.1f} {med[name][1]:12.1f} {min(cpu):7.1f}")
    (wa, ca), (wb, cb) = med["(a) Python node, a frame a step"], med["(b) LS-BUS FMU node, a frame a step"]
    print(f"(b)/(a) = {wb / wa:.2f} wall, {cb / ca:.2f} CPU (target <= 2; medians of {a.repeats})")
    print(f"({os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f})")


if __name__ == "__main__":
    main()
