"""Bus latency and throughput between two processes: hil's sample path against raw Zenoh, in the same run.

    python bench/bench_bus.py [--quick] [--pings 5000] [--messages 200000] [--repeats 3] [--no-helics]

Two processes (``multiprocessing``, spawn), peer to peer over TCP loopback on explicit ports, multicast
scouting off (``hil.bus.session``). The driver process opens a session listening on a free port, the echo
process connects to it.

* **raw**: ``session.declare_publisher(key).put(bytes)`` with a 64 B payload, callback subscriber.
* **hil**: what ``hil/runner/worker.py`` does per sample: ``codec.encode(Scalar(value=...))`` as the
  payload, ``Header(t_ns, seq, src).pack()`` as the attachment; on receipt ``Header.unpack`` of the
  attachment and ``codec.decode(Scalar, ...)`` of the payload.

Both use the worker's publisher options (``CongestionControl.BLOCK``, ``express=True``); a second
throughput row uses ``express=False`` (Zenoh batches). Latency: ping-pong; the echo's callback decodes and
answers, the driver's callback decodes, takes the time and sends the next ping (no thread hand-off on
either side); one-way = RTT / 2; the first 10 % of pings are warm-up and dropped. Throughput: the driver
puts N messages as fast as ``put`` returns; the echo counts (and, for hil, decodes) them and reports the
span from the first to the last arrival; nothing may be lost (BLOCK). Every figure is the median of
``--repeats`` (raw and hil alternate within a repeat), with [min-max]. ``pinned``: both processes (and so
Zenoh's threads) on CPU 0 with ``os.sched_setaffinity``; ``unpinned``: the scheduler's choice.

HELICS (reference, optional): two value federates in two processes on zmq cores with a broker (in this
process), in lockstep: each publishes a double, requests the next 1 ms time grant and reads the other's
value; the wall time per granted step, which carries one value each way.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import console, load_line, machine, markdown, median, percentile, show, spread, table  # noqa: E402

RAW_PAYLOAD = bytes(range(64))


def _session(listen: list[str], connect: list[str]):
    from hil.bus.session import BusConfig, open_session

    return open_session(BusConfig(listen=listen, connect=connect))


def _pin(pinned: bool) -> None:
    if pinned:
        os.sched_setaffinity(0, {0})


# --------------------------------------------------------------------------------------------------
# Echo process: answers pings, counts throughput messages.
# --------------------------------------------------------------------------------------------------
def echo_main(endpoint: str, pinned: bool, ready, stop) -> None:
    _pin(pinned)
    import zenoh

    from hil.bus import codec
    from hil.bus.header import Header
    from hil.bus.schemas import Scalar

    BLOCK = zenoh.CongestionControl.BLOCK
    with _session([], [endpoint]) as s:
        pong_raw = s.declare_publisher("bench/bus/pong/raw", congestion_control=BLOCK, express=True)
        pong_hil = s.declare_publisher("bench/bus/pong/hil", congestion_control=BLOCK, express=True)
        done = s.declare_publisher("bench/bus/done", congestion_control=BLOCK, express=True)
        encode, unpack = codec.encode, Header.unpack

        def on_ping_raw(smp):
            pong_raw.put(smp.payload.to_bytes())

        def on_ping_hil(smp):
            h = unpack(smp.attachment.to_bytes())
            m = codec.decode(Scalar, smp.payload.to_bytes())
            pong_hil.put(encode(Scalar(value=m.value)), attachment=Header(h.t_ns, h.seq, "echo").pack())

        state = {"n": 0, "t0": 0, "t1": 0}
        pc = time.perf_counter_ns

        def on_tput_raw(smp):
            data = smp.payload.to_bytes()
            if len(data) == 3:  # b"END"
                done.put(f"{state['n']} {state['t0']} {state['t1']}".encode())
                state.update(n=0)
                return
            t = pc()
            if state["n"] == 0:
                state["t0"] = t
            state["n"] += 1
            state["t1"] = t

        def on_tput_hil(smp):
            h = unpack(smp.attachment.to_bytes())
            if h.seq == 0:  # the end marker
                done.put(f"{state['n']} {state['t0']} {state['t1']}".encode())
                state.update(n=0)
                return
            codec.decode(Scalar, smp.payload.to_bytes())
            t = pc()
            if state["n"] == 0:
                state["t0"] = t
            state["n"] += 1
            state["t1"] = t

        subs = [s.declare_subscriber("bench/bus/ping/raw", on_ping_raw),
                s.declare_subscriber("bench/bus/ping/hil", on_ping_hil),
                s.declare_subscriber("bench/bus/tput/raw", on_tput_raw),
                s.declare_subscriber("bench/bus/tput/hil", on_tput_hil)]
        ready.set()
        stop.wait()
        for sub in subs:
            sub.undeclare()


# --------------------------------------------------------------------------------------------------
# Driver process: measures.
# --------------------------------------------------------------------------------------------------
def _wait_matching(pub, what: str, timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while not pub.matching_status.matching:
        if time.monotonic() > end:
            raise RuntimeError(f"no subscriber for {what}")
        time.sleep(0.01)


def latency(s, mode: str, n: int) -> list[float]:
    """RTTs in µs of n pings (ping sent from the pong callback, so no thread hand-off)."""
    import zenoh

    from hil.bus import codec
    from hil.bus.header import Header
    from hil.bus.schemas import Scalar

    pub = s.declare_publisher(f"bench/bus/ping/{mode}", congestion_control=zenoh.CongestionControl.BLOCK, express=True)
    rtt = [0] * n
    state = {"k": 0, "t": 0}
    finished = threading.Event()
    pc = time.perf_counter_ns

    if mode == "raw":
        def send(k):
            state["t"] = pc()
            pub.put(RAW_PAYLOAD)

        def on_pong(smp):
            smp.payload.to_bytes()
            got(pc())
    else:
        encode, unpack = codec.encode, Header.unpack

        def send(k):
            state["t"] = pc()
            pub.put(encode(Scalar(value=float(k))), attachment=Header(k, k + 1, "driver").pack())

        def on_pong(smp):
            unpack(smp.attachment.to_bytes())
            codec.decode(Scalar, smp.payload.to_bytes())
            got(pc())

    def got(t):
        k = state["k"]
        rtt[k] = t - state["t"]
        k += 1
        state["k"] = k
        if k < n:
            send(k)
        else:
            finished.set()

    sub = s.declare_subscriber(f"bench/bus/pong/{mode}", on_pong)
    try:
        _wait_matching(pub, f"ping/{mode}")
        time.sleep(0.2)  # the pong subscription reaches the echo too
        send(0)
        if not finished.wait(60.0):
            raise RuntimeError(f"{mode} ping-pong stalled at ping {state['k']} of {n}")
    finally:
        sub.undeclare()
        pub.undeclare()
    return [x / 1e3 for x in rtt[n // 10:]]


def throughput(s, mode: str, n: int, express: bool, done_sub) -> tuple[float, int, float]:
    """(messages/s at the receiver, received, messages/s at the sender)."""
    import zenoh

    from hil.bus import codec
    from hil.bus.header import Header
    from hil.bus.schemas import Scalar

    pub = s.declare_publisher(f"bench/bus/tput/{mode}", congestion_control=zenoh.CongestionControl.BLOCK, express=express)
    try:
        _wait_matching(pub, f"tput/{mode}")
        time.sleep(0.1)
        put = pub.put
        t0 = time.perf_counter()
        if mode == "raw":
            for _ in range(n):
                put(RAW_PAYLOAD)
            t1 = time.perf_counter()
            put(b"END")
        else:
            encode = codec.encode
            for k in range(n):
                put(encode(Scalar(value=float(k))), attachment=Header(k, k + 1, "driver").pack())
            t1 = time.perf_counter()
            put(encode(Scalar(value=0.0)), attachment=Header(0, 0, "driver").pack())
        reply = done_sub.recv()  # FIFO handler: blocks until the echo reports
        got, a, b = (int(x) for x in reply.payload.to_bytes().split())
    finally:
        pub.undeclare()
    rate = (got - 1) / ((b - a) / 1e9) if got > 1 and b > a else float("nan")
    return rate, got, n / (t1 - t0)


def driver_main(pinned: bool, pings: int, messages: int, repeats: int, out) -> None:
    _pin(pinned)
    import zenoh

    from hil.bus.session import free_tcp_endpoint

    endpoint = free_tcp_endpoint()
    ctx = mp.get_context("spawn")
    ready, stop = ctx.Event(), ctx.Event()
    with _session([endpoint], []) as s:
        echo = ctx.Process(target=echo_main, args=(endpoint, pinned, ready, stop), daemon=True)
        echo.start()
        try:
            if not ready.wait(30):
                raise RuntimeError("echo process did not come up")
            done_sub = s.declare_subscriber("bench/bus/done", zenoh.handlers.FifoChannel(16))
            res: dict = {"rtt": {"raw": [], "hil": []}, "tput": {}}
            for _ in range(repeats):
                for mode in ("raw", "hil"):
                    res["rtt"][mode].append(latency(s, mode, pings))
                for express in (True, False):
                    for mode in ("raw", "hil"):
                        res["tput"].setdefault((mode, express), []).append(
                            throughput(s, mode, messages if not express else max(messages // 4, 1000), express, done_sub))
            done_sub.undeclare()
            out.send(res)
        finally:
            stop.set()
            echo.join(10)
            if echo.is_alive():
                echo.terminate()


def measure(pinned: bool, pings: int, messages: int, repeats: int) -> dict:
    ctx = mp.get_context("spawn")
    a, b = ctx.Pipe(duplex=False)
    p = ctx.Process(target=driver_main, args=(pinned, pings, messages, repeats, b))
    p.start()
    try:
        if not a.poll(600):
            raise RuntimeError("driver process gave no result")
        res = a.recv()
    finally:
        p.join(30)
        if p.is_alive():
            p.terminate()
    return res


# --------------------------------------------------------------------------------------------------
# HELICS (reference)
# --------------------------------------------------------------------------------------------------
def helics_fed(role: str, port: int, n: int, pinned: bool, out) -> None:
    _pin(pinned)
    import helics as h

    fi = h.helicsCreateFederateInfo()
    h.helicsFederateInfoSetCoreType(fi, h.HELICS_CORE_TYPE_ZMQ)
    h.helicsFederateInfoSetCoreInitString(fi, f"--federates=1 --loglevel=error --broker_address=tcp://127.0.0.1:{port}")
    h.helicsFederateInfoSetTimeProperty(fi, h.HELICS_PROPERTY_TIME_PERIOD, 1e-3)
    fed = h.helicsCreateValueFederate(role, fi)
    other = "pong" if role == "ping" else "ping"
    pub = h.helicsFederateRegisterGlobalPublication(fed, f"bench/{role}", h.HELICS_DATA_TYPE_DOUBLE, "")
    sub = h.helicsFederateRegisterSubscription(fed, f"bench/{other}", "")
    h.helicsFederateEnterExecutingMode(fed)
    steps = []
    t = 0.0
    x = 0.0
    for k in range(n):  # lockstep: each publishes, asks for the next 1 ms grant, reads the other's value
        t0 = time.perf_counter_ns()
        h.helicsPublicationPublishDouble(pub, x + 1.0)
        t = h.helicsFederateRequestTime(fed, t + 1e-3)
        x = h.helicsInputGetDouble(sub)
        steps.append((time.perf_counter_ns() - t0) / 1e3)
    h.helicsFederateDisconnect(fed)
    h.helicsFederateFree(fed)
    h.helicsCloseLibrary()
    if out is not None:
        out.send(steps)


def helics_measure(n: int, pinned: bool) -> list[float]:
    import helics as h

    from hil.bus.session import free_tcp_endpoint

    port = int(free_tcp_endpoint().rsplit(":", 1)[1])
    broker = h.helicsCreateBroker("zmq", "", f"-f 2 --local_port={port} --loglevel=error")
    ctx = mp.get_context("spawn")
    a, b = ctx.Pipe(duplex=False)
    procs = [ctx.Process(target=helics_fed, args=("ping", port, n, pinned, b)),
             ctx.Process(target=helics_fed, args=("pong", port, n, pinned, None))]
    for p in procs:
        p.start()
    try:
        if not a.poll(300):
            raise RuntimeError("helics federates gave no result")
        rtts = a.recv()
    finally:
        for p in procs:
            p.join(30)
            if p.is_alive():
                p.terminate()
        h.helicsBrokerWaitForDisconnect(broker, 5000)
        h.helicsBrokerFree(broker)
    return rtts[len(rtts) // 10:]


# --------------------------------------------------------------------------------------------------
def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--pings", type=int, default=None)
    ap.add_argument("--messages", type=int, default=None)
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--no-helics", action="store_true")
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args()
    pings = a.pings or (500 if a.quick else 5000)
    messages = a.messages or (10_000 if a.quick else 200_000)
    repeats = a.repeats or (1 if a.quick else 3)
    console.print(f"[bold]bench_bus[/] {machine()}")

    lat_rows, tput_rows = [], []
    for pinned in (True, False):
        where = "pinned (CPU 0)" if pinned else "unpinned"
        res = measure(pinned, pings, messages, repeats)
        stats = {}
        for mode in ("raw", "hil"):
            per = []
            for rtts in res["rtt"][mode]:
                xs = sorted(rtts)
                per.append((percentile(xs, 50) / 2, percentile(xs, 99) / 2))
            stats[mode] = per
        for mode in ("raw", "hil"):
            p50 = [x[0] for x in stats[mode]]
            p99 = [x[1] for x in stats[mode]]
            r50 = median(p50) / median(x[0] for x in stats["raw"])
            r99 = median(p99) / median(x[1] for x in stats["raw"])
            lat_rows.append((where, mode, spread(p50), spread(p99), f"{r50:.2f}x" if mode == "hil" else "1.00x",
                             f"{r99:.2f}x" if mode == "hil" else "1.00x"))
        for express in (True, False):
            raw_rate = median(x[0] for x in res["tput"][("raw", express)])
            for mode in ("raw", "hil"):
                xs = res["tput"][(mode, express)]
                rate = [x[0] / 1e3 for x in xs]
                lost = sum((messages if not express else max(messages // 4, 1000)) - x[1] for x in xs)
                sender = [x[2] / 1e3 for x in xs]
                tput_rows.append((where, "express (worker)" if express else "batched", mode, spread(rate, "{:.0f}"),
                                  spread(sender, "{:.0f}"), str(lost), f"{raw_rate / median(x[0] for x in xs):.2f}x"))
        console.print(f"[dim]{where} done ({load_line()})[/]")

    t1 = table(f"Zenoh publish→receive latency between two processes, one-way = RTT/2 (µs), {pings} pings, "
               f"median [min-max] of {repeats}",
               ["", "path", "p50", "p99", "hil/raw p50", "hil/raw p99"], lat_rows,
               caption="raw: 64 B bytes; hil: Scalar JSON payload (~17 B) + 16 B+name header attachment, encoded and decoded at both ends.")
    t2 = table(f"Zenoh throughput between two processes, BLOCK, {messages} messages ({max(messages // 4, 1000)} express), k msg/s, median [min-max] of {repeats}",
               ["", "publisher", "path", "received k msg/s", "put k msg/s (sender)", "lost", "time hil/raw"], tput_rows,
               caption="received: (N-1) / (last arrival - first arrival) at the subscriber; hil decodes each message there.")
    show(t1)
    show(t2)
    t3 = None
    if not a.no_helics:
        try:
            rows = []
            for pinned in (True, False):
                xs = sorted(helics_measure(200 if a.quick else 2000, pinned))
                rows.append(("pinned (CPU 0)" if pinned else "unpinned", f"{percentile(xs, 50):.0f}",
                             f"{percentile(xs, 99):.0f}"))
            t3 = table("HELICS reference: 2 value federates (zmq, broker; 3 processes) in lockstep, µs per 1 ms time grant "
                       "(one double each way)", ["", "p50", "p99"], rows,
                       caption="The broker runs in the benchmark's process (pinned rows: only the federates are pinned).")
            show(t3)
        except Exception as exc:  # optional reference
            console.print(f"[yellow]HELICS skipped: {type(exc).__name__}: {exc}[/]")
    if a.markdown:
        for t in (t1, t2, t3):
            if t is not None:
                print(markdown(t))
                print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
