"""One rig across hosts: the lockstep's speed against the link's delay and the wires' latency, hil beside HELICS.

    sudo python bench/bench_multihost.py [--seconds 1] [--repeats 3] [--quick] [--markdown] [--only TEXT]

Needs root (network namespaces). The hosts are three network namespaces joined by veth pairs
(``tests.netns.Rig``): host a -- router -- host b. Every packet crossing host b's link is delayed by D in
each direction (one way between the hosts D, a round trip 2 D), by one of:

- **netem**, where the kernel has it (``tc qdisc add dev X root netem delay D`` on both ends of the veth;
  ``tc`` is Debian's iproute2);
- else an **NFQUEUE delay line** (this machine's kernel has no ``sch_netem``): iptables hands every packet
  *arriving* on either end of the veth to a queue, and a process in that namespace (``delay_line_main``,
  SCHED_FIFO) lets each go D after it came, in order; needs ``iptables`` and the ``NetfilterQueue`` package
  (``apt-get install iptables libnetfilter-queue-dev; pip install NetfilterQueue``). On arrival, not on
  departure: a packet held on its way out still counts against its TCP socket (TCP small queues), and the
  socket then sends one frame after another instead of as they come (the ring below at L = D = 1 ms: 0.12x
  real time delayed on departure, 0.31x on arrival, two runs at load average 12-14). (netem on the sending side has the same
  pitfall; on a machine with netem, compare with an ``ifb`` on ingress before trusting a bad figure.)

Rows "D = 0 ms" go through the same machinery without a delay: what it costs itself (on a loaded machine
mostly the delay line's wake-ups). The first table is the link's own round trip (Zenoh, mTLS, through the
router, ``PINGS`` pings) at every D.

The rig is ``bench_ring``'s 4-node ring at 1 kHz in two groups: plant and sensor on host a (``process: a``),
controller and actuator on host b (``process: b``); two of the four hops cross the link (sensor ->
controller, actuator -> plant), with latency L on those two wires (the lookahead across the link; the
other two keep latency 0).

- **hil**: a ``hil router`` in the router's namespace (mutual TLS and access control, ``tests.netns.TlsRouter``);
  the runner (``hil.runner.run.run``, layout procs, no recording) on host a, its group ``a`` spawned there;
  group ``b`` external, started on host b by ``hil node run --plan ... --connect <router's address on b's side>``
  as a person would on a second machine. Every process presents the run's secret and the rig's certificate.
  Rows: the ring (a feedback loop across the link) at L = 1 ms and 10 ms; a *chain*: the ring without the
  wire back to host a (actuator -> plant removed: nothing on host a waits on host b).
- **HELICS**: the same ring, 4 value federates on zmq cores (plant and sensor in processes on host a,
  controller and actuator on host b), a zmq broker in the router's namespace; ``bench_ring``'s federates
  (1 ms period, uninterruptible, one double a step). HELICS's federates see a value one step after it is
  published, as hil's wires at L = 1 ms do (the trajectories are compared, bit for bit).

**What is timed**: hil: the runner's stepping loop (``bench._common.LoopTimer``: ``Engine.run_until`` and the
wait for the last steps), not start-up; HELICS: first federate executing to the last one's last step.
Speed = simulated s / wall s of that. Per row, the ratio to the same rig with nothing on the link
("direct") and to D = 0, taken within each repeat (repeats interleaved over all rows: one sitting).

**The ceiling of a loop across a link.** A node on host a at step t waits, through host b, on host a's own
step at t - 2 L (two crossings of lookahead L each): the ring advances at most 2 L per round trip 2 D, i.e.
L / D real time, and, since a process that waits has nothing else to step, at about one step per
(D + the compute of a step) at L = 1 ms. The chain has no round: host a waits on nobody, host b follows.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))

from _common import ROOT, LoopTimer, console, load_line, machine, markdown, median, show, spread, table  # noqa: E402

import bench_ring as br  # noqa: E402

#: The inputs of the ring's wires that cross from one host to the other (sensor -> controller, actuator -> plant).
CROSSING = ("controller/y", "plant/u")
READY_S = 120.0


def netem_missing() -> str | None:
    """Why netem cannot delay packets here (None if it can): no tc, or a kernel without sch_netem."""
    if shutil.which("tc") is None:
        return "the tc command is not installed (Debian: apt-get install iproute2)"
    ns = f"hil-tc-{uuid.uuid4().hex[:6]}"
    try:
        subprocess.run(["ip", "netns", "add", ns], check=True, capture_output=True)
        subprocess.run(["ip", "-n", ns, "link", "add", "t0", "type", "veth", "peer", "name", "t1"], check=True,
                       capture_output=True)
        tried = subprocess.run(["tc", "-n", ns, "qdisc", "add", "dev", "t0", "root", "netem", "delay", "1ms"],
                               capture_output=True, text=True)
        return None if tried.returncode == 0 else f"tc qdisc ... netem: {tried.stderr.strip()} (no sch_netem in this kernel)"
    finally:
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def queue_missing() -> str | None:
    """Why the NFQUEUE delay line cannot run here (None if it can)."""
    if shutil.which("iptables") is None:
        return "no iptables (Debian: apt-get install iptables)"
    try:
        import netfilterqueue  # noqa: F401
    except ImportError:
        return "no netfilterqueue (apt-get install libnetfilter-queue-dev; pip install NetfilterQueue)"
    return None


class Delay:
    """Every packet over host b's link delayed by D each way, at both ends of its veth: with netem where the
    kernel has it (``tc qdisc add dev X root netem delay D``), else with a delay line: iptables hands the
    packets arriving at each end to an NFQUEUE and a process in that namespace lets each go D after it came
    (``delay_line_main``; the kernel holds the packet meanwhile)."""

    def __init__(self, rig, netem: bool):
        self.rig, self.netem = rig, netem
        self.ends = [(rig.ns["b"], rig.dev["b"]), (rig.ns["r"], rig.dev["rb"])]
        self.lines: list[subprocess.Popen] = []

    @property
    def how(self) -> str:
        return "netem" if self.netem else "an NFQUEUE delay line (this kernel has no netem)"

    def set(self, delay_ms: float | None) -> None:
        """None: nothing on the link; 0: through the netem qdisc or the delay line, without a delay (what the
        machinery itself costs)."""
        self.clear()
        if delay_ms is None:
            return
        for i, (ns, dev) in enumerate(self.ends):
            if self.netem:
                subprocess.run(["tc", "-n", ns, "qdisc", "add", "dev", dev, "root", "netem", "delay", f"{delay_ms}ms"],
                               check=True, capture_output=True)
                continue
            line = subprocess.Popen(["ip", "netns", "exec", ns, sys.executable, __file__, "--delay-line",
                                     json.dumps({"queue": i + 1, "delay_ms": delay_ms})], stdout=subprocess.PIPE,
                                    text=True)
            self.lines.append(line)
            assert line.stdout.readline().strip() == "bound", "the delay line did not start"
            subprocess.run(["ip", "netns", "exec", ns, "iptables", "-t", "mangle", "-A", "PREROUTING", "-i", dev,
                            "-j", "NFQUEUE", "--queue-num", str(i + 1)], check=True, capture_output=True)

    def clear(self) -> None:
        for ns, dev in self.ends:
            if self.netem:
                subprocess.run(["tc", "-n", ns, "qdisc", "del", "dev", dev, "root"], capture_output=True)
            else:
                subprocess.run(["ip", "netns", "exec", ns, "iptables", "-t", "mangle", "-F", "PREROUTING"],
                               capture_output=True)
        for line in self.lines:
            line.terminate()
            line.wait()
        self.lines = []


def delay_line_main(spec: dict) -> None:
    """(one end of the link) Let every packet of NFQUEUE ``queue`` go ``delay_ms`` after it came, in order."""
    import collections
    import select

    from netfilterqueue import NetfilterQueue

    delay_s = spec["delay_ms"] / 1000
    try:  # (a delay line that waits for a CPU delays by more than D: first in the queue for one, as root)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(60))
    except (OSError, AttributeError):
        pass
    held: collections.deque = collections.deque()
    nfq = NetfilterQueue()
    nfq.bind(spec["queue"], lambda pkt: held.append((time.monotonic() + delay_s, pkt)), max_len=1 << 14)
    fd = nfq.get_fd()
    print("bound", flush=True)
    try:
        while True:
            wait = max(0.0, held[0][0] - time.monotonic()) if held else 1.0
            if select.select([fd], [], [], wait)[0]:
                nfq.run(block=False)
            now = time.monotonic()
            while held and held[0][0] <= now:
                held.popleft()[1].accept()
    except KeyboardInterrupt:
        pass
    finally:
        nfq.unbind()


# --------------------------------------------------------------------------------------------------
# hil: the runner on host a (this script again, in that namespace), group b by hand on host b
# --------------------------------------------------------------------------------------------------
def hil_scenario(seconds: float, final_file: str, latency_ms: float, chain: bool, connect: str, tls: dict) -> dict:
    doc = br.scenario(seconds, final_file, groups=True, n=4)
    wiring = []
    for w in doc["wiring"]:
        target = w["to"]
        if target in CROSSING:
            if chain and target == "plant/u":
                continue
            w = {**w, "latency": f"{latency_ms:g}ms"}
        wiring.append(w)
    doc["wiring"] = wiring
    for node in doc["rig"]["nodes"]:
        if node["process"] == "b":
            node["external"] = True
    doc["bus"] = {"connect": [connect], "extra": tls}
    return doc


def runner_main(spec: dict) -> None:
    """(host a) One run of the ring; prints its figures as JSON."""
    from hil.runner.run import run
    from hil.scenario.loader import validate

    doc = hil_scenario(spec["seconds"], spec["final_file"], spec["latency_ms"], spec["chain"], spec["connect"],
                       spec["tls"])
    loaded = validate(doc, file=br.SCENARIO_FILE)
    with LoopTimer() as lt:
        r = run(loaded, layout="procs", out_dir=None, reports=False, run_id=spec["run_id"])
    print(json.dumps({"exit": r.exit_code, "error": r.error, "steps": r.steps, "loop": lt.seconds, "wall": r.wall_s}))


def hil_row(rig, router, seconds: float, latency_ms: float, chain: bool) -> dict:
    run_id = f"mh-{uuid.uuid4().hex[:8]}"
    plan_dir = Path(tempfile.gettempdir()) / f"hil-{run_id}"
    with tempfile.TemporaryDirectory(prefix="bench_mh_") as tmp:
        final_file = os.path.join(tmp, "plant.txt")
        spec = {"seconds": seconds, "final_file": final_file, "latency_ms": latency_ms, "chain": chain,
                "connect": router.listen[0], "tls": router.rig_tls, "run_id": run_id}
        runner = subprocess.Popen(["ip", "netns", "exec", rig.ns["a"], sys.executable, __file__, "--runner",
                                   json.dumps(spec)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        far = None
        try:
            deadline = time.monotonic() + READY_S
            while not (plan_dir / "plan.json").exists():
                if runner.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"hil: the runner gave no plan: {runner.communicate()[1][-2000:]}")
                time.sleep(0.05)
            far = subprocess.Popen(["ip", "netns", "exec", rig.ns["b"], sys.executable, "-m", "hil.cli", "node", "run",
                                    "--plan", str(plan_dir / "plan.json"), "--name", "controller", "--name", "actuator",
                                    "--connect", router.listen[1]], cwd=ROOT, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.PIPE, text=True)
            out, err = runner.communicate(timeout=600)
            far_err = far.communicate(timeout=60)[1]
        finally:
            for p in (runner, far):
                if p is not None and p.poll() is None:
                    p.kill()
                    p.wait()
            shutil.rmtree(plan_dir, ignore_errors=True)
        lines = out.strip().splitlines()
        res = json.loads(lines[-1]) if lines else {"exit": None, "error": err[-2000:]}
        if res["exit"] != 0:
            raise RuntimeError(f"hil run failed ({res['exit']}): {res['error']}; host b: {far_err[-1000:]}")
        with open(final_file) as f:
            final, total = (float(x) for x in f.read().split())
    return {"speed": (res["steps"] - 1) / 1000 / res["loop"], "final": final, "total": total,
            "startup": res["wall"] - res["loop"]}


# --------------------------------------------------------------------------------------------------
# HELICS: a zmq broker in the router's namespace, federates on the hosts
# --------------------------------------------------------------------------------------------------
HOST_OF = {"plant": "a", "sensor": "a", "controller": "b", "actuator": "b"}
ADDR = {"a": "10.231.1", "b": "10.231.2"}


def broker_main(spec: dict) -> None:
    """(router's namespace) A zmq broker for 4 federates, on both of the router's addresses."""
    import helics as h

    broker = h.helicsCreateBroker("zmq", "", f"-f 4 --local_interface=tcp://* --local_port={spec['port']} "
                                             f"--loglevel=error")
    h.helicsBrokerWaitForDisconnect(broker, int(spec["timeout_s"] * 1000))
    h.helicsBrokerFree(broker)
    h.helicsCloseLibrary()


def federate_main(spec: dict) -> None:
    """(host a or b) One federate of the ring; prints its figures as JSON."""
    import helics as h

    node = tuple(spec["node"])
    host = HOST_OF[node[1]]
    init = (f"--federates=1 --loglevel=error --broker_address=tcp://{ADDR[host]}.1:{spec['port']} "
            f"--local_interface=tcp://{ADDR[host]}.2")
    try:
        print(json.dumps(br.helics_federate(node, h.HELICS_CORE_TYPE_ZMQ, init, spec["n"])))
    finally:
        h.helicsCloseLibrary()


def helics_row(rig, seconds: float) -> dict:
    n = round(seconds * 1000) + 1
    port = rig.free_port()
    timeout_s = 600.0
    t_start = time.perf_counter()

    def start(ns: str, mode: str, spec: dict) -> subprocess.Popen:
        return subprocess.Popen(["ip", "netns", "exec", ns, sys.executable, __file__, mode, json.dumps(spec)],
                                cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    procs = [start(rig.ns["r"], "--broker", {"port": port, "timeout_s": timeout_s})]
    try:
        feds = [start(rig.ns[HOST_OF[node[1]]], "--federate", {"node": node, "port": port, "n": n})
                for node in br.ring(4)]
        procs += feds
        results = []
        for p in feds:
            out, err = p.communicate(timeout=timeout_s)
            lines = out.strip().splitlines()
            if p.returncode != 0 or not lines:
                raise RuntimeError(f"HELICS federate failed ({p.returncode}): {err[-2000:]}")
            results.append(json.loads(lines[-1]))
        procs[0].wait(30)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    s = br._summarise(results, n, time.perf_counter() - t_start)
    return {"speed": 1000 / s["us"], "final": s["final"], "total": s["total"], "startup": s["startup"],
            "bad": s["bad"]}


# --------------------------------------------------------------------------------------------------
# The link itself: a Zenoh round trip host a -> router -> host b -> router -> host a
# --------------------------------------------------------------------------------------------------
PINGS = 200


def _bench_session(connect: str, tls: dict):
    import zenoh

    from hil.bus.session import BusConfig, make_config

    deadline = time.monotonic() + 30
    while True:  # (the router may still be starting)
        try:
            return zenoh.open(make_config(BusConfig(mode="client", listen=[], connect=[connect], extra=tls)))
        except zenoh.ZError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def echo_main(spec: dict) -> None:
    """(host b) Sends back every ping as a pong, until told to stop."""
    import threading

    session = _bench_session(spec["connect"], spec["tls"])
    pub = session.declare_publisher("hil/bench/pong")
    stop = threading.Event()

    def on_ping(sample):
        payload = sample.payload.to_bytes()
        if payload == b"stop":
            stop.set()
        else:
            pub.put(payload)

    sub = session.declare_subscriber("hil/bench/ping", on_ping)
    print("ready", flush=True)
    stop.wait(600)
    sub.undeclare()
    session.close()


def ping_main(spec: dict) -> None:
    """(host a) PINGS round trips through the echo on host b; prints them (µs) as JSON."""
    import queue

    session = _bench_session(spec["connect"], spec["tls"])
    got: queue.SimpleQueue = queue.SimpleQueue()
    sub = session.declare_subscriber("hil/bench/pong", lambda sample: got.put(time.perf_counter_ns()))
    pub = session.declare_publisher("hil/bench/ping")
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:  # until the echo's subscription has reached us, through the router
        pub.put(b"x")
        try:
            got.get(timeout=0.5)
            break
        except queue.Empty:
            pass
    time.sleep(0.2)
    while not got.empty():
        got.get()
    rtts = []
    for _ in range(PINGS):
        t0 = time.perf_counter_ns()
        pub.put(b"x")
        rtts.append((got.get(timeout=10) - t0) / 1e3)
        time.sleep(0.002)
    pub.put(b"stop")
    sub.undeclare()
    session.close()
    print(json.dumps(rtts))


def link_row(rig, router) -> dict:
    def start(host: str, mode: str, side: int) -> subprocess.Popen:
        spec = {"connect": router.listen[side], "tls": router.rig_tls}
        return subprocess.Popen(["ip", "netns", "exec", rig.ns[host], sys.executable, __file__, mode, json.dumps(spec)],
                                cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    echo = start("b", "--echo", 1)
    try:
        if echo.stdout.readline().strip() != "ready":
            raise RuntimeError(f"the echo did not start: {echo.communicate()[1][-1000:]}")
        ping = start("a", "--ping", 0)
        out, err = ping.communicate(timeout=120)
        if ping.returncode != 0:
            raise RuntimeError(f"the pinger failed: {err[-1000:]}")
        rtts = sorted(json.loads(out.strip().splitlines()[-1]))
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.wait()
    return {"p50": rtts[len(rtts) // 2], "p90": rtts[len(rtts) * 9 // 10], "min": rtts[0]}


# --------------------------------------------------------------------------------------------------
#: The link's delays of every family's rows (ms each way); None: nothing on the link (the reference),
#: 0: through the delay machinery without a delay (its own cost, on a loaded machine mostly the delay line's).
DELAYS = (None, 0, 1, 10)


def rows(seconds: float) -> list[tuple[str, str, float | None, float, object]]:
    """(label, family, D ms, seconds, run(rig, router, seconds)) of every row; the family's first row (nothing
    on the link) is its reference."""
    out = []
    fams = [("hil ring, L = 1 ms", lambda rig, rt, s: hil_row(rig, rt, s, 1, False)),
            ("hil ring, L = 10 ms", lambda rig, rt, s: hil_row(rig, rt, s, 10, False)),
            ("hil chain, L = 1 ms", lambda rig, rt, s: hil_row(rig, rt, s, 1, True)),
            ("HELICS zmq ring (1 step)", lambda rig, rt, s: helics_row(rig, s))]
    for fam, fn in fams:
        for d in DELAYS:
            out.append((f"{fam}, " + ("direct" if d is None else f"D = {d:g} ms"), fam, d, seconds, fn))
    return out


#: Lookahead per round across the link (ms): a node on host a at t waits, through host b, on host a's own
#: step at t - 2 L (two crossings of latency L); the chain has no round (None).
ROUND_LOOKAHEAD_MS = {"hil ring, L = 1 ms": 2, "hil ring, L = 10 ms": 20, "hil chain, L = 1 ms": None,
                      "HELICS zmq ring (1 step)": 2}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=None, help="simulated seconds a row (default 1; --quick: 0.5)")
    ap.add_argument("--repeats", type=int, default=None, help="default 3 (--quick: 1)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--only", default="", help="only rows whose label contains this")
    a = ap.parse_args()
    from tests.netns import Rig, TlsRouter, netns_unavailable

    missing = netns_unavailable()
    no_netem = netem_missing() if missing is None else None
    if missing is None and no_netem is not None:
        missing = queue_missing()
    if missing:
        console.print(f"[red]bench_multihost needs network namespaces and netem or NFQUEUE: {missing}[/]")
        return 2
    seconds = a.seconds or (0.5 if a.quick else 1.0)
    repeats = a.repeats or (1 if a.quick else 3)
    todo = [r for r in rows(seconds) if a.only in r[0]]
    console.print(f"[bold]bench_multihost[/] {machine()}; {load_line()}")
    res: dict[str, list[dict]] = {r[0]: [] for r in todo}
    loads = []
    with Rig() as rig, tempfile.TemporaryDirectory(prefix="bench_mh_") as tmp:
        delay = Delay(rig, no_netem is None)
        console.print(f"delay by {delay.how}" + (f" ({no_netem})" if no_netem else ""))
        router = TlsRouter(rig, Path(tmp))
        rig.procs.append(router.start())
        link = link_table(rig, router, delay)
        show(link)
        for rep in range(repeats):
            for label, fam, d, sec, fn in todo:
                delay.set(d)
                t0 = time.perf_counter()
                try:
                    res[label].append(fn(rig, router, sec))
                except (RuntimeError, subprocess.TimeoutExpired) as exc:
                    console.print(f"[red]repeat {rep + 1}/{repeats} {label}: FAILED: {exc}[/]")
                    res[label].append(None)
                    continue
                loads.append(load_line())
                console.print(f"[dim]repeat {rep + 1}/{repeats} {label}: {res[label][-1]['speed']:.2f}x real time "
                              f"({time.perf_counter() - t0:.1f} s; {loads[-1]})[/]")
        delay.clear()
    t = result_table(todo, res, seconds, repeats, delay.how)
    show(t)
    if a.markdown:
        print(markdown(link))
        print()
        print(markdown(t))
    console.print(f"[dim]{load_line()}[/]")
    return 0


def link_table(rig, router, delay):
    """The link's own round trip at every delay (Zenoh, through the router, mTLS): what a crossing costs."""
    out = []
    for d in DELAYS:
        delay.set(d)
        try:
            r = link_row(rig, router)
        except (RuntimeError, subprocess.TimeoutExpired) as exc:
            out.append(("direct" if d is None else f"D = {d:g} ms", f"failed: {exc}", "-", "-"))
            continue
        out.append(("direct" if d is None else f"D = {d:g} ms", f"{r['min']:,.0f}", f"{r['p50']:,.0f}", f"{r['p90']:,.0f}"))
    delay.clear()
    return table(f"Zenoh round trip host a -> router -> host b -> router -> host a, {PINGS} pings, delay by {delay.how}; "
                 f"{load_line()}", ["link", "min µs", "p50 µs", "p90 µs"], out)


def result_table(todo, res, seconds: float, repeats: int, how: str):
    refs = {fam: label for label, fam, d, _, _ in todo if d is None}
    zero = {fam: label for label, fam, d, _, _ in todo if d == 0}
    reference = next((x for x in res.get("hil ring, L = 1 ms, direct", []) if x), None)

    def ratio(label, base_label):
        per = [x["speed"] / b["speed"] for x, b in zip(res[label], res.get(base_label, [])) if x and b]
        return spread(per, "{:.2f}") + "x" if per else "-"

    out = []
    for label, fam, d, sec, _ in todo:
        xs = [x for x in res[label] if x]
        if not xs:
            out.append((label, "failed", "-", "-", "-", "-", "-"))
            continue
        same = "-"
        if reference is not None and "chain" not in fam and "L = 10" not in fam:
            same = "yes" if all(x["final"] == reference["final"] and x["total"] == reference["total"]
                                and not x.get("bad") for x in xs) else "NO"
        la = ROUND_LOOKAHEAD_MS.get(fam)
        ceiling = "-" if not d else "none" if la is None else f"{la / (2 * d):.2g}x"
        out.append((label, spread([x["speed"] for x in xs], "{:.2f}") + "x",
                    ratio(label, refs.get(fam)) if d is not None else "1",
                    ratio(label, zero.get(fam)) if d else "-", ceiling,
                    spread([x["startup"] for x in xs], "{:.1f}"), same))
    return table(f"4-node 1 kHz ring over two hosts (namespaces) through a router, delay D each way on host b's link "
                 f"by {how}, {seconds:g} s simulated, median [min-max] of {repeats}",
                 ["row", "speed (sim s / wall s)", "vs direct (per repeat)", "vs D = 0 (per repeat)",
                  "ceiling (round lookahead / 2 D)", "start-up + shut-down s",
                  "same trajectory as hil L = 1 ms, direct"], out,
                 caption="target: hil across two hosts with 1 ms delay on a wire of 1 ms latency ≥ 0.9x of the same "
                         "rig without the delay. Ceiling: a round across the link advances its lookahead per round trip.")


if __name__ == "__main__":
    ROLES = {"--runner": runner_main, "--broker": broker_main, "--federate": federate_main,
             "--delay-line": delay_line_main, "--echo": echo_main, "--ping": ping_main}
    if len(sys.argv) == 3 and sys.argv[1] in ROLES:
        ROLES[sys.argv[1]](
            json.loads(sys.argv[2]))
        sys.exit(0)
    sys.exit(main())
