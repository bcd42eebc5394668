"""Virtual-time speed of ``scenarios/x3d_hover.yaml`` in one process, with and without recording, and where a
step goes.

    python bench/bench_x3d.py [--quick] [--repeats 5] [--markdown] [--codec | --instructions | --setup-instructions]

The scenario: the emulated X3D (FMU at 5 ms behind MAVLink), the MAVLink driver (10 ms), a position controller
(20 ms) and the timeline (20 ms); 10 s simulated, 2001 ticks. In one process the two MAVLink ends join in memory
(``MemoryTransport``); the row "MAVLink over loopback UDP" keeps them on their UDP sockets, as across processes
(and as in one process before), for the transport's share in the same run. Rows, median [min-max] of the
repeats (the variants interleaved):

* **speed**: simulated seconds per wall second of the whole ``hil.runner.run`` (set-up, FMU load, Zenoh
  session, sockets, the recording closed and the checks evaluated; ``reports=False``) -- the issue's
  figure -- and of the stepping loop alone (``Engine.run_until``);
* **CPU µs / tick**: the main thread's CPU time in the stepping loop (``time.thread_time``) per tick: what
  the work costs, less sensitive to other processes on this shared machine than wall time.

The set-up and close table: ``run()`` called to the first tick, the last tick to ``run()`` returning, and what
the whole-run figure counts of them (its clock, ``RunResult.wall_s``, starts after scenario.yaml is written and
the recorder made, and stops before the checks); then, in runs of their own, each node's ``setup``, ``open``,
``start`` and ``stop``, the transport's wiring, the recording's close and scenario.yaml's writing.

The breakdown times every node's ``step``, every host's ``prepare`` (parameter changes, inputs made
visible, MAVLink datagrams synchronised) and the recorder's ``flush`` (the chunks written) in one run each
by wrapping them with ``perf_counter_ns``; the rest of the loop is the engine's own (schedule, watchdog). The
"of which" rows are inside those: the MAVLink decode and framing (``drivers.mavlink.codec``'s plan per message, and
pymavlink's ``decode`` and ``_pack`` where the codec leaves a frame to it, or in code before the codec) and the FMU's
calls, timed in runs of their own (their wrappers would slow the steps above).

``--codec`` times only the MAVLink codec (``drivers.mavlink.codec``) against pymavlink's pack and decode, CPU µs a
message for the messages the rig exchanges.

``--instructions`` counts instead of timing: one run with recording under Valgrind's callgrind, collecting only
inside the stepping loop (it is called through ``functools.reduce``, whose C function callgrind toggles on), and
prints the machine instructions a tick. ``--setup-instructions`` counts set-up and close the same way: the
instructions of a whole ``run()`` less those of its stepping loop, each in a second run of the process (as the
timed runs are), two runs under callgrind. The count does not depend on the machine's load (the CPU and wall
figures above move by 10-30 % on this shared machine from one sitting to the next); it needs ``valgrind`` (the
Debian package) and takes a few minutes.
"""

from __future__ import annotations

import argparse
import functools
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import ROOT, console, load_line, machine, markdown, median, show, spread, table, timed  # noqa: E402

from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from hil.drivers.plant.model import Block, FmuModel  # noqa: E402
from hil.drivers.mavlink.device import MavlinkLink  # noqa: E402
from hil.engine.host import NodeHost  # noqa: E402
from hil.engine.local import LocalTransport  # noqa: E402
from hil.engine.loop import Engine  # noqa: E402
from hil.record import Recorder  # noqa: E402
from hil.runner.run import InprocExecutor, run  # noqa: E402
from hil.scenario.loader import load  # noqa: E402

runner = sys.modules["hil.runner.run"]  # (the module: hil.runner's ``run`` is the function)

try:  # (the planned codec; absent in code before issue 25, which this script also measures)
    from hil.drivers.mavlink import codec
except ImportError:  # pragma: no cover
    codec = None

SCENARIO = str(ROOT / "scenarios" / "x3d_hover.yaml")
#: Inside the MAVLink nodes' steps and syncs: the MAVLink codec's and the FMU's share ("of which" rows); the
#: codec's plan per message where it takes a frame, pymavlink's generic path where it does not (or before it).
INNER = {"of which MAVLink decode (codec, pymavlink)": [(mavlink.MAVLink, "decode"),
                                                       *([(codec, "decode")] if codec else [])],
         "of which MAVLink framing (codec, pymavlink's pack)": [
             (mavlink.MAVLink_message, "_pack"),
             *[(codec, name) for name in ("pack", "pack_fields") if codec and hasattr(codec, name)]],
         "of which FMU calls (set, do_step, get)": [(Block, "set"), (FmuModel, "do_step"), (Block, "get")]}


def hover(path: str, record: bool, parts: dict | None = None, udp: bool = False, inner: bool = False) -> dict:
    """One inproc run: whole-run and stepping-loop speed, loop CPU per tick; ``parts`` (a dict): also time
    the node steps, the hosts' prepare and the recorder's flush into it (µs per tick), and with ``inner`` the
    :data:`INNER` calls instead; ``udp``: the MAVLink ends stay on loopback UDP instead of joining in memory."""
    acc = {"loop": 0.0, "cpu": 0.0}
    timers: dict[str, list[int]] = {}
    orig_loop, orig_build, orig_join = Engine.run_until, InprocExecutor.build, MavlinkLink._join

    def wrap(key, f):
        return timed(timers, key, f)

    def keeping(key, f):  # like timed, keeping the return value
        a, pc = timers.setdefault(key, [0]), time.perf_counter_ns

        def call(*args, **kwargs):
            t0 = pc()
            try:
                return f(*args, **kwargs)
            finally:
                a[0] += pc() - t0

        return call

    def loop(self, *args):
        w0, c0 = time.perf_counter(), time.thread_time()
        acc.setdefault("first", w0)
        try:
            return orig_loop(self, *args)
        finally:
            acc["last"] = time.perf_counter()
            acc["loop"] += acc["last"] - w0
            acc["cpu"] += time.thread_time() - c0

    def build(self):
        orig_build(self)
        for h in self.engine.hosts:
            h.node.step = wrap(f"{h.name} step", h.node.step)
            h.prepare = wrap("prepare, all hosts", h.prepare)
        rec = self.engine.transport.recorder
        if rec is not None:
            rec.flush = wrap("recorder flush (chunks written)", rec.flush)

    Engine.run_until = loop
    originals = [(cls, name, getattr(cls, name)) for methods in INNER.values() for cls, name in methods]
    if parts is not None and not inner:
        InprocExecutor.build = build
    if parts is not None and inner:  # (separate runs: their wrappers would slow the steps timed above)
        for key, methods in INNER.items():
            for cls, name in methods:
                setattr(cls, name, keeping(key, getattr(cls, name)))
    if udp:
        MavlinkLink._join = lambda self: setattr(self, "_joined", True)  # never join: each end keeps its socket
    try:
        with tempfile.TemporaryDirectory(prefix="bench_x3d_") as d:
            loaded = load(path)
            t0 = time.perf_counter()
            r = run(loaded, layout="inproc", out_dir=d if record else None, reports=False)
            t1 = time.perf_counter()
    finally:
        Engine.run_until, InprocExecutor.build, MavlinkLink._join = orig_loop, orig_build, orig_join
        for cls, name, f in originals:
            setattr(cls, name, f)
    if r.error:
        raise RuntimeError(f"x3d_hover failed: {r.error}")
    if parts is not None:
        parts.update({k: v[0] / 1e3 / r.steps for k, v in timers.items()})
        if not inner:
            parts["loop"] = acc["loop"] * 1e6 / r.steps
    return {"whole": r.speed, "loop": r.sim_s / acc["loop"], "cpu": acc["cpu"] * 1e6 / r.steps,
            "steps": r.steps, "samples": r.samples, "setup_ms": (acc["first"] - t0) * 1e3,
            "close_ms": (t1 - acc["last"]) * 1e3, "outside_ms": (r.wall_s - acc["loop"]) * 1e3,
            "loop_ms": acc["loop"] * 1e3}


#: What set-up and close are made of (``setup_close_table``): (class, method, row); a NodeHost's by node.
SETUP_PARTS = [(NodeHost, "setup", "node {} setup"), (NodeHost, "open", "node {} open"),
               (NodeHost, "start", "node {} start"), (NodeHost, "stop", "node {} stop"),
               (LocalTransport, "wire", "wiring (LocalTransport.wire: Zenoh publishers, matching listeners)"),
               (Recorder, "close", "recording closed (Recorder.close)"),
               (runner, "_write_resolved", "scenario.yaml written (before the run's clock starts)")]


def setup_close_table(path: str, runs: list[dict], repeats: int):
    """Set-up (``run`` called to the first tick) and close (the last tick to ``run`` returning) in ms wall,
    what the whole-run figure counts of them (its clock starts after scenario.yaml and the recorder's
    creation, stops before the checks), and the parts that cost most, timed in runs of their own."""
    timers: dict[str, list[int]] = {}
    saved = [(cls, name, getattr(cls, name)) for cls, name, _ in SETUP_PARTS]

    def per_host(f, row):
        def call(self, *args):
            return timed(timers, row.format(self.name), f)(self, *args)
        return call

    fixed = set()  # (an extension type's methods, compiled, cannot be rebound: those parts are not timed)
    for cls, name, row in SETUP_PARTS:
        f = getattr(cls, name)
        try:
            setattr(cls, name, per_host(f, row) if cls is NodeHost else timed(timers, row, f))
        except TypeError:
            fixed.add(cls.__name__)
    ms: dict[str, list[float]] = {}
    try:
        for _ in range(repeats):
            for v in timers.values():
                v[0] = 0
            hover(path, True)
            for k, v in timers.items():
                ms.setdefault(k, []).append(v[0] / 1e6)
    finally:
        for cls, name, f in saved:
            if cls.__name__ not in fixed:
                setattr(cls, name, f)
    rows = [("set-up: run() called to the first tick", spread([r["setup_ms"] for r in runs]), "-"),
            ("close: the last tick to run() returning", spread([r["close_ms"] for r in runs]), "-"),
            ("counted in the whole-run figure outside the stepping loop", spread([r["outside_ms"] for r in runs]),
             f"{median(r['outside_ms'] for r in runs) / median(r['outside_ms'] + r['loop_ms'] for r in runs) * 100:.0f} %"
             if all("loop_ms" in r for r in runs) else "-")]
    rows += [(k, f"{median(v):.2f}", "-") for k, v in sorted(ms.items(), key=lambda kv: -median(kv[1])) if median(v) >= 0.05]
    return table(f"x3d_hover with recording: set-up and close, ms wall (median [min-max] of {len(runs)}; the parts: median "
                 f"of {repeats} runs of their own)", ["part", "ms", "share of the whole run"], rows,
                 caption=(f"{', '.join(sorted(fixed))}: compiled, its parts not timed (HIL_PURE_PYTHON=1 times them). "
                          if fixed else "") + load_line())


def counted(path: str, part: str = "loop") -> None:
    """(Under callgrind.) One run with recording whose ``part`` runs inside ``functools.reduce`` (the collected
    part): ``loop`` its stepping loop, ``warm loop`` the same in a second run of the process (the figures'
    runs are such), ``warm run`` the whole ``run()`` of a second run. The watchdog's patience is stretched,
    Valgrind running the nodes' set-up some 50x slower."""
    from hil.engine import watchdog

    orig_loop, orig_dog, runs = Engine.run_until, watchdog.Watchdog.__init__, []

    def once(collect_loop: bool, collect_run: bool):
        Engine.run_until = (lambda self, *args: functools.reduce(lambda _a, _b: orig_loop(self, *args), [0, 1])) \
            if collect_loop else orig_loop
        with tempfile.TemporaryDirectory(prefix="bench_x3d_") as d:
            loaded = load(path)
            call = lambda: run(loaded, layout="inproc", out_dir=d, reports=False)  # noqa: E731
            runs.append(functools.reduce(lambda _a, _b: call(), [0, 1]) if collect_run else call())

    watchdog.Watchdog.__init__ = lambda self, timeout_s: orig_dog(self, timeout_s * 100)
    try:
        if part != "loop":
            once(False, False)  # (imports, the FMU's first load, the codec's plans)
        once(part != "warm run", part == "warm run")
    finally:
        Engine.run_until, watchdog.Watchdog.__init__ = orig_loop, orig_dog
    if any(r.error for r in runs):
        raise RuntimeError(f"x3d_hover failed: {[r.error for r in runs]}")
    print(f"ticks {runs[-1].steps}")


def _callgrind(path: str, part: str) -> tuple[int, int] | None:
    """(instructions collected, ticks) of :func:`counted` with ``part`` under callgrind, None if it failed."""
    with tempfile.TemporaryDirectory(prefix="bench_x3d_cg_") as d:
        cmd = ["valgrind", "--tool=callgrind", "--collect-atstart=no", "--toggle-collect=functools_reduce",
               f"--callgrind-out-file={d}/callgrind.out", sys.executable, __file__, "--counted", part,
               "--scenario", path]
        env = {**os.environ, "PYTHONHASHSEED": "0"}  # (the same dict layouts every run)
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    collected = re.search(r"Collected : (\d+)", p.stderr)
    ticks = re.search(r"ticks (\d+)", p.stdout)
    if p.returncode != 0 or not collected or not ticks:
        print(p.stdout[-2000:], p.stderr[-2000:], file=sys.stderr)
        return None
    return int(collected.group(1)), int(ticks.group(1))


def instructions(path: str, setup: bool = False) -> int:
    """The stepping loop's instructions a tick under callgrind (a first run); ``setup``: instead, in a second
    run of the process (as the figures' runs), the whole run's and its loop's, and their difference: set-up
    and close."""
    if not setup:
        got = _callgrind(path, "loop")
        if got is None:
            return 1
        n, steps = got
        console.print(f"x3d_hover inproc, with recording: {n:,} instructions in the stepping loop, {steps} ticks: "
                      f"[bold]{n / steps / 1e3:.1f} k instructions a tick[/] (callgrind; {load_line()})")
        return 0
    whole, loop = _callgrind(path, "warm run"), _callgrind(path, "warm loop")
    if whole is None or loop is None:
        return 1
    console.print(f"x3d_hover inproc, with recording, a second run in the process: {whole[0]:,} instructions in "
                  f"run(), {loop[0]:,} in its stepping loop ({loop[0] / loop[1] / 1e3:.1f} k a tick): [bold]set-up "
                  f"and close {(whole[0] - loop[0]) / 1e6:.1f} M instructions[/] (callgrind; {load_line()})")
    return 0


#: What the emulated vehicle and its driver exchange in x3d_hover, most of it every tick (``--codec``).
CODEC_MESSAGES = {
    "ATTITUDE": lambda: mavlink.MAVLink_attitude_message(1234, 0.01, -0.02, 1.57, 0.001, 0.002, 0.003),
    "LOCAL_POSITION_NED": lambda: mavlink.MAVLink_local_position_ned_message(1234, 0.01, 0.02, -1.0, 0.0, 0.1, 0.0),
    "HIGHRES_IMU": lambda: mavlink.MAVLink_highres_imu_message(1234567, 0.1, 0.2, -9.8, 0.0, 0.01, 0.0, 0.2, 0.0, 0.4,
                                                               955.1, 0.0, 489.0, 25.0, 0x1FFF, 0),
    "SET_POSITION_TARGET_LOCAL_NED": lambda: mavlink.MAVLink_set_position_target_local_ned_message(
        1234, 1, 1, 1, 0x0DC7, 0.0, 0.0, 0.0, 0.1, -0.2, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0),
    "HEARTBEAT": lambda: mavlink.MAVLink_heartbeat_message(2, 12, 157, 393216, 4, 3),
}


def codec_figures(repeats: int) -> None:
    """CPU µs to pack (the message made, then framed) and decode one message, pymavlink's generic path
    against the codec's plan, for the messages of the rig (best of ``repeats`` runs of 20,000)."""
    import timeit

    def cpu(fn) -> float:
        best = float("inf")
        for _ in range(repeats):
            c0 = time.thread_time()
            timeit.timeit(fn, number=20_000)
            best = min(best, (time.thread_time() - c0) / 20_000 * 1e6)
        return best

    mav = mavlink.MAVLink(None, 1, 1)
    rows = []
    for name, make in CODEC_MESSAGES.items():
        frame = make().pack(mav)
        assert codec.pack(make(), mav) == frame and codec.decode(mav, frame) is not None
        figures = [cpu(lambda: make().pack(mav)), cpu(lambda: codec.pack(make(), mav)),
                   cpu(lambda: mav.decode(bytearray(frame))), cpu(lambda: codec.decode(mav, frame))]
        rows.append((name, len(frame), *(f"{v:.2f}" for v in figures),
                     f"{figures[0] / figures[1]:.2f}x / {figures[2] / figures[3]:.2f}x"))
    show(table(f"MAVLink pack and decode, CPU µs a message (best of {repeats} x 20,000)",
               ["message", "frame bytes", "pymavlink pack", "codec pack", "pymavlink decode", "codec decode",
                "faster (pack / decode)"], rows, caption=load_line()))


def _arguments() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="one repeat")
    ap.add_argument("--repeats", type=int, default=None, help="default 5 (--quick: 1)")
    ap.add_argument("--scenario", default=SCENARIO)
    ap.add_argument("--markdown", action="store_true", help="also print the tables as Markdown")
    ap.add_argument("--instructions", action="store_true",
                    help="count the stepping loop's instructions a tick under callgrind instead (needs valgrind)")
    ap.add_argument("--codec", action="store_true",
                    help="time the MAVLink codec against pymavlink for the rig's messages instead")
    ap.add_argument("--setup-instructions", action="store_true",
                    help="count the set-up and close instead: the whole run's instructions less its loop's, in a "
                         "second run of the process (callgrind, needs valgrind)")
    ap.add_argument("--counted", choices=["loop", "warm loop", "warm run"], help=argparse.SUPPRESS)  # (callgrind)
    return ap.parse_args()


def main() -> int:
    a = _arguments()
    if a.codec:
        codec_figures(a.repeats or 5)
        return 0
    if a.counted:
        counted(a.scenario, a.counted)
        return 0
    if a.instructions or a.setup_instructions:
        return instructions(a.scenario, setup=a.setup_instructions)
    repeats = a.repeats or (1 if a.quick else 5)
    console.print(f"[bold]bench_x3d[/] {machine()}")
    hover(a.scenario, True)  # warm: imports, the FMU's first load
    variants = {"no recording": (False, False), "with recording": (True, False),
                "with recording, MAVLink over loopback UDP": (True, True)}
    res: dict[str, list[dict]] = {v: [] for v in variants}
    for _ in range(repeats):
        for v, (rec, udp) in variants.items():
            res[v].append(hover(a.scenario, rec, udp=udp))
    rows = []
    for v, rs in res.items():
        rows.append((f"x3d_hover inproc, {v}", spread([r["whole"] for r in rs]) + "x",
                     spread([r["loop"] for r in rs]) + "x", spread([r["cpu"] for r in rs]), rs[0]["samples"]))
    t1 = table(f"x3d_hover in one process, 10 s simulated, median [min-max] of {repeats}",
               ["variant", "whole run (sim s / wall s)", "stepping loop (sim s / wall s)", "CPU µs / tick", "samples"],
               rows, caption=f"{res['with recording'][0]['steps']} ticks; target (issue 8): whole run with recording "
                             f"≥ 100x. {load_line()}")
    show(t1)
    t3 = setup_close_table(a.scenario, res["with recording"], max(1, min(repeats, 3)))
    show(t3)
    parts = {False: [], True: []}
    for _ in range(max(1, min(repeats, 3))):
        for rec in (False, True):
            p: dict = {}
            hover(a.scenario, rec, p)
            parts[rec].append(p)
    for rec in (False, True):
        for p in parts[rec]:
            hover(a.scenario, rec, p, inner=True)
    med = {rec: {k: median(p.get(k, 0.0) for p in ps) for k in ps[-1]} for rec, ps in parts.items()}
    keys = [k for k in med[True] if k != "loop" and k not in INNER] + [k for k in INNER if k in med[True]]
    rows = [(k, f"{med[False].get(k, 0.0):.1f}" if k in med[False] else "-", f"{med[True][k]:.1f}") for k in keys]
    for rec in (False, True):
        med[rec]["rest"] = med[rec]["loop"] - sum(v for k, v in med[rec].items() if k != "loop" and k not in INNER)
    rows.append(("engine (schedule, watchdog, the rest)", f"{med[False]['rest']:.1f}", f"{med[True]['rest']:.1f}"))
    rows.append(("= stepping loop per tick (wall)", f"{med[False]['loop']:.1f}", f"{med[True]['loop']:.1f}"))
    t2 = table(f"Where an x3d_hover tick goes (µs per 5 ms tick, wall, median of {len(parts[True])}; node steps include "
               "publishing their samples)", ["part", "no recording", "recording"], rows, caption=load_line())
    show(t2)
    if a.markdown:
        print(markdown(t1))
        print()
        print(markdown(t3))
        print()
        print(markdown(t2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
