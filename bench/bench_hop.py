"""The floor under a lockstep step across processes: a raw Zenoh round trip between two node-like processes.

    python bench/bench_hop.py [--rounds 20000] [--repeats 3] [--size 200] [--shm] [--direct] [--unix]
                              [--receive callback|fifo] [--lowlatency]

The CAN slice in two process groups is sequential: each group steps as far as the other's last frame
lets it (two ticks: counted, one frame each way per two ticks), sends its frame and waits for the other's.
So a step costs at least half a round trip between the two group processes, whatever they do in between. This measures that round trip alone, the way a run makes it: the runner's process is a Zenoh
router on one thread (``ONE_THREAD``) listening on loopback TCP; two client processes (as ``hil node run``
opens them) each put a ``--size``-byte payload on their own key and take the other's from a
``queue.SimpleQueue`` filled by a Zenoh callback on Zenoh's thread (``indirect=False``, as the followers
do), their main thread blocking on it. ``--shm``: the payloads in Zenoh shared memory instead (both
clients and the router with ``transport/shared_memory/enabled``), the candidate the issue names;
``--direct``: the two as Zenoh peers linked to each other, the router off the path (the runner out of the
critical path). ``--receive fifo``: each client takes the other's payload from a Zenoh ``FifoChannel``,
its main thread blocking in Zenoh's ``recv()`` (Rust; the GIL released) instead of a ``SimpleQueue`` a
Zenoh callback fills -- no Python on Zenoh's thread, one thread hop fewer. ``--lowlatency``: Zenoh's
low-latency unicast transport (``transport/unicast/lowlatency``, which needs ``qos`` off) in every process,
the router's too (both ends of a link must agree). ``--unix``: no Zenoh on the path at all: the two exchange
their payloads over a Unix-domain stream socket the way ``HIL_NODE_LINKS=unix`` does
(``hil.engine.sockets.FrameSockets``: length-prefixed, the main thread blocked in ``poll``), the router
idle beside them.

Printed: wall µs a round trip (median of ``--repeats``, each the mean of ``--rounds``), and CPU µs a round
trip of each process (the router, the pinger and the ponger, from ``/proc``), with the load average.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import queue
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import load_line, median  # noqa: E402

TICK = os.sysconf("SC_CLK_TCK")


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def _config(mode: str, listen: list[str], connect: list[str], shm: bool, lowlatency: bool = False):
    from hil.bus.session import BusConfig, make_config

    extra = {"transport/shared_memory/enabled": shm}
    if lowlatency:
        extra.update({"transport/unicast/lowlatency": True, "transport/unicast/qos/enabled": False})
    return make_config(BusConfig(mode=mode, listen=listen, connect=connect, extra=extra))


def client(role: str, endpoint: str, rounds: int, size: int, shm: bool, direct: str, ready, go, out,
           receive: str = "callback", lowlatency: bool = False) -> None:
    import zenoh

    mine, theirs = ("bench/hop/ping", "bench/hop/pong") if role == "ping" else ("bench/hop/pong", "bench/hop/ping")
    if not direct:
        config = _config("client", [], [endpoint], shm, lowlatency)
    else:  # two peers linked to each other (the pong listens), the router only a bystander
        config = _config("peer", [direct] if role == "pong" else [], [endpoint] + ([direct] if role == "ping" else []),
                         shm, lowlatency)
    with zenoh.open(config) as s:
        if receive == "fifo":
            sub = s.declare_subscriber(theirs, zenoh.handlers.FifoChannel(1024))
            get = sub.handler.recv
        else:
            inbox: queue.SimpleQueue = queue.SimpleQueue()
            sub = s.declare_subscriber(theirs, zenoh.handlers.Callback(inbox.put, indirect=False))
            get = inbox.get
        pub = s.declare_publisher(mine, congestion_control=zenoh.CongestionControl.BLOCK)
        provider = None
        if shm:
            provider = zenoh.shm.ShmProvider.default_backend(1 << 20)
        payload = bytes(size)

        def put() -> None:
            if provider is None:
                pub.put(payload)
            else:
                buf = provider.alloc(size, policy=zenoh.shm.BlockOn(zenoh.shm.GarbageCollect()))
                buf[:] = payload
                pub.put(buf)

        while not pub.matching_status.matching:
            time.sleep(0.01)
        ready.put(role)
        go.wait()
        if role == "ping":
            for _ in range(200):  # warm-up
                put()
                get()
            c0, t0 = time.thread_time(), time.perf_counter()
            for _ in range(rounds):
                put()
                get().payload.to_bytes()
            out.put((time.perf_counter() - t0, time.thread_time() - c0))
            put()  # (releases the ponger)
        else:
            for _ in range(200 + rounds + 1):
                get().payload.to_bytes()
                put()
        sub.undeclare()


def unix_client(role: str, sock, rounds: int, size: int, ready, go, out) -> None:
    """The two over a socket as ``HIL_NODE_LINKS=unix`` links node processes (no Zenoh)."""
    from hil.engine.sockets import FrameSockets

    fs = FrameSockets(wake=True)
    fs.add(sock, "other", reads_mine=True)
    payload = bytes(size)

    def get() -> bytes:
        while True:
            for _key, got in fs.take():
                return got
            fs.wait(1.0)

    ready.put(role)
    go.wait()
    if role == "ping":
        for _ in range(200):
            fs.send(payload)
            get()
        c0, t0 = time.thread_time(), time.perf_counter()
        for _ in range(rounds):
            fs.send(payload)
            get()
        out.put((time.perf_counter() - t0, time.thread_time() - c0))
        fs.send(payload)
    else:
        for _ in range(200 + rounds + 1):
            get()
            fs.send(payload)
    fs.close()


def one(rounds: int, size: int, shm: bool, direct: bool, receive: str = "callback", lowlatency: bool = False,
        unix: bool = False) -> dict:
    import zenoh

    from hil.bus.session import ONE_THREAD, free_tcp_endpoint, zenoh_runtime

    endpoint = free_tcp_endpoint()
    peer = free_tcp_endpoint() if direct else ""
    ctx = mp.get_context("spawn")
    ready, out, go = ctx.Queue(), ctx.Queue(), ctx.Event()
    with zenoh_runtime(ONE_THREAD):
        router = zenoh.open(_config("router", [endpoint], [], shm, lowlatency))
    try:
        if unix:  # (the socket pair handed to the spawned processes: multiprocessing passes sockets)
            import socket

            pair = dict(zip(("pong", "ping"), socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)))
            procs = {r: ctx.Process(target=unix_client, args=(r, pair[r], rounds, size, ready, go, out), daemon=True)
                     for r in ("pong", "ping")}
        else:
            procs = {r: ctx.Process(target=client, args=(r, endpoint, rounds, size, shm, peer, ready, go, out,
                                                                  receive, lowlatency), daemon=True)
                     for r in ("pong", "ping")}
        for p in procs.values():
            p.start()
        for _ in procs:
            ready.get(timeout=60)
        cpu0 = {"router": _cpu_s(os.getpid()), **{r: _cpu_s(p.pid) for r, p in procs.items()}}
        go.set()
        wall, ping_thread = out.get(timeout=600)
        cpu1 = {"router": _cpu_s(os.getpid()), **{r: _cpu_s(p.pid) for r, p in procs.items()}}
        for p in procs.values():
            p.join(30)
    finally:
        router.close()
    per = {k: (cpu1[k] - cpu0[k]) / rounds * 1e6 for k in cpu0}
    return {"rtt_us": wall / rounds * 1e6, "ping_main_cpu_us": ping_thread / rounds * 1e6, **{f"{k}_cpu_us": v for k, v in per.items()}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--size", type=int, default=200, help="payload bytes (a two-group slice frame is ~150-300)")
    ap.add_argument("--shm", action="store_true", help="payloads in Zenoh shared memory")
    ap.add_argument("--direct", action="store_true", help="the two clients as peers linked directly (no router hop)")
    ap.add_argument("--receive", choices=("callback", "fifo"), default="callback",
                    help="callback: a SimpleQueue filled on Zenoh's thread (as the node processes); fifo: Zenoh's FifoChannel")
    ap.add_argument("--lowlatency", action="store_true", help="Zenoh's low-latency unicast transport (qos off)")
    ap.add_argument("--unix", action="store_true", help="a Unix-domain socket instead of Zenoh (HIL_NODE_LINKS=unix's path)")
    a = ap.parse_args()
    runs = []
    for _ in range(a.repeats):
        runs.append(one(a.rounds, a.size, a.shm, a.direct, a.receive, a.lowlatency, a.unix))
        print(f"  round trip {runs[-1]['rtt_us']:.1f} µs  " + "  ".join(f"{k} {v:.1f}" for k, v in runs[-1].items()
                                                             if k != "rtt_us") + f"  ({load_line()})", flush=True)
    keys = runs[0].keys()
    mode = "unix socket" if a.unix else f"{'shm' if a.shm else 'tcp'}{' direct' if a.direct else ''} {a.receive}"
    print(f"{mode}{' lowlatency' if a.lowlatency else ''} "
          f"{a.size} B, median of {a.repeats}: "
          + ", ".join(f"{k} {median([r[k] for r in runs]):.1f}" for k in keys) + f"  ({load_line()})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
