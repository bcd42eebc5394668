"""A 1 Mbit/s emulated CAN bus at 100 % load through the bridge across processes: frames lost, latency, CPU.

    python bench/bench_can_load.py [--duration 600] [--fd] [--data-bitrate 5000000] [--period 1ms] [--no-baseline]

Three processes on one loopback ``hil_udp_multicast`` bus (hil's emulated bus across processes, python-can's
``udp_multicast`` wire format), in real time:

* **sender** (this process): a ``CanPort`` sending frames back to back as a 1 Mbit/s wire would carry them:
  each frame is sent once the wire time of the frames before it (:mod:`hil.drivers.can.wire`, stuff bits
  included) has elapsed, checked every 0.5 ms, so the offered load is 100 % of the bit rate: about 8 k
  frames/s of 8 bytes (``Load``: a 32-bit sequence number and 32 bits that change every frame), or with
  ``--fd`` 64-byte CAN FD frames with BRS (``LoadFD``) at ``--data-bitrate`` in the data phase.
* **bridge**: a ``can.bridge`` (the DBC decoded by cantools, one sample per signal) stepped every
  ``--period`` of wall time by the harness in real-time mode (devices read what has arrived). Latency of a
  frame: from the sender's wall time, which the frame carries as its timestamp, to the end of the bridge
  step that decoded and published it; it includes the wait for the next step (up to one period).
* **baseline** (``--no-baseline`` leaves it out): a bare python-can receiver on the same bus
  (``bus.recv()`` in a loop, no decoding), for the loss and CPU of the transport itself in the same run.

Lost = frames sent minus distinct sequence numbers received (the sender's own echoes are not counted).
CPU per frame = the process's user + system CPU time over the run / frames received. The bus load the
bridge measures (what ``stats.bus_load`` reports: the wire time of the frames it saw, here over the span
from the first to the last frame's send time) is printed too. Figures go to docs/PERFORMANCE.md ("CAN bus at full load").
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import resource
import sys
import tempfile
import time
from array import array
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import console, load_line, machine, markdown, percentile, show, table  # noqa: E402

DBC = """\
VERSION ""
NS_ :
BS_:
BU_: Gen Host
BO_ 256 Load: 8 Gen
 SG_ Seq : 0|32@1+ (1,0) [0|4294967295] "" Host
 SG_ Fill : 32|32@1+ (1,0) [0|4294967295] "" Host
BO_ 257 LoadFD: 64 Gen
 SG_ Seq : 0|32@1+ (1,0) [0|4294967295] "" Host
 SG_ Fill : 32|32@1+ (1,0) [0|4294967295] "" Host
 SG_ Tail : 480|32@1+ (1,0) [0|4294967295] "" Host
BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","StandardCAN_FD","ExtendedCAN_FD";
BA_DEF_ BO_ "CANFD_BRS" ENUM "0","1";
BA_DEF_DEF_ "VFrameFormat" "StandardCAN";
BA_DEF_DEF_ "CANFD_BRS" "1";
BA_ "VFrameFormat" BO_ 257 14;
"""
BITRATE = 1_000_000


def _device(args) -> dict:
    return {"can": "emulated", "outside_peers": True, "fd": args.fd, "bitrate": BITRATE,
            "data_bitrate": args.data_bitrate if args.fd else None}


class Seen:
    """Distinct sequence numbers, one bit each (10 minutes at 8 k/s: 600 kB, where a set takes 300 MB)."""

    def __init__(self) -> None:
        self.bits = bytearray(1 << 20)
        self.count = 0

    def add(self, seq: int) -> None:
        byte, bit = seq >> 3, 1 << (seq & 7)
        if byte >= len(self.bits):
            self.bits.extend(bytes(max(byte + 1 - len(self.bits), len(self.bits))))
        if not self.bits[byte] & bit:
            self.bits[byte] |= bit
            self.count += 1


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def bridge_process(args, dbc: str, ready, done, out) -> None:
    from hil.drivers.can.bridge import CanBridge
    from hil.node import NodeContext
    from hil.testing import Harness

    latencies = array("d")
    seqs = Seen()
    span = [float("inf"), 0.0]  # the first and last frame's send time
    msg_name = "LoadFD" if args.fd else "Load"

    class TimedBridge(CanBridge):
        """The bridge, with the wall time at the end of each step taken for the frames it decoded."""

        def setup(self) -> None:
            super().setup()
            receive = self.port.receive

            def timed():
                self._batch = receive()
                return self._batch

            self.port.receive = timed
            self._batch = []

        def step(self, t_ns: int) -> None:
            super().step(t_ns)
            now = time.time()
            for f in self._batch:
                if not f.is_error_frame:
                    latencies.append(now - f.timestamp)
                    seqs.add(int.from_bytes(f.data[:4], "little"))
                    span[0] = min(span[0], f.timestamp)
                    span[1] = max(span[1], f.timestamp)

    bridge = TimedBridge("bridge", CanBridge.Params(device="can0", dbc=dbc, rx=[msg_name], stats_period="1s"),
                         NodeContext("bridge", base_dir=os.path.dirname(dbc)))
    period = args.period_s
    with Harness([bridge], devices={"can0": _device(args)}, run_id=args.run_id, sync=False, keep=False,
                 periods={"bridge": int(period * 1e9)}) as h:
        h.run(until=h.now_ns + int(period * 1e9))  # opened
        ready.set()
        cpu0, wall0 = _cpu(), time.perf_counter()
        deadline = time.perf_counter()
        busy0 = bridge.port.busy_ns(0) or 0
        stop_at = None
        while stop_at is None or time.perf_counter() < stop_at:
            if stop_at is None and done.is_set():
                stop_at = time.perf_counter() + 0.5  # the sender is done: read what is still in the socket
            h.run(until=h.now_ns + int(period * 1e9))
            deadline += period
            delay = deadline - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            else:
                deadline = time.perf_counter()  # late: do not catch up in a burst
        cpu, wall = _cpu() - cpu0, time.perf_counter() - wall0
        # the wire time of the frames the bridge saw, over the time they were sent in
        load = ((bridge.port.busy_ns(0) or 0) - busy0) / max((span[1] - span[0]) * 1e9, 1.0)
        stats = dict(bridge.stats)
    out.put({"role": "bridge", "latencies": latencies.tobytes(), "seqs": seqs.count, "frames": len(latencies),
             "cpu": cpu, "wall": wall, "load": load, "decode_errors": stats["decode_error"] + stats["wrong_length"]})


def baseline_process(args, ready, done, out) -> None:
    import can

    from hil.testing import emulated_devices

    s = emulated_devices({"can0": _device(args)}, args.run_id)["can0"].settings
    bus = can.Bus(interface=s["interface"], channel=s["channel"], **s["options"], fd=True)
    seqs = Seen()
    frames = 0
    ready.set()
    cpu0, wall0 = _cpu(), time.perf_counter()
    end = None
    try:
        while True:
            msg = bus.recv(0.05)
            if msg is not None:
                frames += 1
                seqs.add(int.from_bytes(msg.data[:4], "little"))
            if done.is_set():
                end = end or time.perf_counter() + 0.5
                if time.perf_counter() > end:
                    break
    finally:
        bus.shutdown()
    out.put({"role": "baseline", "seqs": seqs.count, "frames": frames, "cpu": _cpu() - cpu0,
             "wall": time.perf_counter() - wall0})


def send(args) -> dict:
    import can

    from hil.drivers.can.port import CanPort
    from hil.drivers.can.wire import message_bits, wire_ns
    from hil.testing import emulated_devices

    s = emulated_devices({"can0": _device(args)}, args.run_id)["can0"].settings
    port = CanPort("can0", s, clock="realtime", owner="gen").open()
    length, aid = (64, 257) if args.fd else (8, 256)
    dbr = args.data_bitrate if args.fd else None
    sent = 0
    wire_busy = 0  # ns of wire the frames sent so far take
    fill = 0x9E3779B9
    cpu0 = _cpu()
    t0 = time.perf_counter_ns()
    end = t0 + int(args.duration * 1e9)
    try:
        while True:
            now = time.perf_counter_ns()
            if now >= end:
                break
            while wire_busy < now - t0:
                fill = (fill * 1103515245 + 12345) & 0xFFFFFFFF
                data = sent.to_bytes(4, "little") + fill.to_bytes(4, "little") + bytes(length - 8)
                msg = can.Message(arbitration_id=aid, is_extended_id=False, data=data, is_fd=args.fd,
                                  bitrate_switch=args.fd, check=False)
                wire_busy += wire_ns(message_bits(msg), BITRATE, dbr)
                if port.send(msg, time.time_ns()):
                    sent += 1
            time.sleep(0.0005)
    finally:
        cpu = _cpu() - cpu0
        elapsed = (time.perf_counter_ns() - t0) / 1e9
        port.close()
    return {"sent": sent, "cpu": cpu, "wall": elapsed, "offered": wire_busy / (elapsed * 1e9),
            "send_errors": port.stats["send_errors"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=600.0, help="seconds of full load (default 600)")
    ap.add_argument("--fd", action="store_true", help="64-byte CAN FD frames with BRS instead of classic 8-byte ones")
    ap.add_argument("--data-bitrate", type=int, default=5_000_000, help="FD data-phase bit rate (default 5 Mbit/s)")
    ap.add_argument("--period", default="1ms", help="the bridge's step period (default 1ms)")
    ap.add_argument("--no-baseline", action="store_true", help="leave out the bare python-can receiver")
    args = ap.parse_args()
    from hil.time.duration import to_ns

    args.period_s = to_ns(args.period) / 1e9
    args.run_id = f"can-load-{os.getpid()}"
    tmp = tempfile.mkdtemp(prefix="hil-can-load-")
    dbc = os.path.join(tmp, "load.dbc")
    Path(dbc).write_text(DBC)
    console.print(f"[bold]CAN at full load[/bold] -- {machine()}")

    ctx = mp.get_context("spawn")
    out, done = ctx.Queue(), ctx.Event()
    procs, readies = [], []
    roles = [("bridge", bridge_process, (args, dbc))]
    if not args.no_baseline:
        roles.append(("baseline", baseline_process, (args,)))
    for _, fn, fargs in roles:
        ready = ctx.Event()
        p = ctx.Process(target=fn, args=(*fargs, ready, done, out), daemon=True)
        p.start()
        procs.append(p)
        readies.append(ready)
    for r in readies:
        if not r.wait(60):
            raise SystemExit("a receiver did not start within 60 s")
    time.sleep(0.2)
    load_before = load_line()
    sender = send(args)
    done.set()
    results = {}
    for _ in procs:
        r = out.get(timeout=120)
        results[r["role"]] = r
    for p in procs:
        p.join(10)

    kind = f"CAN FD 64 B, BRS {args.data_bitrate / 1e6:g} Mbit/s" if args.fd else "classic 8 B"
    sent = sender["sent"]
    rows = [("sender", f"{sent}", f"{sent / sender['wall']:.0f}", "-", f"{sender['offered'] * 100:.1f} % offered",
             "-", "-", "-", f"{sender['cpu'] / max(sent, 1) * 1e6:.1f}")]
    br = results["bridge"]
    lat = sorted(array("d", br["latencies"]))
    rows.append(("bridge", f"{br['frames']}", f"{br['frames'] / br['wall']:.0f}", f"{sent - br['seqs']}",
                 f"{br['load'] * 100:.1f} % seen", f"{percentile(lat, 50) * 1e6:.0f}",
                 f"{percentile(lat, 99) * 1e6:.0f}", f"{lat[-1] * 1e6:.0f}" if lat else "-",
                 f"{br['cpu'] / max(br['frames'], 1) * 1e6:.1f}"))
    if "baseline" in results:
        b = results["baseline"]
        rows.append(("bare python-can recv", f"{b['frames']}", f"{b['frames'] / b['wall']:.0f}", f"{sent - b['seqs']}",
                     "-", "-", "-", "-", f"{b['cpu'] / max(b['frames'], 1) * 1e6:.1f}"))
    t = table(f"1 Mbit/s emulated bus at 100 % load, {kind}, {args.duration:g} s, bridge period {args.period}",
              ["process", "frames", "frames/s", "lost", "bus load", "latency p50 us", "p99 us", "max us",
               "CPU us/frame"], rows,
              caption=f"{load_before} before, {load_line()} after; decode errors {br['decode_errors']}, "
                      f"send errors {sender['send_errors']}")
    show(t)
    print(markdown(t))


if __name__ == "__main__":
    main()
