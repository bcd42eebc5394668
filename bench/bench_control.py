"""Per-step cost of the X3D controller nodes (lqr, x3d.pid, x3d.fuzzy, x3d.mrac) at their 100 Hz rate.

Each node runs on the public harness with its inputs fed once (a vehicle 0.3 m off in x and y and 0.2 m
low, tilted); the figure is the node's own ``step`` (what the engine spends in it each tick), timed over
many calls, median and spread of 5 repeats. Also: the LQR's 4x9 gain product in plain Python against
numpy, and one Mamdani evaluation of scikit-fuzzy's ControlSystemSimulation against ours (when
scikit-fuzzy is installed: it is not a dependency), which is why the fuzzy node has its own engine.
Target (issue 11): <= 100 µs per step.

    python bench/bench_control.py
"""

from __future__ import annotations

import math
import time

import numpy as np
from _common import console, machine, spread
from rich.table import Table

from hil.systems.x3d.cascade import X3DPID
from hil.systems.x3d.fuzzy import PD_RULES, Mamdani, X3DFuzzy
from hil.systems.x3d.lqr import LQR, design
from hil.systems.x3d.mrac import X3DMRAC
from hil.testing import Harness

STATE = {"x": 0.3, "y": -0.3, "z": -0.8, "roll": 0.05, "pitch": -0.04, "yaw": math.pi / 2 + 0.02,
         "vx": 0.1, "vy": -0.1, "vz": 0.05}
REFS = {"x": 1.0, "y": 0.0, "z": -1.0, "yaw": math.pi / 2}
STEPS = 5000
REPEATS = 5


def per_call_us(fn, n: int) -> list[float]:
    out = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        fn(n)
        out.append((time.perf_counter() - t0) / n * 1e6)
    return out


def node_step(cls) -> list[float]:
    node = cls("ctl")
    h = Harness(node, periods={"ctl": "10ms"}, keep=False)
    for k, v in STATE.items():
        h.feed(k, v)
    for k, v in REFS.items():
        h.feed(f"{k}_ref", v)
    h.run(until="30ms")
    t = [h.now_ns]

    def loop(n):
        for _ in range(n):
            t[0] += 10_000_000
            node.now_ns = t[0]
            node.step(t[0])

    try:
        return per_call_us(loop, STEPS)
    finally:
        h.close()


def skfuzzy_row(table: Table) -> None:
    try:
        import skfuzzy as fuzz
        from skfuzzy import control as ctrl
    except ImportError:
        table.add_row("Mamdani, 1 controller (scikit-fuzzy)", "not installed")
        return
    u = np.linspace(-1, 1, 201)
    e, de, out = ctrl.Antecedent(u, "e"), ctrl.Antecedent(u, "de"), ctrl.Consequent(u, "u")
    for var in (e, de, out):
        var["N"] = fuzz.trimf(u, [-1, -1, 0])
        var["Z"] = fuzz.trimf(u, [-1, 0, 1])
        var["P"] = fuzz.trimf(u, [0, 1, 1])
    terms = "NZP"
    rules = [ctrl.Rule(e[terms[i]] & de[terms[j]], out[terms[int(PD_RULES[i, j])]]) for i in range(3) for j in range(3)]
    sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))

    def sk(n):
        for _ in range(n):
            sim.input["e"], sim.input["de"] = 0.3, 0.1
            sim.compute()

    sk(1)
    ours = Mamdani([PD_RULES])([0.3], [0.1])[0]
    table.add_row(f"Mamdani, 1 controller (scikit-fuzzy {fuzz.__version__}: u = {sim.output['u']:.4f}, ours {ours:.4f})",
                  spread(per_call_us(sk, 200)))


def main() -> None:
    console.print(f"[bold]X3D controllers, µs per step[/] ({machine()})")
    table = Table("node", "µs per step, median (min-max) of 5", "within 100 µs")
    for name, cls in (("lqr", LQR), ("x3d.pid", X3DPID), ("x3d.fuzzy", X3DFuzzy), ("x3d.mrac", X3DMRAC)):
        us = node_step(cls)
        table.add_row(name, spread(us), "yes" if max(us) <= 100 else "NO")
    console.print(table)

    negK = [[float(-k) for k in row] for row in design(LQR.Params())[0]]
    nK = np.array(negK)
    err = (0.3, -0.3, 0.2, 0.05, -0.04, 0.02, 0.1, -0.1, 0.05)
    other = Table("operation", "µs per call, median (min-max) of 5")
    other.add_row("LQR u = -K e, plain Python", spread(per_call_us(
        lambda n: [tuple(sum(k * x for k, x in zip(row, err)) for row in negK) for _ in range(n)], 20000), "{:.2f}"))
    other.add_row("LQR u = -K e, numpy (array, matmul, tolist; the node's)", spread(per_call_us(
        lambda n: [tuple((nK @ np.array(err)).tolist()) for _ in range(n)], 20000), "{:.2f}"))
    ours = Mamdani([PD_RULES] * 3)
    e3, de3 = [0.3, -0.2, 0.1], [0.1, 0.2, -0.3]
    other.add_row("Mamdani, 3 controllers (ours, exact centroid)", spread(per_call_us(lambda n: [ours(e3, de3) for _ in range(n)], 5000)))
    skfuzzy_row(other)
    console.print(other)


if __name__ == "__main__":
    main()
