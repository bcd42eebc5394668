"""N-node rings at 1 kHz (4 by default), hil against HELICS, side by side in one run.

    python bench/bench_ring.py [--seconds 10] [--quick] [--repeats 3] [--markdown] [--inproc]
    python bench/bench_ring.py --nodes 4,16,64,256 [--max-procs 64] [--node-steps 32000] ...

``--nodes``: ring sizes, multiples of 4 (``ring``): the 4-node loop below repeated N / 4 times as one ring,
node i reading node i - 1, on both sides; per size the tables below, then a table of µs per node-step as N
grows. Rows at N > 4: hil inproc, hil procs one node a process and HELICS zmq (both only up to
``--max-procs`` nodes), hil procs in 2 groups (the ring's halves), HELICS inproc on one core.
``--node-steps`` shortens the simulated time as N grows (seconds x min(1, node-steps / (1000 N))). A run
that fails (e.g. a node process that does not exit in time on a loaded machine) is reported and left out.

The ring (the same topology as a HELICS ring): plant -> sensor -> controller -> actuator -> plant, one
scalar (a float64) per hop, every node at 1 ms, ``--seconds`` simulated (10 s; ``--quick``: 1 s, one
repeat). The node types are in ``bench/ring_nodes.py``: plant = first-order lag (forward Euler, tau 50 ms)
integrating its input, sensor = noise-free gain (k = 1), controller = PI on a constant setpoint (1.0;
kp 3, ki 20), actuator = saturation (+-1.2, active for the first 60 ms). Rows, all measured in the same
run, repeats interleaved (row 1, 2, ..., 6, row 1, ...):

1. **hil inproc**: the scenario built below as a dict (``hil.scenario.loader.validate`` with a file name
   in ``bench/``, so that ``type: "ring_nodes:Plant"`` is found beside it; nothing is written there) and
   run by ``hil.runner.run.run(..., out_dir=None, reports=False)``: no recording, no outputs.
2. **hil procs**: the same with ``layout="procs"``: one process per node, the runner hosts the timeline
   (5 processes).
3. **hil procs, 2 groups**: ``process: a`` (plant, sensor) and ``process: b`` (controller, actuator): the
   runner and 2 node processes; two of the four hops cross processes.
4. **HELICS inproc**: 4 value federates in 4 threads of this process, on ``inproc`` cores: (a) all four on
   one core (``--federates=4 --autobroker``), (b) each on a core of its own, with an inproc broker. (a) is
   the faster (~2x); the target ratio is taken against it. Cores are named (``helicsFederateInfoSetCoreName``):
   with unnamed cores, a federate now and then joined another's core and the federation hung in
   ``helicsFederateEnterExecutingMode`` (seen in the third repeat of a run).
5. **HELICS zmq**: 4 federates in 4 processes (``multiprocessing``, spawn), each on a ``zmq`` core, and a
   zmq broker in this process (which otherwise only waits), as in ``bench_bus.py``: the broker listens on a
   port that a bound ephemeral socket had a moment before (``--local_port``), the cores are told
   ``--broker_address`` and get their own ports from HELICS.

Brokers and cores log at ``error``: at ``warning`` the brokers (zmq and inproc) report, at the end of every
run, that they drop a federate's last publication (at n - 1 ms) addressed to a federate that has already
disconnected (nobody reads a value of the last step, in hil either), and the shared inproc core reports
"multiple connect calls" as federates join it.

CPU µs / step, for the rows in one process (``--inproc`` runs only those): the process's CPU time, every
thread, over the stepping (hil: ``Engine.run_until``; HELICS: first federate executing to the last one's
last step), per step -- the work itself, which other processes on a shared machine disturb less than
the wall time.

Every HELICS federate has period 1 ms and is uninterruptible; per step it requests the next 1 ms grant
(none before the first step at 0), reads its one input (``helicsInputGetDouble``), computes, and
publishes its one double.

**Sampled-data delays, and why hil and HELICS compute the same floats.** hil's semantics: a sample
published at step t is visible to its consumer strictly after t, i.e. at the consumer's step t + 1 ms;
so the ring needs no latency to break the algebraic loop, and **all four wires have latency 0**; before
the first sample arrives a node reads 0.0. HELICS: federates granted the same time t do not see each
other's values published at t (no iteration is requested); a value published at t is in the subscriber's
input from its next grant, t + 1 ms; before the first publication an input reads its default, set to
0.0. So at step k every node, hil or HELICS, reads what its upstream computed at step k - 1 (0.0 at
k = 0), and all compute with the same functions (``ring_nodes.lag``, ``gain``, ``pi``, ``saturate``), with
the same constants (1 ms = ``1_000_000 / 1e9`` s in both), in float64 end to end (in one process a hil
``Scalar`` reaches its wire as the message object; across processes hil's JSON carries a float as its
shortest round-trip repr). The check: every row must end on the same final plant value
*and* the same sum of the plant's value over all steps, bit for bit. The sum is there because the final
value is a fixed point of the loop that a wrong delay would reach too (after 10 s the error has decayed);
the sum carries the transient, which does depend on every delay. A HELICS federate also counts grants
that are not the requested step (must be 0).

**What is timed** (the stepping, without start-up): hil rows: the *marginal* wall time per step,
``(wall(D2) - wall(D1)) / (steps(D2) - steps(D1))`` with D2 = ``--seconds`` and D1 = D2 / 5, so that imports,
process start-up, node setup and shut-down cancel (``RunResult.wall_s``, ``RunResult.steps``); the wall
time of the engine's stepping loop of the D2 run (``Engine.run_until`` + the procs runner's final wait,
timed by wrapping them in this process) is a cross-check, and its difference to ``wall_s`` is the start-up
+ shut-down. HELICS rows: from the first federate out of ``helicsFederateEnterExecutingMode`` to the last
federate's end of its last step (``time.perf_counter_ns``, CLOCK_MONOTONIC, one clock for all processes);
start-up + shut-down = the whole (broker creation to every federate freed and joined) minus that.
*Speed* = simulated s / wall s of the stepping = 1000 µs / (µs per 1 ms step).

A tick in hil steps 4 nodes plus the timeline node (every scenario has one; here it has no signals). Each
HELICS step of the ring carries 4 values and 4 grants, as each hil tick carries 4 samples.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import shutil
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))

from _common import LoopCpu, LoopTimer, console, load_line, machine, markdown, median, show, spread, table  # noqa: E402

import ring_nodes as rn  # noqa: E402

PERIOD_NS = 1_000_000
PERIOD_S = PERIOD_NS / 1e9  # what a hil node computes from ctx.period_ns: the same double as 1e-3
ROLES = ("plant", "sensor", "controller", "actuator")
PARAMS = {"plant": {"tau": 0.05}, "sensor": {"k": 1.0}, "controller": {"setpoint": 1.0, "kp": 3.0, "ki": 20.0},
          "actuator": {"limit": 1.2}}
CLASSES = {"plant": "Plant", "sensor": "Sensor", "controller": "Controller", "actuator": "Actuator"}
IN = {"plant": "u", "sensor": "x", "controller": "y", "actuator": "u"}  # each role's input and output port
OUT = {"plant": "y", "sensor": "y", "controller": "u", "actuator": "y"}
#: The scenario's file name: only its folder matters (node types are looked up there); nothing is written.
SCENARIO_FILE = str(BENCH / "ring4.yaml")


# --------------------------------------------------------------------------------------------------
# hil
# --------------------------------------------------------------------------------------------------
def ring(n: int) -> list[tuple[str, str, str]]:
    """The N-node ring (n a multiple of 4): (name, role, upstream name) of every node. Node i has role
    ROLES[i % 4] and reads node i - 1 (node 0 reads node n - 1): the 4-node loop repeated n / 4 times, one
    ring, so a sample goes once round it in n steps. At n = 4 the names are the roles (as before)."""
    if n < 4 or n % 4:
        raise ValueError(f"ring size must be a multiple of 4, got {n}")
    names = list(ROLES) if n == 4 else [f"{ROLES[i % 4]}{i // 4}" for i in range(n)]
    return [(names[i], ROLES[i % 4], names[i - 1]) for i in range(n)]


def scenario(seconds: float, final_file: str, groups: bool, n: int = 4) -> dict:
    """The ring as a scenario; ``groups``: the first half of the ring in ``process: a``, the second in
    ``b`` (two of the n hops cross processes, as at n = 4)."""
    nodes, wiring = [], []
    for i, (name, role, up) in enumerate(ring(n)):
        spec = {"name": name, "type": f"ring_nodes:{CLASSES[role]}", "period": "1ms", "params": dict(PARAMS[role])}
        if groups:
            spec["process"] = "a" if i < n // 2 else "b"
        nodes.append(spec)
        # Latency 0 on every hop: sampled-data visibility (strictly after publication) breaks the loop.
        wiring.append({"from": f"{up}/{OUT[ROLES[(i - 1) % 4]]}", "to": f"{name}/{IN[role]}", "latency": 0})
    nodes[0]["params"]["final_file"] = final_file
    return {
        "name": f"ring{n}",
        "description": f"{n}-node ring at 1 kHz (bench/bench_ring.py)",
        "duration": f"{round(seconds * 1000)}ms",
        "rig": {"nodes": nodes},
        "wiring": wiring,
        "outputs": {"record": [], "junit": False, "report": False},
    }


def hil_run(seconds: float, layout: str, groups: bool, size: int = 4) -> dict:
    from hil.runner.run import run
    from hil.scenario.loader import validate

    with tempfile.TemporaryDirectory(prefix="bench_ring_") as tmp:
        final_file = os.path.join(tmp, "plant.txt")
        loaded = validate(scenario(seconds, final_file, groups, size), file=SCENARIO_FILE)
        run_id = f"ring{size}-{uuid.uuid4().hex[:8]}"
        try:
            with LoopTimer() as lt, LoopCpu(time.process_time) as cpu:  # every thread of this process
                r = run(loaded, layout=layout, out_dir=None, reports=False, run_id=run_id)
        finally:  # procs without out_dir keeps its plan and logs in the temp folder
            shutil.rmtree(os.path.join(tempfile.gettempdir(), f"hil-{run_id}"), ignore_errors=True)
        if r.error or r.exit_code:
            raise RuntimeError(f"hil {layout} run failed ({r.exit_code}): {r.error}")
        with open(final_file) as f:
            final, total = (float(x) for x in f.read().split())
    return {"wall": r.wall_s, "steps": r.steps, "loop": lt.seconds, "final": final, "total": total,
            "cpu": cpu.seconds}


def hil_measure(seconds: float, layout: str, groups: bool, size: int = 4) -> dict:
    """One repeat: runs of D1 = seconds / 5 and D2 = seconds; the marginal µs per step and the D2 run's figures."""
    r1 = hil_run(seconds / 5, layout, groups, size)
    r2 = hil_run(seconds, layout, groups, size)
    us = (r2["wall"] - r1["wall"]) / (r2["steps"] - r1["steps"]) * 1e6
    return {"us": us, "loop_us": r2["loop"] / r2["steps"] * 1e6, "startup": r2["wall"] - r2["loop"],
            "whole": r2["wall"], "steps": r2["steps"], "final": r2["final"], "total": r2["total"], "bad": 0,
            "cpu_us": r2["cpu"] / r2["steps"] * 1e6 if layout == "inproc" else None}


# --------------------------------------------------------------------------------------------------
# HELICS
# --------------------------------------------------------------------------------------------------
def ring_math(role: str):
    """(step(input) -> output, result() -> (final, total)) of one role, with ring_nodes' arithmetic and
    PARAMS, i.e. what the hil node of that role computes."""
    p = PARAMS[role]
    state = {"x": 0.0, "total": 0.0, "integral": 0.0}
    if role == "plant":
        a = rn.lag_coefficient(PERIOD_S, p["tau"])

        def step(u):
            x = state["x"] = rn.lag(state["x"], u, a)
            state["total"] += x
            return x
    elif role == "sensor":
        k = p["k"]

        def step(x):
            return rn.gain(x, k)
    elif role == "controller":
        r, kp, ki_dt = p["setpoint"], p["kp"], p["ki"] * PERIOD_S

        def step(y):
            u, state["integral"] = rn.pi(state["integral"], r, y, kp, ki_dt)
            return u
    else:
        lim = p["limit"]

        def step(u):
            return rn.saturate(u, -lim, lim)
    return step, lambda: (state["x"], state["total"])


def helics_federate(node: tuple[str, str, str], core_type: int, core_init: str, n: int, core_name: str = "") -> dict:
    """One federate of the ring (``node``: name, role, upstream name, an item of ``ring``): n steps at 0, 1,
    ..., n-1 ms."""
    import helics as h

    fi = h.helicsCreateFederateInfo()
    h.helicsFederateInfoSetCoreType(fi, core_type)
    if core_name:
        h.helicsFederateInfoSetCoreName(fi, core_name)
    h.helicsFederateInfoSetCoreInitString(fi, core_init)
    h.helicsFederateInfoSetTimeProperty(fi, h.HELICS_PROPERTY_TIME_PERIOD, PERIOD_S)
    h.helicsFederateInfoSetFlagOption(fi, h.HELICS_FLAG_UNINTERRUPTIBLE, True)
    name, role, upstream = node
    fed = h.helicsCreateValueFederate(name, fi)
    pub = h.helicsFederateRegisterGlobalPublication(fed, f"ring/{name}", h.HELICS_DATA_TYPE_DOUBLE, "")
    sub = h.helicsFederateRegisterSubscription(fed, f"ring/{upstream}", "")
    h.helicsInputSetDefaultDouble(sub, 0.0)  # what a hil node reads before its first sample
    step, result = ring_math(role)
    request, get, publish = h.helicsFederateRequestTime, h.helicsInputGetDouble, h.helicsPublicationPublishDouble
    bad = 0
    h.helicsFederateEnterExecutingMode(fed)  # granted time 0
    t0, c0 = time.perf_counter_ns(), time.process_time_ns()
    for k in range(n):
        if k:
            # Granted k ms: the input holds what the upstream published at (k-1) ms, not at k ms (the
            # upstream, granted k ms too, may not have published yet, and HELICS does not wait for it
            # without iteration): the same one-step delay as hil's sampled-data visibility.
            granted = request(fed, k * PERIOD_S)
            if round(granted / PERIOD_S) != k:
                bad += 1
        publish(pub, step(get(sub)))
    t1, c1 = time.perf_counter_ns(), time.process_time_ns()
    h.helicsFederateDisconnect(fed)
    h.helicsFederateFree(fed)
    h.helicsFederateInfoFree(fi)
    final, total = result()
    return {"name": name, "t0": t0, "t1": t1, "c0": c0, "c1": c1, "bad": bad, "final": final, "total": total}


def _summarise(results: list[dict], n: int, whole_s: float, one_process: bool = False) -> dict:
    span = (max(r["t1"] for r in results) - min(r["t0"] for r in results)) / 1e9
    # (in one process: the process's CPU time over the same span, every thread)
    cpu = (max(r["c1"] for r in results) - min(r["c0"] for r in results)) / 1e9 if one_process else None
    plant = next(r for r in results if r["name"] in ("plant", "plant0"))  # node 0: its final_file in hil
    return {"us": span / n * 1e6, "loop_us": None, "startup": whole_s - span, "whole": whole_s, "steps": n,
            "final": plant["final"], "total": plant["total"], "bad": sum(r["bad"] for r in results),
            "cpu_us": cpu / n * 1e6 if cpu is not None else None}


def helics_inproc(n: int, timeout_s: float, shared_core: bool, size: int = 4) -> dict:
    """``size`` federates in as many threads of this process on inproc cores: one core for all four (``--federates=4``,
    ``--autobroker``), or one core each with an inproc broker."""
    import helics as h

    name = f"ring{uuid.uuid4().hex[:8]}"
    t_start = time.perf_counter()
    broker = None if shared_core else h.helicsCreateBroker("inproc", name, f"-f {size} --loglevel=error")
    results: list[dict] = []
    errors: list[BaseException] = []

    def body(node):
        # Cores are named: an unnamed one may be joined by a federate meant for another core (of this run
        # or an earlier repeat), which then waits forever in enterInitializingMode.
        if shared_core:
            init, core = f"--federates={size} --autobroker --loglevel=error", f"{name}_core"
        else:
            init, core = f"--federates=1 --broker={name} --loglevel=error", f"{name}_{node[0]}"
        try:
            results.append(helics_federate(node, h.HELICS_CORE_TYPE_INPROC, init, n, core_name=core))
        except BaseException as exc:  # noqa: BLE001 (reported below)
            errors.append(exc)

    threads = [threading.Thread(target=body, args=(node,), daemon=True) for node in ring(size)]
    for t in threads:
        t.start()
    deadline = time.monotonic() + timeout_s
    for t in threads:
        t.join(max(0.0, deadline - time.monotonic()))
    if any(t.is_alive() for t in threads):
        raise RuntimeError(f"HELICS inproc: a federate did not finish within {timeout_s:g} s")
    if broker is not None:
        h.helicsBrokerWaitForDisconnect(broker, 5000)
        h.helicsBrokerFree(broker)
    whole = time.perf_counter() - t_start
    if errors or len(results) != size:
        raise RuntimeError(f"HELICS inproc: {errors or 'a federate did not finish'}")
    return _summarise(results, n, whole, one_process=True)


def _zmq_federate_main(node: tuple[str, str, str], port: int, n: int, conn) -> None:
    import helics as h

    try:
        conn.send(helics_federate(node, h.HELICS_CORE_TYPE_ZMQ,
                                  f"--federates=1 --loglevel=error --broker_address=tcp://127.0.0.1:{port}", n))
    except BaseException as exc:  # noqa: BLE001
        conn.send({"error": f"{type(exc).__name__}: {exc}"})
    finally:
        h.helicsCloseLibrary()


def helics_zmq(n: int, timeout_s: float, size: int = 4) -> dict:
    import helics as h

    from hil.bus.session import free_tcp_endpoint

    ctx = mp.get_context("spawn")
    t_start = time.perf_counter()
    port = int(free_tcp_endpoint().rsplit(":", 1)[1])
    broker = h.helicsCreateBroker("zmq", "", f"-f {size} --local_port={port} --loglevel=error")
    pipes, procs = [], []
    try:
        for node in ring(size):
            a, b = ctx.Pipe(duplex=False)
            p = ctx.Process(target=_zmq_federate_main, args=(node, port, n, b), daemon=True)
            p.start()
            pipes.append(a)
            procs.append(p)
        results = []
        for a in pipes:
            if not a.poll(timeout_s):
                raise RuntimeError("HELICS zmq: a federate gave no result")
            res = a.recv()
            if "error" in res:
                raise RuntimeError(f"HELICS zmq federate: {res['error']}")
            results.append(res)
    finally:
        for p in procs:
            p.join(10)
            if p.is_alive():
                p.terminate()
                p.join()
        h.helicsBrokerWaitForDisconnect(broker, 5000)
        h.helicsBrokerFree(broker)
    whole = time.perf_counter() - t_start
    return _summarise(results, n, whole)


# --------------------------------------------------------------------------------------------------
def variants(size: int, seconds: float, n: int, timeout_s: float, max_procs: int, inproc_only: bool) -> dict:
    """The rows measured at one ring size: {label: measure()}. One node a process (hil and HELICS zmq) only
    up to ``max_procs`` nodes (a Python process per node: ~40 MB and ~1 s of start-up each on this machine);
    HELICS inproc with a core each only at 4 nodes (the 4-node comparison of earlier sittings)."""
    rows = {
        "hil inproc": lambda: hil_measure(seconds, "inproc", False, size),
        f"hil procs ({size + 1} processes: runner + {size} nodes)": lambda: hil_measure(seconds, "procs", False, size),
        "hil procs, 2 groups (3 processes)": lambda: hil_measure(seconds, "procs", True, size),
        f"HELICS inproc, 1 core ({size} threads)": lambda: helics_inproc(n, timeout_s, True, size),
        f"HELICS inproc, {size} cores + broker ({size} threads)": lambda: helics_inproc(n, timeout_s, False, size),
        f"HELICS zmq ({size} processes + broker)": lambda: helics_zmq(n, timeout_s, size),
    }
    if size > max_procs:
        rows = {k: fn for k, fn in rows.items() if "processes:" not in k and "HELICS zmq" not in k}
    if size != 4:
        rows = {k: fn for k, fn in rows.items() if "cores + broker" not in k}
    if inproc_only:
        rows = {k: fn for k, fn in rows.items() if "inproc" in k}
    return rows


def size_tables(size: int, seconds: float, n: int, repeats: int, res: dict[str, list[dict]]):
    """The detailed table and the ratio table of one ring size."""
    ref = res["hil inproc"][0]
    out_rows = []
    for name, xs in res.items():
        us = [x["us"] for x in xs]
        loop = [x["loop_us"] for x in xs if x["loop_us"] is not None]
        same = all(x["final"] == ref["final"] and x["total"] == ref["total"] for x in xs)
        finals = {repr(x["final"]) for x in xs}
        cpu = [x["cpu_us"] for x in xs if x.get("cpu_us") is not None]
        out_rows.append((name, spread(us), f"{1e3 / median(us):,.1f}x", spread(loop) if loop else "-", spread(cpu),
                         spread([x["startup"] for x in xs], "{:.2f}"), spread([x["whole"] for x in xs], "{:.2f}"),
                         " / ".join(sorted(finals)), "yes" if same and not any(x["bad"] for x in xs) else "NO"))
    t1 = table(
        f"{size}-node ring at 1 kHz, {seconds:g} s simulated ({n} steps), median [min-max] of {repeats}",
        ["variant", "µs / 1 ms step", "speed (sim s / wall s)", "µs / step, stepping loop",
         "CPU µs / step (the process, in one)", "start-up + shut-down s",
         "whole run s", "final plant y", "same trajectory"],
        out_rows,
        caption=f"µs / step: hil = marginal (wall({seconds:g} s) - wall({seconds / 5:g} s)) / extra steps; HELICS = first "
                "federate in executing mode to the last one's last step. Stepping loop: hil's Engine.run_until (+ "
                "the procs runner's final wait) in the longer run. Start-up + shut-down = whole run - stepping. "
                f"Same trajectory: final plant value and the sum of the plant's value over all steps "
                f"({ref['total']!r}) equal to hil inproc's bit for bit, and every HELICS grant on the 1 ms step.",
    )

    def key(prefix):
        return next((k for k in res if k.startswith(prefix)), None)

    def ratio_row(label, fast, slow, target, met):
        per = [s["us"] / f["us"] for f, s in zip(res[fast], res[slow])]
        r = median(x["us"] for x in res[slow]) / median(x["us"] for x in res[fast])
        k = sum(1 for x in per if met(x))
        status = "met" if k == len(per) else "missed" if k == 0 else f"met in {k} of {len(per)} repeats"
        cpu = "-"
        if all(x.get("cpu_us") is not None for x in res[fast] + res[slow]):
            cpu = f"{median(x['cpu_us'] for x in res[slow]) / median(x['cpu_us'] for x in res[fast]):.2f}x"
        # hil's stepping loop against HELICS's stepping span: the same part of a run on both sides, and
        # steadier than the marginal figure on a loaded machine (a difference of two noisy runs).
        per_loop = [s["us"] / f["loop_us"] for f, s in zip(res[fast], res[slow])]
        k = sum(1 for x in per_loop if met(x))
        loop_status = "met" if k == len(per_loop) else "missed" if k == 0 else f"met in {k} of {len(per_loop)} repeats"
        return (label, f"{r:.2f}x", spread(per, "{:.2f}") + "x", cpu, spread(per_loop, "{:.2f}") + "x", target, status,
                loop_status)

    specs = [("hil procs / HELICS zmq", key("hil procs ("), key("HELICS zmq"), "> 1", lambda r: r > 1),
             ("hil procs, 2 groups / HELICS zmq", key("hil procs, 2"), key("HELICS zmq"),
              "≥ 2" if size == 16 else "> 1", (lambda r: r >= 2) if size == 16 else (lambda r: r > 1)),
             ("hil inproc / HELICS inproc, 1 core", "hil inproc", key("HELICS inproc, 1"), "≥ 10", lambda r: r >= 10),
             ("hil inproc / HELICS inproc, 4 cores + broker", "hil inproc", key("HELICS inproc, 4 cores"), "≥ 10",
              lambda r: r >= 10)]
    t2 = table(
        f"{size}-node ring: speed ratios (hil speed / HELICS speed = HELICS µs per step / hil µs per step); per "
        "repeat: the ratio within each repeat; status: the target met in every repeat, in none, or in some",
        ["ratio", "of the medians", "per repeat", "of the CPU medians", "stepping loop, per repeat", "target",
         "status", "status (stepping loop)"],
        [ratio_row(*args) for args in specs if args[1] and args[2]],
    )
    return t1, t2


def scaling_table(all_res: dict[int, dict[str, list[dict]]]):
    """µs per node-step (µs per 1 ms step / ring size) of every variant at every size, and its ratio to the
    smallest size's: how the cost of a node grows with the rig."""
    sizes = sorted(all_res)
    kinds = {"hil inproc": "hil inproc", "hil procs (": "hil, one node a process", "hil procs, 2": "hil, 2 groups",
             "HELICS inproc, 1": "HELICS inproc, 1 core", "HELICS zmq": "HELICS zmq, one federate a process"}
    rows = []
    for (prefix, label), field in [(kv, "loop_us" if kv[0].startswith("hil") else "us") for kv in kinds.items()] + [
            (("hil inproc", "hil inproc, CPU"), "cpu_us"), (("HELICS inproc, 1", "HELICS inproc, 1 core, CPU"), "cpu_us")]:
        per = {}
        for size in sizes:
            k = next((k for k in all_res[size] if k.startswith(prefix)), None)
            if k:
                per[size] = median(x[field] for x in all_res[size][k]) / size
        if not per:
            continue
        base = per[min(per)]
        rows.append([label] + [f"{per[s]:.2f} ({per[s] / base:.2f}x)" if s in per else "-" for s in sizes])
    return table("µs per node-step (µs per 1 ms step / nodes), median of the repeats; (x): against the smallest size. "
                 "hil: its stepping loop's wall time, HELICS: first federate executing to the last one's last step; "
                 "CPU: the process's CPU µs per step / nodes (in one process: less disturbed by other processes)",
                 ["variant"] + [f"N = {s}" for s in sizes], rows,
                 caption="target: hil inproc at N = 256 within 1.5x of N = 4; hil 2 groups at N = 16 ≥ 2x faster "
                         "than HELICS zmq (the 16-node ratio table).")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=None, help="simulated seconds (default 10; --quick: 1)")
    ap.add_argument("--quick", action="store_true", help="short smoke run: 1 s, one repeat")
    ap.add_argument("--repeats", type=int, default=None, help="default 3 (--quick: 1)")
    ap.add_argument("--markdown", action="store_true", help="also print the tables as Markdown")
    ap.add_argument("--inproc", action="store_true", help="only the rows in one process (hil and HELICS inproc)")
    ap.add_argument("--nodes", default="4", help="ring sizes, multiples of 4, comma-separated (e.g. 4,16,64,256)")
    ap.add_argument("--max-procs", type=int, default=64,
                    help="one node a process (hil and HELICS zmq) only up to this many nodes (default 64)")
    ap.add_argument("--node-steps", type=float, default=None,
                    help="scale the simulated time down with the size: seconds x min(1, node-steps / (1000 N)) "
                         "(e.g. 16000: 4 s at 4 nodes, 0.25 s at 64)")
    a = ap.parse_args()
    seconds = a.seconds or (1.0 if a.quick else 10.0)
    repeats = a.repeats or (1 if a.quick else 3)
    sizes = [int(x) for x in a.nodes.split(",")]
    for size in sizes:
        ring(size)  # a clear error before anything runs
    console.print(f"[bold]bench_ring[/] {machine()}")
    all_res: dict[int, dict[str, list[dict]]] = {}
    t_all = time.perf_counter()
    tables = []
    for size in sizes:
        sec = seconds * min(1.0, a.node_steps / (1000 * size)) if a.node_steps else seconds
        n = round(sec * 1000) + 1  # steps at 0, 1, ..., sec*1000 ms: hil runs the end itself too
        rows = variants(size, sec, n, 120 + 20 * sec * size / 4, a.max_procs, a.inproc)
        res: dict[str, list[dict]] = {k: [] for k in rows}
        for rep in range(repeats):
            for name, fn in rows.items():
                t0 = time.perf_counter()
                try:
                    res[name].append(fn())
                except RuntimeError as exc:  # a failed run is a figure too: said, and the others go on
                    console.print(f"[red]N={size} repeat {rep + 1}/{repeats} {name}: FAILED: {exc}[/]")
                    continue
                console.print(f"[dim]N={size} repeat {rep + 1}/{repeats} {name}: {res[name][-1]['us']:.1f} µs/step "
                              f"({time.perf_counter() - t0:.1f} s; {load_line()})[/]")
        res = {k: xs for k, xs in res.items() if xs}
        all_res[size] = res
        tables += size_tables(size, sec, n, repeats, res)
        show(tables[-2])
        show(tables[-1])
    elapsed = time.perf_counter() - t_all
    if len(sizes) > 1:
        tables.append(scaling_table(all_res))
        show(tables[-1])
    if a.markdown:
        for t in tables:
            print(markdown(t))
            print()
    console.print(f"[dim]{elapsed:.0f} s in all; {load_line()}[/]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
