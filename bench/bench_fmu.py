"""FMU stepping cost: raw fmpy loop vs ``FmuModel`` vs the ``fmu`` node in the runner vs libcosimpy.

    python bench/bench_fmu.py [--steps 20000] [--repeats 7] [--pin]

For the small ``dc_motor`` FMU (1 input, 4 outputs) and ``x3d`` (4 inputs, 27 Real outputs), one
communication step of 1 ms, per step:

(a) raw fmpy: ``FMU2Slave.setReal`` + ``doStep`` + ``getReal`` (fmpy's own wrappers), the reference;
(b) ``FmuModel``: ``Block.set`` + ``do_step`` + ``Block.get`` (cached value references and buffers);
(c) the ``fmu`` node in the virtual-time inproc runner, a scenario of the FMU node and a timeline signal
    into one input: ``node.step`` is the time inside ``FmuNode.step`` (do_step + reading the outputs +
    publishing one Scalar per output, i.e. encoding and recording); ``run`` is the marginal wall time
    of the whole run per step (timeline node, scheduler, bus, MCAP recording), from two durations so
    that start-up cancels;
(d) libcosimpy: ``CosimManipulator.slave_real_values`` (override) + ``CosimExecution.step`` +
    ``CosimObserver.last_real_values``.

Each figure is the median of ``--repeats`` runs (min in brackets); ratios are to (a) measured in the same
process. ``--pin`` pins the process (and libcosim's worker threads) to CPU 0.
"""

from __future__ import annotations

import argparse
import datetime
import io
import os
import platform
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from hil.drivers.plant.build import fmu_path  # noqa: E402
from hil.drivers.plant.model import FmuModel  # noqa: E402
from hil.drivers.fmu.node import FmuNode  # noqa: E402

H = 1e-3

CASES = {
    "dc_motor": {"inputs": ["V"], "value": 12.0},
    "x3d": {"inputs": ["thrust_cmd", "p_cmd", "q_cmd", "r_cmd"], "value": 5.29578, "start": {"z0": 10.0}},
}


def _real_outputs(md) -> list[str]:
    return [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]


def _inputs(case, k):
    # A value that changes every step, so nobody can skip the set.
    return [case["value"] + 1e-6 * (k & 7)] + [0.0] * (len(case["inputs"]) - 1)


def bench_raw(name, case, n):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    path = str(fmu_path(name))
    md = read_model_description(path)
    unz = extract(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unz, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="raw")
    fmu.instantiate()
    for k, v in case.get("start", {}).items():
        fmu.setReal([vr[k]], [v])
    fmu.setupExperiment(startTime=0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    vin = [vr[x] for x in case["inputs"]]
    vout = [vr[x] for x in _real_outputs(md)]
    us = [_inputs(case, k) for k in range(8)]
    t0 = time.perf_counter()
    for k in range(n):
        fmu.setReal(vin, us[k & 7])
        fmu.doStep(k * H, H)
        fmu.getReal(vout)
    dt = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    return dt / n


def bench_model(name, case, n):
    m = FmuModel(fmu_path(name), start_values=case.get("start", {}))
    m.initialize(0.0)
    bi = m.block(case["inputs"])
    bo = m.block(_real_outputs(m.md))
    us = [_inputs(case, k) for k in range(8)]
    t0 = time.perf_counter()
    for k in range(n):
        bi.set(us[k & 7])
        m.do_step(k * H, H)
        bo.get()
    dt = time.perf_counter() - t0
    m.close()
    return dt / n


class TimedFmuNode(FmuNode):
    """The fmu node with a stopwatch around ``step`` (for this benchmark only)."""

    spent = 0.0
    count = 0

    def step(self, t_ns):
        t0 = time.perf_counter()
        super().step(t_ns)
        cls = type(self)
        cls.spent += time.perf_counter() - t0
        cls.count += 1


def _scenario_doc(name, case, steps):
    from fmpy import read_model_description

    outs = _real_outputs(read_model_description(str(fmu_path(name))))
    first = case["inputs"][0]
    return {
        "name": f"bench_fmu_{name}", "duration": f"{steps}ms",
        "rig": {"nodes": [{"name": "plant", "type": "bench.bench_fmu:TimedFmuNode", "period": "1ms",
                           "params": {"fmu": name, "parameters": case.get("start", {}), "inputs": case["inputs"],
                                      "outputs": outs}}]},
        "signals": {"u": {"initial": case["value"]}},
        "wiring": [f"timeline/u -> plant/{first}"],
        "timeline": [{"at": "1ms", "ramp": {"u": case["value"] * 1.01}, "over": f"{steps - 2}ms"}],
        "outputs": {"junit": False, "report": False},
    }


def bench_node(name, case, n, tmp):
    from hil.runner import run
    from hil.scenario.loader import validate

    import importlib

    # The scenario names the node type by import path, so its class lives in module bench.bench_fmu.
    timed = importlib.import_module("bench.bench_fmu").TimedFmuNode
    walls = {}
    node_cost = None
    for steps in (n // 4, n):
        timed.spent, timed.count = 0.0, 0
        loaded = validate(_scenario_doc(name, case, steps))
        res = run(loaded, layout="inproc", out_dir=os.path.join(tmp, f"{name}-{steps}"), console=Console(file=io.StringIO()))
        if res.exit_code != 0:
            raise SystemExit(f"benchmark scenario failed: {res.error}")
        walls[steps] = res.wall_s
        node_cost = timed.spent / timed.count
    run_cost = (walls[n] - walls[n // 4]) / (n - n // 4)
    return node_cost, run_cost


def bench_cosim(name, case, n):
    from fmpy import read_model_description
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    path = str(fmu_path(name))
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ex = CosimExecution.from_step_size(step_size=int(H * 1e9))
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=path, instance_name="plant"))
    for k, v in case.get("start", {}).items():
        ex.real_initial_value(idx, vr[k], v)
    manip = CosimManipulator.create_override()
    ex.add_manipulator(manip)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    vin = [vr[x] for x in case["inputs"]]
    vout = [vr[x] for x in _real_outputs(md)]
    us = [_inputs(case, k) for k in range(8)]
    manip.slave_real_values(idx, vin, us[0])
    ex.step()  # the first step initializes the slave
    t0 = time.perf_counter()
    for k in range(n):
        manip.slave_real_values(idx, vin, us[k & 7])
        ex.step()
        obs.last_real_values(idx, vout)
    dt = time.perf_counter() - t0
    return dt / n


def _fmt(samples):
    return statistics.median(samples), min(samples)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--node-repeats", type=int, default=3)
    ap.add_argument("--pin", action="store_true", help="pin to CPU 0")
    ap.add_argument("--only", choices=list(CASES), action="append")
    args = ap.parse_args(argv)
    if args.pin:
        os.sched_setaffinity(0, {0})
    import tempfile

    console = Console(highlight=False)
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-fmu-") as tmp:
        for name in args.only or list(CASES):
            case = CASES[name]
            raw = [bench_raw(name, case, args.steps) for _ in range(args.repeats)]
            model = [bench_model(name, case, args.steps) for _ in range(args.repeats)]
            cosim = [bench_cosim(name, case, args.steps) for _ in range(args.repeats)]
            node = [bench_node(name, case, args.steps // 4, tmp) for _ in range(args.node_repeats)]
            rows.append((name, raw, model, [c[0] for c in node], [c[1] for c in node], cosim))

    t = Table(title=f"FMU stepping, per 1 ms step ({args.steps} steps, median of {args.repeats} [min]"
                    f"{', pinned to CPU 0' if args.pin else ', unpinned'})")
    for col in ("FMU", "(a) raw fmpy", "(b) FmuModel", "(c) node.step", "(c) whole run", "(d) libcosimpy"):
        t.add_column(col, justify="right" if col != "FMU" else "left")
    for name, raw, model, node, run_, cosim in rows:
        ref = statistics.median(raw)
        cells = []
        for s in (raw, model, node, run_, cosim):
            med, lo = _fmt(s)
            cells.append(f"{med * 1e6:.2f} µs [{lo * 1e6:.2f}]  {med / ref:.2f}x")
        t.add_row(name, *cells)
    console.print(t)
    console.print(f"{platform.node()}: {os.cpu_count()} cores, Python {platform.python_version()}, "
                  f"{datetime.date.today().isoformat()}; (c) whole run = marginal wall time per step of "
                  f"the inproc run (FMU node + timeline + recording)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
