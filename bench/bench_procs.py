"""Across processes: the CAN slice and the 4-node ring in the procs layout, and where their steps go.

    python bench/bench_procs.py [--repeats 3] [--quick] [--only slice|ring|can] [--groups-only] [--links router,direct,unix]
                                [--receive callback,fifo] [--lowlatency 0,1] [--every-tick 0,1] [--markdown]

Rows: the procs runs of ``bench_slice.py`` (``scenarios/motor_speed_pid.yaml``, no recording: one node a
process, and its two process groups) and of ``bench_ring.py`` (the ring plant -> sensor -> controller ->
actuator at 1 kHz, no recording: one node a process, and two groups), run by those scripts' own
functions, ``--seconds`` simulated (20 s), ``--repeats`` times, the four rows interleaved.

**Speed in steady stepping**: once every node process is up and stepping, the runner's view of the
slowest node's acknowledged time (the runner's ``ZenohLeader``) is read twice, ``--window`` seconds
apart: wall µs per simulated 1 ms step in between. Unlike the marginal of two durations (``bench_ring.py``,
``bench_slice.py``), start-up does not enter it at all -- on a loaded machine a node process's start-up
varies by seconds, which swamps a marginal over a few thousand steps.

**Where a cross-process step goes** (the same window of the median repeat): the CPU time and the
voluntary context switches (each one a wake-up: the thread slept and something woke it) of every thread
of the runner and of every node process, from ``/proc``. Threads named ``rx-*``, ``tx-*``, ``app-*``,
``acc-*``, ``net-*`` are Zenoh's (its runtime's workers); the rest are Python's (the main thread, which
steps the nodes and handles the frames, and helpers). Linux only.

**The CAN exchange of a step** (``--only can``, also run by default): the motor's and the bridge's ports
of the slice (``hil_udp_multicast`` as procs resolves it, 500 kbit/s medium, one 8-byte frame each a step)
in one process, each step's ``sync``, ``receive`` and ``send`` -- over the multicast group as before the
frames were carried (``recvmsg``, msgpack, ``can.Message``; no waiting: loopback delivers before ``send``
returns), and carried (``carried``, into an acknowledgement, encoded and decoded as JSON, ``deliver``, and
the mirror's ``sendto``): CPU µs of this thread a step for both ports. It leaves out what the group costs
besides (the wake-ups of a receiver that waits in ``select``), which only the runs above show.

On a shared virtual machine CPU time includes time stolen by the hypervisor and by cache contention:
compare the rows of one sitting (the load average is printed with each).
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from pathlib import Path

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))

from _common import console, load_line, machine, markdown, median, show, spread, table  # noqa: E402

import bench_ring  # noqa: E402
import bench_slice  # noqa: E402

SLICE = str(BENCH.parent / "scenarios" / "motor_speed_pid.yaml")
ZENOH_THREADS = ("rx-", "tx-", "app-", "acc-", "net-")
TICK = os.sysconf("SC_CLK_TCK")
ROWS = {
    "CAN slice, one node a process (5 processes)": ("slice", False),
    "CAN slice, 2 process groups (3 processes)": ("slice", True),
    "ring, one node a process (5 processes)": ("ring", False),
    "ring, 2 process groups (3 processes)": ("ring", True),
}


# -- /proc ------------------------------------------------------------------------------------------------
def _process_name(pid: int) -> str:
    # NUL-separated when exec'd; one space-separated title when forked from the runner (setproctitle)
    args = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").replace(" ", "\0").split("\0")
    names = [args[i + 1] for i, a in enumerate(args[:-1]) if a == "--name"]
    return "+".join(names) if names else "runner"


def _threads(pid: int) -> dict[int, tuple[str, float, int]]:
    """tid -> (name, CPU s, voluntary context switches) of every thread of ``pid``."""
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            stat = Path(f"/proc/{pid}/task/{tid}/stat").read_text()
            status = Path(f"/proc/{pid}/task/{tid}/status").read_text()
        except OSError:  # the thread ended
            continue
        name = stat[stat.index("(") + 1:stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2:].split()
        vcsw = int(status.split("\nvoluntary_ctxt_switches:")[1].split()[0])
        out[int(tid)] = (name, (int(fields[11]) + int(fields[12])) / TICK, vcsw)
    return out


def _snapshot() -> dict[int, tuple[str, dict]]:
    """The runner (this process) and its node processes: pid -> (name, threads)."""
    me = os.getpid()
    pids = [me] + [int(p) for p in Path(f"/proc/{me}/task/{me}/children").read_text().split()]
    out = {}
    for pid in pids:
        try:
            out[pid] = (_process_name(pid), _threads(pid))
        except OSError:
            pass
    return out


class _Leader:
    """Catches the runner's transport (to read how far the slowest node has acknowledged)."""

    def __enter__(self):
        from hil.engine.leader import ZenohLeader

        self.cls, self.orig, self.transport = ZenohLeader, ZenohLeader.__init__, None
        box = self

        def init(obj, *args, **kw):
            box.orig(obj, *args, **kw)
            box.transport = obj

        ZenohLeader.__init__ = init
        return self

    def __exit__(self, *exc):
        self.cls.__init__ = self.orig

    def acked_ns(self) -> int | None:
        peers = list(self.transport.peers.values()) if self.transport is not None else []
        acked = [p.acked for p in peers]
        return None if not peers or any(a is None for a in acked) else min(acked)


def where(kind: str, groups: bool, seconds: float, window_s: float) -> dict:
    """Per process of one run: CPU µs and wake-ups per step in a window of steady stepping."""
    box: dict = {}

    def sample(leader: _Leader, done: threading.Event) -> None:
        while not done.is_set():  # every node process has opened its Zenoh session and started stepping
            snap = _snapshot()
            nodes = [s for pid, s in snap.items() if pid != os.getpid()]
            if nodes and all(any(n.startswith("tx-") for n, _, _ in th.values()) for _, th in nodes) \
                    and (leader.acked_ns() or 0) > 0:
                break
            time.sleep(0.05)
        time.sleep(0.3)
        a, ta, t0 = _snapshot(), leader.acked_ns(), time.perf_counter()
        done.wait(window_s)
        b, tb, t1 = _snapshot(), leader.acked_ns(), time.perf_counter()
        box.update(a=a, b=b, steps=((tb or 0) - (ta or 0)) / 1e6,  # both scenarios step at 1 ms
                   wall=t1 - t0, ended=done.is_set())

    done = threading.Event()
    with _Leader() as leader:
        th = threading.Thread(target=sample, args=(leader, done), daemon=True)
        th.start()
        try:
            if kind == "slice":
                bench_slice.hil_run(SLICE, seconds, "groups" if groups else "procs", False)
            else:
                bench_ring.hil_run(seconds, "procs", groups)
        finally:
            done.set()
            th.join()
    if "a" not in box or box["ended"] or box["steps"] <= 0:
        raise RuntimeError(f"{kind}: the run ended before the window did; use a longer --seconds")
    steps, rows = box["steps"], []
    for pid, (name, after) in sorted(box["b"].items(), key=lambda kv: kv[1][0] != "runner"):
        before = box["a"].get(pid, (name, {}))[1]
        py = zen = wake = 0.0
        for tid, (tname, cpu, vcsw) in after.items():
            b0 = before.get(tid, (tname, 0.0, 0))
            dc, dv = cpu - b0[1], vcsw - b0[2]
            if tname.startswith(ZENOH_THREADS):
                zen += dc
            else:
                py += dc
            wake += dv
        rows.append({"process": name, "py": py / steps * 1e6, "zenoh": zen / steps * 1e6, "wakeups": wake / steps})
    return {"rows": rows, "steps": steps, "wall_us": box["wall"] / steps * 1e6, "load": load_line()}


def can_exchange(carried: bool, steps: int) -> float:
    """CPU µs a step of two ports exchanging one frame each a step (see the module docstring)."""
    import random

    import can
    import msgspec

    from hil import devices
    from hil.devices import RunInfo
    from hil.drivers.can.port import CanPort
    from hil.engine import protocol

    kind = devices.kind("can")
    config = msgspec.convert({"can": "emulated", "bitrate": 500000}, kind.Config)
    settings = kind.resolve("can0", config, RunInfo(f"bench-can-{os.getpid()}-{random.randrange(1 << 30)}", "procs"))
    ports = [CanPort("can0", settings, owner=name) for name in ("motor", "bridge")]
    if carried:
        for p in ports:
            assert p.carry()
    for p in ports:
        p.open()
    decode = msgspec.json.Decoder(protocol.Frame).decode
    try:
        t0 = time.thread_time_ns()
        for k in range(1, steps + 1):
            t = k * 1_000_000
            before = [p.sent for p in ports]  # what each had sent before this tick
            for me, other in ((0, 1), (1, 0)):
                port = ports[me]
                port.sync(before[other], 2.0, t)
                port.receive()
                port.send(can.Message(arbitration_id=0x181 + me, is_extended_id=False, data=bytes(8)), t)
                if carried:  # what the transport does with it: the acknowledgement, on the wire and back
                    ack = protocol.Ack(node=port.owner, t=t, sent={"can0": port.sent},
                                       traffic={"can0": msgspec.Raw(port.carried())})
                    for item in decode(protocol.encode(protocol.Frame(acks=[ack]))).acks:
                        ports[other].deliver(item.node, bytes(item.traffic["can0"]), 1)
        return (time.thread_time_ns() - t0) / steps / 1e3
    finally:
        for p in ports:
            p.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=None, help="default 3 (--quick: 1)")
    ap.add_argument("--quick", action="store_true", help="shorter runs, one repeat")
    ap.add_argument("--seconds", type=float, default=None, help="simulated s of each run (default 40; --quick: 20)")
    ap.add_argument("--window", type=float, default=None, help="wall s sampled in each run (default 2; --quick: 1)")
    ap.add_argument("--only", choices=("slice", "ring", "can"), help="only the CAN slice's runs, the ring's, or the CAN exchange")
    ap.add_argument("--markdown", action="store_true", help="also print the tables as Markdown")
    ap.add_argument("--links", default="", help="e.g. router,direct,unix: each row with each HIL_NODE_LINKS, alternated "
                                               "(hil.engine.direct, hil.engine.sockets; default: as the environment says)")
    ap.add_argument("--receive", default="", help="e.g. callback,fifo: each row with each HIL_FRAME_RECEIVE, alternated "
                                                 "(hil.engine.inbox; default: as the environment says)")
    ap.add_argument("--lowlatency", default="", help="e.g. 0,1: each row with each HIL_ZENOH_LOWLATENCY, alternated "
                                                    "(hil.bus.session; default: as the environment says)")
    ap.add_argument("--every-tick", default="", help="e.g. 0,1: each row with each HIL_SEND_EVERY_TICK, alternated "
                                                    "(hil.engine.remote; default: as the environment says)")
    ap.add_argument("--groups-only", action="store_true", help="only the rows of two process groups")
    a = ap.parse_args()
    rows = {k: (*v, {}) for k, v in ROWS.items() if (a.only is None or v[0] == a.only) and (v[1] or not a.groups_only)}
    for flag, env, what in ((a.links, "HIL_NODE_LINKS", "links"), (a.receive, "HIL_FRAME_RECEIVE", "receive"),
                            (a.lowlatency, "HIL_ZENOH_LOWLATENCY", "lowlatency"),
                            (a.every_tick, "HIL_SEND_EVERY_TICK", "every tick")):
        if flag:
            rows = {f"{k}, {mode} {what}": (kind, groups, {**envs, env: mode}) for k, (kind, groups, envs) in rows.items()
                    for mode in flag.split(",")}
    repeats = a.repeats or (1 if a.quick else 3)
    seconds = a.seconds or (20.0 if a.quick else 40.0)  # (a run must outlast the window: the groups run ~7x real time)
    window = a.window or (1.0 if a.quick else 2.0)
    console.print(f"[bold]bench_procs[/] {machine()}")

    res: dict[str, list[dict]] = {k: [] for k in rows}
    for rep in range(repeats):
        for name, (kind, groups, envs) in rows.items():
            os.environ.update(envs)
            res[name].append(where(kind, groups, seconds, window))
            console.print(f"[dim]repeat {rep + 1}/{repeats} {name}: {res[name][-1]['wall_us']:.0f} µs/step "
                          f"({load_line()})[/]")
    if rows:
        t1 = table(f"Across processes, steady stepping: wall µs per 1 ms step over {window:g} s of each run "
                   f"({seconds:g} s simulated, no recording); median [min-max] of {repeats}",
                   ["variant", "µs / step", "speed (sim s / wall s)", "target", "load average at each repeat"],
                   [(name, spread([w["wall_us"] for w in ws]), f"{1e3 / median(w['wall_us'] for w in ws):.2f}x",
                     "≥ 3x" if name.startswith("CAN") else "> HELICS zmq (bench_ring.py)",
                     "; ".join(w["load"].replace("load average ", "") for w in ws)) for name, ws in res.items()])
        show(t1)

    tables = [t1] if rows else []
    for name, ws in res.items():
        w = sorted(ws, key=lambda w: w["wall_us"])[len(ws) // 2]  # the median repeat
        rows = [(r["process"], f"{r['py']:.0f}", f"{r['zenoh']:.0f}", f"{r['py'] + r['zenoh']:.0f}", f"{r['wakeups']:.1f}")
                for r in w["rows"]]
        tot = {k: sum(r[k] for r in w["rows"]) for k in ("py", "zenoh", "wakeups")}
        rows.append(("all processes", f"{tot['py']:.0f}", f"{tot['zenoh']:.0f}", f"{tot['py'] + tot['zenoh']:.0f}",
                     f"{tot['wakeups']:.1f}"))
        t = table(f"Where a cross-process step goes: {name} (per 1 ms step; {w['steps']:.0f} steps sampled, "
                  f"{w['wall_us']:.0f} µs wall a step, {(tot['py'] + tot['zenoh']) / w['wall_us']:.2f} cores busy; "
                  f"{w['load']})",
                  ["process", "Python threads CPU µs", "Zenoh threads CPU µs", "CPU µs", "wake-ups"], rows)
        show(t)
        tables.append(t)
    if a.only in (None, "can"):
        steps = 2000 if a.quick else 5000
        cpu = {v: [can_exchange(v, steps) for _ in range(repeats)] for v in (False, True)}
        t = table(f"The CAN exchange of a step, two ports in one process ({steps} steps; CPU µs a step, both ports; "
                  f"median [min-max] of {repeats}; {load_line()})", ["path", "CPU µs / step"],
                  [("over the multicast group (before)", spread(cpu[False])), ("carried in the acknowledgements", spread(cpu[True])),
                   ("before / carried", f"{median(cpu[False]) / median(cpu[True]):.2f}x")])
        show(t)
        tables.append(t)
    if a.markdown:
        for t in tables:
            print(f"{t.title}:\n")
            print(markdown(t))
            print()
    console.print(f"[dim]{load_line()}[/]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
