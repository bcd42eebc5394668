"""Virtual-time speed of the CAN slice (``scenarios/motor_speed_pid.yaml``) against a bare Python loop.

    python bench/bench_slice.py [--quick] [--repeats 5] [--scenario scenarios/motor_speed_pid.yaml] [--inproc]

Rows (per 1 ms simulated step; the slice steps 4 nodes and the timeline at 1 kHz):

* **bare loop**: the slice's arithmetic with no framework and no CAN, written out below: the DC motor's
  exact ZOH update (the same ``expm`` transition matrix), the quadrature count with slip, count noise
  (the same numpy generator and seed, drawn a block at a time as the ECU draws them) and wrap-around, the
  DBC's 1 mV quantisation of the command, the encoder unwrapping and filtered differentiation, the PID with derivative filter, limits and
  back-calculation anti-windup, with the slice's sampled-data delays (every value read at step t was
  written at step t-1). The setpoint is the scenario's profile, evaluated once before the loop.
* **bare + cantools**: the same, with the two frames really encoded and decoded by cantools
  (EncoderFeedback: strict encode in the motor, decode in the bridge; MotorCommand: range check +
  ``strict=False`` encode in the bridge, decode in the motor) -- exactly what the nodes call.
* **bare + cantools + python-can**: the same frames also wrapped in ``can.Message`` and sent/received on
  the slice's in-process virtual bus (``hil.drivers.can.virtual.VirtualBus``, python-can's ``virtual``).
* **bare + cantools + python-can + wire timing** (when the scenario's bus has a ``bitrate``, as the slice's
  has: then hil runs the emulated medium, ``hil.drivers.can.medium``): the same, and each frame's time on
  the wire as the medium gives it for this traffic -- its bits with stuff bits (``hil.drivers.can.wire``),
  both frames of a step contending at its start, the lower ID first, each stamped with the end of its last
  bit, and the speed differentiated over the feedback frames' stamps. The rows above compute the slice on
  an ideal bus, and end on hil's trajectory on an ideal bus; this one ends on the scenario's.
* **hil inproc** (no recording: ``out_dir=None``; with recording: MCAP + checks' input; and without recording
  on an ideal bus, ``bitrate`` removed, the work of the three rows without wire timing), **hil procs**
  (one process per node, coordinated over Zenoh, no recording), **hil procs, 2 process groups** (motor ECU +
  bridge in one process, estimator + PID in another).

The hil rows are the *marginal* cost of a step: each is run for two durations and
``(wall(D2) - wall(D1)) / (steps(D2) - steps(D1))``, so that session opening, node setup, imports (scipy
for ``expm``), process start-up and the end of the run cancel; ``start-up`` is ``wall(D1)`` less D1's
steps at the marginal rate. The bare loops compute the same trajectory as the hil run, checked below:
their last speed estimate and motor angle equal the recorded ones bit for bit.

The targets table (issue 8) divides the hil inproc stepping loop's µs per step by the bare + cantools +
python-can loop's (the issue's targets), and by the loop that does the same work (wire timing, or hil on an
ideal bus), in wall time and in CPU time (``time.thread_time`` of the stepping thread, for the bare
loops too): on this shared machine the CPU ratio is the one other processes disturb less.

``--instructions`` counts instructions instead, under callgrind, the marginal of 2,000 steps: hil's stepping
loop without and with recording, and the protocol loop (without and with the bus's wire timing), so the ratios
of the targets come out the same on a busy host as on a quiet one. They are instruction ratios, not times: hil's
larger code and data take more cycles an instruction (the wall ratios ran ~1.2x above them on 2026-12-25).

The breakdown times every node's ``step`` and every host's ``prepare`` (inputs made visible, CAN frames
synchronised) in one inproc run by wrapping them with ``perf_counter_ns`` (no profiler); the rest of the
marginal step is the runner's loop (schedule, watchdog, CAN frame counting). The "of which" rows time calls
inside those (``CanPort``'s send/sync/receive, the medium, the candump logs, cantools, the DBC codecs generated
per message (``hil.drivers.can.codec``, which the CAN nodes call instead of cantools), the recorder's flush)
in runs of their own, so that their wrappers do not slow the parts above. The cost of a recorded
sample is the difference between the recording and non-recording marginal steps over the samples per step.
"""

from __future__ import annotations

import argparse
import functools
import math
import os
import re
import subprocess
import sys
import tempfile
import time
import zlib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import ROOT, LoopCpu, LoopTimer, console, load_line, machine, markdown, median, show, spread, table, timed  # noqa: E402

import numpy as np  # noqa: E402

from hil.runner.run import run  # noqa: E402
from hil.scenario.loader import load  # noqa: E402
from hil.time.duration import to_ns  # noqa: E402

STEP_NS = 1_000_000
TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------------------------------
# The bare loops
# --------------------------------------------------------------------------------------------------
class Setup:
    """The slice's constants, read from the scenario (so that the bare loop computes the same system)."""

    def __init__(self, loaded, n: int):
        from scipy.linalg import expm

        from hil.scenario.timeline import build_profiles

        np_ = loaded.node_params
        self.m, self.enc, self.pid = np_["motor"], np_["speed"], np_["pid"]
        self.seed = loaded.scenario.seed
        m = self.m
        a = np.zeros((5, 5))
        a[0, 0], a[0, 1], a[0, 3] = -m.R / m.L, -m.Ke / m.L, 1.0 / m.L
        a[1, 0], a[1, 1], a[1, 4] = m.Kt / m.J, -m.b / m.J, -1.0 / m.J
        a[2, 1] = 1.0
        e = expm(a * (STEP_NS / 1e9))
        self.phi = tuple(tuple(float(x) for x in row) for row in e[:3])
        prof = build_profiles(loaded.scenario)["speed_ref"]
        self.ref = [float(prof.at(k * STEP_NS)[0]) for k in range(n)]
        self.n = n

    def normal(self):
        """The motor ECU's count noise: ``rng.normal(loc, scale)`` bit for bit, from standard normal draws
        taken a block at a time, as the ECU takes them (``hil.drivers.can.motor_encoder.NOISE_BLOCK``)."""
        from hil.drivers.can.motor_encoder import NOISE_BLOCK

        rng, z = np.random.default_rng([self.seed, zlib.crc32(b"motor")]), []

        def normal(loc: float, scale: float) -> float:
            if not z:
                z.extend(reversed(rng.standard_normal(NOISE_BLOCK).tolist()))
            return loc + scale * z.pop()

        return normal


def bare_arith(s: Setup) -> tuple[float, float]:
    """The slice without framework and without CAN. Returns (last speed estimate, last motor angle)."""
    (a00, a01, _, b00, b01), (a10, a11, _, b10, b11), (a20, a21, _, b20, b21) = s.phi
    m, enc, p = s.m, s.enc, s.pid
    tl, supply, cpr, keep, noise = m.load_torque, m.supply_voltage, m.counts_per_rev, 1.0 - m.slip, m.noise_counts
    timeout = to_ns(m.command_timeout)
    normal = s.normal()
    n_enc = enc.counts_per_rev
    half, rad_per_count, tau_s = n_enc // 2, TWO_PI / n_enc, to_ns(enc.filter_tau) / 1e9
    kp, ki, kd, bias, u_min, u_max = p.kp, p.ki, p.kd, p.bias, p.u_min, p.u_max
    dtau = to_ns(p.derivative_tau) / 1e9
    kaw = p.kaw if p.kaw is not None else (ki / kp if kp else 0.0)
    ref = s.ref
    floor, exp = math.floor, math.exp
    # motor state
    i = w = th = th_enc = voltage = command = 0.0
    last_cmd, fault, counter = 0, False, 0
    # what is on the wires (written at step t, read at t+1)
    fb = None  # (count, fault, counter) frame from the motor
    cmd = None  # quantised voltage frame from the bridge (Enable is always 1)
    count_sig = u_sig = speed_sig = ref_sig = None
    # encoder-speed state
    raw_prev = None
    unwrapped, angle, angle_prev, t_prev, speed = 0, 0.0, 0.0, None, 0.0
    # PID state
    integral, y_f, d_f, last_t = 0.0, None, 0.0, None
    for k in range(s.n):
        t = k * STEP_NS
        fb_in, cmd_in, count_in, u_in, speed_in, ref_in = fb, cmd, count_sig, u_sig, speed_sig, ref_sig
        # timeline
        ref_sig = ref[k]
        # motor: integrate over the last period at the applied voltage, take the command, send the count
        if k:
            i, w, th_new = (a00 * i + a01 * w + b00 * voltage + b01 * tl,
                            a10 * i + a11 * w + b10 * voltage + b11 * tl,
                            th + a20 * i + a21 * w + b20 * voltage + b21 * tl)
            th_enc += (th_new - th) * keep
            th = th_new
        if cmd_in is not None:
            command = min(max(cmd_in, -supply), supply)
            last_cmd = t
        if timeout > 0 and t - last_cmd > timeout:
            fault, voltage = True, 0.0
        else:
            fault, voltage = False, command
        c = floor(th_enc * cpr / TWO_PI)
        if noise > 0.0:
            c += int(round(normal(0.0, noise)))
        fb = (c % cpr, fault, counter)
        counter = (counter + 1) & 0xF
        # bridge: feedback frame -> Count signal; u -> command frame (DBC scaling 0.001 V, as cantools rounds)
        count_sig = float(fb_in[0]) if fb_in is not None else None
        v = u_in if u_in is not None else 0.0
        q, r = divmod(v, 0.001)
        cmd = round(q if r == 0 else v / 0.001) * 0.001
        # encoder speed
        if count_in is not None:
            raw = int(round(count_in)) % n_enc
            if raw_prev is None:
                unwrapped = raw
            else:
                unwrapped += (raw - raw_prev + half) % n_enc - half
            raw_prev = raw
            angle = unwrapped * rad_per_count
            if t_prev is not None and t > t_prev:
                dt = (t - t_prev) / 1e9
                raw_speed = (angle - angle_prev) / dt
                if tau_s > 0.0:
                    speed += (1.0 - exp(-dt / tau_s)) * (raw_speed - speed)
                else:
                    speed = raw_speed
            angle_prev, t_prev = angle, t
        if raw_prev is not None:
            speed_sig = speed
        # PID
        if ref_in is not None and speed_in is not None:
            e = ref_in - speed_in
            dt = (t - last_t) / 1e9 if last_t is not None else 0.0
            last_t = t
            if dt > 0 and y_f is not None:
                alpha = dt / (dtau + dt) if dtau > 0 else 1.0
                y_new = y_f + alpha * (speed_in - y_f)
                d_f = (y_new - y_f) / dt
                y_f = y_new
            elif y_f is None:
                y_f = speed_in
            raw_u = kp * e + integral - kd * d_f + bias
            u = min(max(raw_u, u_min), u_max)
            integral += dt * (ki * e + kaw * (u - raw_u))
            u_sig = u
    return speed_sig, th


def bare_can(s: Setup, bus: bool = False, bitrate: int | None = None) -> tuple[float, float]:
    """``bare_arith`` with the two frames encoded/decoded by cantools (and, with ``bus``, sent over python-can).

    ``bitrate`` (with ``bus``): the wire timing of the scenario's emulated bus as well, as the medium decides
    it for this traffic -- each frame's bits (stuff bits included: ``hil.drivers.can.wire``), both frames of a
    step contending at its start, the lower ID first, each stamped with the end of its last bit; the speed
    estimate differentiates over the feedback frames' stamps (the scenario's ``stamped: true``)."""
    import can

    from hil.drivers.can.dbc import MOTOR_DBC, load as load_dbc
    from hil.drivers.can.virtual import VirtualBus
    from hil.drivers.can.wire import message_bits, wire_ns

    db = load_dbc(MOTOR_DBC)
    fb_msg, cmd_msg = db.get_message_by_name("EncoderFeedback"), db.get_message_by_name("MotorCommand")
    fb_encode, fb_decode, cmd_encode, cmd_decode = fb_msg.encode, fb_msg.decode, cmd_msg.encode, cmd_msg.decode
    fb_id, cmd_id = fb_msg.frame_id, cmd_msg.frame_id
    v_lo, v_hi = cmd_msg.get_signal_by_name("Voltage").minimum, cmd_msg.get_signal_by_name("Voltage").maximum
    wire = bitrate is not None
    if wire and not (bus and cmd_id < fb_id):
        raise ValueError("wire timing needs the bus, and the command winning arbitration (its ID is lower)")
    if bus:
        channel = f"bench-slice-{os.getpid()}"
        motor_bus = VirtualBus(channel=channel, preserve_timestamps=wire)
        bridge_bus = VirtualBus(channel=channel, preserve_timestamps=wire)
        motor_rx, bridge_rx = motor_bus.recv_nowait, bridge_bus.recv_nowait
        Message = can.Message

    (a00, a01, _, b00, b01), (a10, a11, _, b10, b11), (a20, a21, _, b20, b21) = s.phi
    m, enc, p = s.m, s.enc, s.pid
    tl, supply, cpr, keep, noise = m.load_torque, m.supply_voltage, m.counts_per_rev, 1.0 - m.slip, m.noise_counts
    timeout = to_ns(m.command_timeout)
    normal = s.normal()
    n_enc = enc.counts_per_rev
    half, rad_per_count, tau_s = n_enc // 2, TWO_PI / n_enc, to_ns(enc.filter_tau) / 1e9
    kp, ki, kd, bias, u_min, u_max = p.kp, p.ki, p.kd, p.bias, p.u_min, p.u_max
    dtau = to_ns(p.derivative_tau) / 1e9
    kaw = p.kaw if p.kaw is not None else (ki / kp if kp else 0.0)
    ref = s.ref
    floor, exp = math.floor, math.exp
    i = w = th = th_enc = voltage = command = 0.0
    last_cmd, fault, counter = 0, False, 0
    fb = cmd = None  # frame payloads (bytes) written at step t, read at t+1
    count_sig = u_sig = speed_sig = ref_sig = None
    fb_stamp = stamp_sig = None  # (wire) the feedback frame's end on the wire, s; the bridge's stamp signal
    ns_of: dict = {}  # (wire) frame bits -> ns on the wire (a few distinct lengths)
    raw_prev = None
    unwrapped, angle, angle_prev, t_prev, speed = 0, 0.0, 0.0, None, 0.0
    integral, y_f, d_f, last_t = 0.0, None, 0.0, None
    try:
        for k in range(s.n):
            t = k * STEP_NS
            if bus:  # what the other side sent last step
                f = bridge_rx()
                fb_in = f.data if f is not None else None
                fb_stamp = f.timestamp if f is not None else None
                f = motor_rx()
                cmd_in = f.data if f is not None else None
            else:
                fb_in, cmd_in = fb, cmd
            count_in, u_in, speed_in, ref_in, stamp_in = count_sig, u_sig, speed_sig, ref_sig, stamp_sig
            ref_sig = ref[k]
            # motor
            if k:
                i, w, th_new = (a00 * i + a01 * w + b00 * voltage + b01 * tl,
                                a10 * i + a11 * w + b10 * voltage + b11 * tl,
                                th + a20 * i + a21 * w + b20 * voltage + b21 * tl)
                th_enc += (th_new - th) * keep
                th = th_new
            if cmd_in is not None:
                values = cmd_decode(cmd_in, decode_choices=False)
                vv = float(values["Voltage"]) if int(values.get("Enable", 1)) else 0.0
                command = min(max(vv, -supply), supply)
                last_cmd = t
            if timeout > 0 and t - last_cmd > timeout:
                fault, voltage = True, 0.0
            else:
                fault, voltage = False, command
            c = floor(th_enc * cpr / TWO_PI)
            if noise > 0.0:
                c += int(round(normal(0.0, noise)))
            fb = fb_encode({"Count": c % cpr, "Fault": int(fault), "Counter": counter}, strict=True)
            counter = (counter + 1) & 0xF
            if bus:
                fb_frame = Message(arbitration_id=fb_id, is_extended_id=False, data=fb, check=False)
                if not wire:
                    motor_bus.send(fb_frame)
            # bridge
            if fb_in is not None:
                count_sig = float(fb_decode(fb_in, decode_choices=False)["Count"])
                stamp_sig = fb_stamp
            v = u_in if u_in is not None else 0.0
            if not (v_lo <= v <= v_hi):
                raise ValueError("out of range")
            cmd = cmd_encode({"Voltage": v, "Enable": 1.0}, strict=False)
            if bus:
                cmd_frame = Message(arbitration_id=cmd_id, is_extended_id=False, data=cmd, check=False)
                if wire:  # both contend at t on an idle bus; the command (lower ID) goes first
                    bits = message_bits(cmd_frame)
                    ns = ns_of.get(bits)
                    if ns is None:
                        ns = ns_of[bits] = wire_ns(bits, bitrate)
                    cmd_end = t + ns
                    bits = message_bits(fb_frame)
                    ns = ns_of.get(bits)
                    if ns is None:
                        ns = ns_of[bits] = wire_ns(bits, bitrate)
                    fb_end = cmd_end + ns
                    if fb_end > t + STEP_NS:
                        raise ValueError("the two frames do not fit in a step: the bus would queue them")
                    cmd_frame.timestamp, fb_frame.timestamp = cmd_end / 1e9, fb_end / 1e9
                    motor_bus.send(fb_frame)
                bridge_bus.send(cmd_frame)
            # encoder speed
            if count_in is not None:  # measured at its frame's stamp on a wire, at the step on an ideal bus
                t_meas = round(stamp_in * 1e9) if wire else t
                raw = int(round(count_in)) % n_enc
                if raw_prev is None:
                    unwrapped = raw
                else:
                    unwrapped += (raw - raw_prev + half) % n_enc - half
                raw_prev = raw
                angle = unwrapped * rad_per_count
                if t_prev is not None and t_meas > t_prev:
                    dt = (t_meas - t_prev) / 1e9
                    raw_speed = (angle - angle_prev) / dt
                    if tau_s > 0.0:
                        speed += (1.0 - exp(-dt / tau_s)) * (raw_speed - speed)
                    else:
                        speed = raw_speed
                angle_prev, t_prev = angle, t_meas
            if raw_prev is not None:
                speed_sig = speed
            # PID
            if ref_in is not None and speed_in is not None:
                e = ref_in - speed_in
                dt = (t - last_t) / 1e9 if last_t is not None else 0.0
                last_t = t
                if dt > 0 and y_f is not None:
                    alpha = dt / (dtau + dt) if dtau > 0 else 1.0
                    y_new = y_f + alpha * (speed_in - y_f)
                    d_f = (y_new - y_f) / dt
                    y_f = y_new
                elif y_f is None:
                    y_f = speed_in
                raw_u = kp * e + integral - kd * d_f + bias
                u = min(max(raw_u, u_min), u_max)
                integral += dt * (ki * e + kaw * (u - raw_u))
                u_sig = u
    finally:
        if bus:
            motor_bus.shutdown()
            bridge_bus.shutdown()
    return speed_sig, th


# --------------------------------------------------------------------------------------------------
# hil runs
# --------------------------------------------------------------------------------------------------
#: Two process groups for the procs layout: the motor ECU with its bridge, the estimator with the PID.
GROUPS = ["rig.nodes.motor.process=ecu", "rig.nodes.bridge.process=ecu", "rig.nodes.speed.process=ctl",
          "rig.nodes.pid.process=ctl"]


#: The slice on an ideal emulated bus (no bitrate: no medium, every frame arrives at the next step).
IDEAL = ["rig.devices.can0.bitrate=null"]


def hil_run(path: str, seconds: float, layout: str, record: bool, overrides: list[str] = ()):
    """One run; returns (RunResult, (last speed, last motor angle) from the recording or None, loop seconds).
    ``layout`` "groups": procs with the two process groups of ``GROUPS``."""
    groups = layout == "groups"
    layout = "procs" if groups else layout
    loaded = load(path, overrides=[f"duration={seconds * 1000:g}ms"] + (GROUPS if groups else []) + list(overrides))
    with tempfile.TemporaryDirectory(prefix="bench_slice_") as d, LoopTimer() as lt, LoopCpu() as ct:
        r = run(loaded, layout=layout, out_dir=d if record else None, reports=False)
        if r.error:
            raise RuntimeError(f"{layout} run failed: {r.error}")
        last = None
        if record:
            from hil.record.reader import RecordingSignals

            store = RecordingSignals.from_file(r.recording)
            last = (float(store.series("speed/speed")[1][-1]), float(store.series("motor/theta")[1][-1]))
    r.loop_cpu_s = ct.seconds  # (the stepping loop's CPU time in this thread; inproc only)
    return r, last, lt.seconds


def marginal(path: str, layout: str, record: bool, d1: float, d2: float, repeats: int,
             overrides: list[str] = ()) -> dict:
    """Per repeat, runs of d1 and d2 simulated seconds: µs per step of the stepping loop (the d2 run), the
    marginal µs per step ``(wall(d2) - wall(d1)) / (steps(d2) - steps(d1))`` as a cross-check, start-up and
    shut-down (wall - loop of the d2 run) and the whole-run speed of the d2 run."""
    loop, per_step, startup, whole, cpu = [], [], [], [], []
    steps = samples = 0
    for _ in range(repeats):
        r1, _, _ = hil_run(path, d1, layout, record, overrides)
        r2, _, l2 = hil_run(path, d2, layout, record, overrides)
        loop.append(l2 / r2.steps * 1e6)
        cpu.append(r2.loop_cpu_s / r2.steps * 1e6)
        per_step.append((r2.wall_s - r1.wall_s) / (r2.steps - r1.steps) * 1e6)
        startup.append(r2.wall_s - l2)
        whole.append(r2.speed)
        steps, samples = r2.steps, r2.samples
    return {"loop": loop, "us": per_step, "startup": startup, "whole": whole, "steps": steps, "samples": samples,
            "cpu": cpu}


def _extend(into: dict, name: str, part: dict) -> None:
    """Add one repeat of :func:`marginal` (``part``) to the repeats kept under ``name``."""
    have = into.setdefault(name, {k: [] if isinstance(v, list) else v for k, v in part.items()})
    for k, v in part.items():
        if isinstance(v, list):
            have[k] += v
        else:
            have[k] = v


#: The "of which" row of the DBC codecs generated per message (hil.drivers.can.codec; their encode and decode are
#: the instance's own functions, so ``instrumented`` wraps them as each codec is made).
CODEC_ROW = "of which generated DBC codecs' encode + decode"


def inner_calls() -> dict[str, list[tuple[type, str]]]:
    """The calls inside the node steps and syncs that the "of which" rows time (in runs of their own: their
    wrappers would slow the parts timed around them). The CanPort row holds the medium and log rows."""
    from cantools.database.can.message import Message

    from hil.drivers.can.logs import CandumpLogWriter
    from hil.drivers.can.medium import Medium
    from hil.drivers.can.port import CanPort
    from hil.record.writer import Recorder

    return {"of which CanPort send, sync, receive (their bus, medium and logs inside)":
            [(CanPort, "send"), (CanPort, "sync"), (CanPort, "receive")],
            "of which the medium (frames added, the wire decided)":
            [(Medium, "add"), (Medium, "_advance_faults"), (Medium, "_advance_plain")],
            "of which candump logs (CandumpLogWriter)": [(CandumpLogWriter, "on_message_received")],
            "of which cantools encode + decode": [(Message, "encode"), (Message, "decode")],
            CODEC_ROW: [],  # (the generated codecs' functions are per instance: see instrumented)
            "of which recorder flush (chunks written)": [(Recorder, "flush")]}


def _time_codecs(wrap):
    """Every generated codec made from now on has its encode and decode timed in :data:`CODEC_ROW` (they are the
    instance's own functions, bound at the nodes' setup); returns the undo."""
    from hil.drivers.can.codec import Codec

    made = Codec.__init__

    def codec_init(self, message):
        made(self, message)
        self.encode, self.decode = wrap(CODEC_ROW, self.encode), wrap(CODEC_ROW, self.decode)

    Codec.__init__ = codec_init
    return lambda: setattr(Codec, "__init__", made)


def instrumented(path: str, seconds: float, record: bool, inner: bool = False) -> dict[str, float]:
    """µs per 1 ms step in each node's ``step``, in all hosts' ``prepare`` and in the whole virtual-time loop
    (``Engine.run_until``, which excludes build, start and stop), from one inproc run with perf_counter_ns timers;
    with ``inner``, in the calls of :func:`inner_calls` instead."""
    from hil.engine.loop import Engine
    from hil.runner.run import InprocExecutor

    acc: dict[str, list[int]] = {}
    orig_build, orig_loop = InprocExecutor.build, Engine.run_until

    def wrap(key, f):
        return timed(acc, key, f)

    if inner:
        # (a method may be inherited, CanPort's send and sync from hil.exchange.DeviceHandle: restored by deleting)
        originals = []
        for key, calls in inner_calls().items():
            for cls, name in calls:
                original = cls.__dict__.get(name)
                try:
                    setattr(cls, name, wrap(key, getattr(cls, name)))
                except TypeError:  # an extension type (the compiled medium, drivers/can/medium.pxd): not timed
                    continue
                originals.append((cls, name, original))
        restore = _time_codecs(wrap)
        try:
            r, _, _ = hil_run(path, seconds, "inproc", record)
        finally:
            restore()
            for cls, name, f in originals:
                if f is None:
                    delattr(cls, name)
                else:
                    setattr(cls, name, f)
        return {k: v[0] / 1e3 / r.steps for k, v in acc.items()}

    def build(self):
        orig_build(self)
        for h in self.engine.hosts:
            h.node.step = wrap(f"{h.name}.step", h.node.step)
            h.prepare = wrap("prepare", h.prepare)

    def loop(self, *args):
        wrap("loop", lambda: orig_loop(self, *args))()

    InprocExecutor.build, Engine.run_until = build, loop
    try:
        r, _, _ = hil_run(path, seconds, "inproc", record)
    finally:
        InprocExecutor.build, Engine.run_until = orig_build, orig_loop
    out = {k: v[0] / 1e3 / r.steps for k, v in acc.items()}
    out["samples_per_step"] = r.samples / r.steps
    return out


def time_bare(fn, s: Setup, repeats: int, cpu: list[float] | None = None) -> list[float]:
    """µs per step, wall (and CPU, appended to ``cpu``)."""
    out = []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.thread_time()
        fn(s)
        out.append((time.perf_counter() - t0) / s.n * 1e6)
        if cpu is not None:
            cpu.append((time.thread_time() - c0) / s.n * 1e6)
    return out


def counted(path: str, seconds: float, record: bool) -> None:
    """(Under callgrind.) One inproc run whose stepping loop runs inside ``functools.reduce`` (the collected
    part); the watchdog's patience is stretched, Valgrind running the nodes' set-up some 50x slower."""
    from hil.engine import watchdog
    from hil.engine.loop import Engine

    orig_loop, orig_dog = Engine.run_until, watchdog.Watchdog.__init__
    Engine.run_until = lambda self, *args: functools.reduce(lambda _a, _b: orig_loop(self, *args), [0, 1])
    watchdog.Watchdog.__init__ = lambda self, timeout_s: orig_dog(self, timeout_s * 100)
    try:
        r, _, _ = hil_run(path, seconds, "inproc", record)
    finally:
        Engine.run_until, watchdog.Watchdog.__init__ = orig_loop, orig_dog
    print(f"steps {r.steps}")


def counted_bare(path: str, steps: int, wire: bool) -> None:
    """(Under callgrind.) The protocol loop (bare + cantools + python-can, with the bus's wire timing if ``wire``)
    for ``steps`` steps inside ``functools.reduce`` (the collected part)."""
    loaded = load(path)
    s = Setup(loaded, steps)
    bitrate = (loaded.scenario.rig.devices.get("can0") or {}).get("bitrate") if wire else None
    functools.reduce(lambda _a, _b: bare_can(s, bus=True, bitrate=bitrate), [0, 1])
    print(f"steps {steps}")


def instructions(path: str, record: bool, d1: float = 0.2, d2: float = 2.2, bare: str | None = None) -> float:
    """The stepping loop's instructions a step under callgrind: runs of ``d1`` and ``d2`` simulated seconds,
    the marginal of the extra steps (the set-up inside the loop cancels). ``bare`` ("plain" or "wire"): the
    protocol loop's instead, the same marginal over as many steps."""
    counts = []
    for seconds in (d1, d2):
        with tempfile.TemporaryDirectory(prefix="bench_slice_cg_") as d:
            what = (["--counted-bare", str(round(seconds * 1000))] + (["--wire"] if bare == "wire" else [])
                    if bare else ["--counted", f"{seconds:g}"] + (["--record"] if record else []))
            cmd = ["valgrind", "--tool=callgrind", "--collect-atstart=no", "--toggle-collect=functools_reduce",
                   f"--callgrind-out-file={d}/callgrind.out", sys.executable, __file__, *what, "--scenario", path]
            env = {**os.environ, "PYTHONHASHSEED": "0"}  # (the same dict layouts every run)
            p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        collected = re.search(r"Collected : (\d+)", p.stderr)
        steps = re.search(r"steps (\d+)", p.stdout)
        if p.returncode != 0 or not collected or not steps:
            raise RuntimeError(f"callgrind run failed: {p.stdout[-2000:]} {p.stderr[-2000:]}")
        counts.append((int(collected.group(1)), int(steps.group(1))))
    (n1, s1), (n2, s2) = counts
    return (n2 - n1) / (s2 - s1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="short smoke run")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "motor_speed_pid.yaml"))
    ap.add_argument("--markdown", action="store_true", help="also print the tables as Markdown")
    ap.add_argument("--inproc", action="store_true", help="only the rows in one process (no procs runs)")
    ap.add_argument("--instructions", action="store_true",
                    help="count the inproc stepping loop's instructions a step under callgrind instead (needs valgrind)")
    ap.add_argument("--counted", type=float, help=argparse.SUPPRESS)  # (one run of so many seconds, under callgrind)
    ap.add_argument("--record", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--counted-bare", type=int, help=argparse.SUPPRESS)  # (the protocol loop, so many steps)
    ap.add_argument("--wire", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.counted is not None:
        counted(a.scenario, a.counted, a.record)
        return 0
    if a.counted_bare is not None:
        counted_bare(a.scenario, a.counted_bare, a.wire)
        return 0
    if a.instructions:
        proto = instructions(a.scenario, False, bare="plain")
        wire = instructions(a.scenario, False, bare="wire")
        console.print(f"bare + cantools + python-can: {proto / 1e3:.1f} k instructions a step; with the bus's wire "
                      f"timing {wire / 1e3:.1f} k (callgrind, marginal of 2,000 steps)")
        for record in (False, True):
            n = instructions(a.scenario, record)
            console.print(f"hil inproc, {'recording' if record else 'no recording'}: [bold]{n / 1e3:.1f} k "
                          f"instructions a step[/], {n / proto:.2f}x the protocol loop's, {n / wire:.2f}x with wire "
                          f"timing (callgrind, marginal of 2,000 steps; {load_line()})")
        return 0
    q = a.quick
    repeats = a.repeats or (1 if q else 5)
    d1, d2 = (0.2, 0.6) if q else (1.0, 5.0)
    p1, p2 = (0.1, 0.3) if q else (0.5, 2.0)
    console.print(f"[bold]bench_slice[/] {machine()}")

    loaded = load(a.scenario)
    end_s = to_ns(loaded.scenario.duration) / 1e9

    # 1. The hil run of the scenario as written, recorded: the reference trajectory and the whole-run speed;
    # and on an ideal bus (no medium), the reference of the bare loops without wire timing.
    r_full, last, _ = hil_run(a.scenario, end_s, "inproc", True)
    _, last_ideal, _ = hil_run(a.scenario, end_s, "inproc", True, IDEAL)
    bitrate = (loaded.scenario.rig.devices.get("can0") or {}).get("bitrate")
    wire_row = f"bare + cantools + python-can + wire timing ({bitrate} bit/s)"
    s_check = Setup(loaded, r_full.steps)
    check = {"bare loop": bare_arith(s_check), "bare + cantools": bare_can(s_check),
             "bare + cantools + python-can": bare_can(s_check, bus=True)}
    same = {k: "yes" if v == last else "ideal bus: yes" if v == last_ideal else "NO" for k, v in check.items()}
    if bitrate:
        same[wire_row] = "yes" if bare_can(s_check, bus=True, bitrate=bitrate) == last else "NO"

    # 2. Bare loops, timed over a longer stretch (the profile holds its last value).
    nb = 5_000 if q else 20_000
    s = Setup(loaded, nb)
    fns = {"bare loop": bare_arith, "bare + cantools": bare_can,
           "bare + cantools + python-can": lambda s: bare_can(s, bus=True)}
    if bitrate:
        fns[wire_row] = lambda s: bare_can(s, bus=True, bitrate=bitrate)
    bare = {k: [] for k in fns}
    bare_cpu = {k: [] for k in fns}
    variants = {"hil inproc, no recording": ("inproc", False, ()), "hil inproc, recording": ("inproc", True, ())}
    if bitrate:
        variants["hil inproc, ideal bus (no bitrate), no recording"] = ("inproc", False, IDEAL)
    hil: dict[str, dict] = {}
    # Rounds, each the bare loops then (in the first ``repeats``) one hil run pair of each variant: a slow phase of
    # the host (it moves ~2x) then hits both sides of a round's ratio, which 3b reports round by round.
    for i in range(max(5, repeats)):
        for k, f in fns.items():
            bare[k] += time_bare(f, s, 1, bare_cpu[k])
        if i < repeats:
            for name, (layout, record, overrides) in variants.items():
                _extend(hil, name, marginal(a.scenario, layout, record, d1, d2, 1, overrides))
    if not a.inproc:
        console.print(f"[dim]inproc done ({load_line()}); procs ...[/]")
        hil["hil procs, no recording"] = marginal(a.scenario, "procs", False, p1, p2, max(1, min(repeats, 3)))
        hil["hil procs, 2 process groups, no recording"] = marginal(a.scenario, "groups", False, p1, p2,
                                                                  max(1, min(repeats, 3)))

    base = median(bare["bare loop"])
    proto = median(bare["bare + cantools + python-can"])
    rows = []
    for name, xs in bare.items():
        mu = median(xs)
        rows.append((name, spread(xs, "{:.2f}"), f"{1e3 / mu:,.0f}x", "-", "-", "-", f"{mu / base:.2f}x",
                     f"{mu / proto:.2f}x", same[name]))
    for name, h in hil.items():
        mu = median(h["loop"])
        rows.append((name, spread(h["loop"]), f"{1e3 / mu:,.1f}x", spread(h["us"]), spread(h["startup"], "{:.2f}"),
                     spread(h["whole"], "{:.1f}") + "x", f"{mu / base:.0f}x", f"{mu / proto:.2f}x",
                     "yes" if name == "hil inproc, recording" and last is not None else "-"))
    # (the reference trajectories: the recorded runs above, on the scenario's bus and on an ideal one)
    t1 = table(
        f"Virtual-time speed of the CAN slice ({loaded.scenario.name}, 1 kHz, 4 nodes + timeline); median [min-max] of {repeats}",
        ["variant", "µs / step", "speed (sim s / wall s, stepping)", "µs / step, marginal of 2 durations",
         "start-up + shut-down s", "whole run speed", "vs bare loop", "vs bare + cantools + python-can",
         "same trajectory"],
        rows,
        caption=f"hil rows: 'µs / step' = wall time of the executor's stepping loop / steps, in runs of {d2:g} s "
                f"(procs {p2:g} s); the marginal column = (wall({d2:g} s) - wall({d1:g} s)) / extra steps "
                f"(procs {p2:g} s and {p1:g} s); start-up + shut-down = wall - loop; whole run speed = sim s / wall s "
                f"of the longer run. Bare loops: {nb} steps. 'same trajectory': last speed estimate and motor angle "
                f"equal to the recorded hil run's bit for bit ({last[0]:.6f} rad/s, {last[1]:.6f} rad).",
    )
    show(t1)

    # 3b. The targets: hil inproc against the protocol's own loop, wall and CPU, in this run.
    rows = []
    pairs = [("hil inproc, no recording", "bare + cantools + python-can", 1.5),
             ("hil inproc, recording", "bare + cantools + python-can", 2.0)]
    if bitrate:  # the same work on both sides: the wire timing in the bare loop, or no medium in hil
        pairs += [("hil inproc, no recording", wire_row, 1.5), ("hil inproc, recording", wire_row, 2.0),
                  ("hil inproc, ideal bus (no bitrate), no recording", "bare + cantools + python-can", 1.5)]
    for name, ref, target in pairs:
        wall = median(hil[name]["loop"]) / median(bare[ref])
        cpu = median(hil[name]["cpu"]) / median(bare_cpu[ref])
        rounds = [h / b for h, b in zip(hil[name]["loop"], bare[ref])]  # (the same round's runs)
        held = sum(r <= target for r in rounds)
        rows.append((f"{name} / {ref}", f"{wall:.2f}x", spread(rounds, "{:.2f}") + "x", f"{held} of {len(rounds)}",
                     f"{cpu:.2f}x", f"≤ {target:g}",
                     f"{'met' if wall <= target else 'missed'} / {'met' if cpu <= target else 'missed'}"))
    t_targets = table("Against the targets (issue 8): the stepping loop per step over the protocol loop's, this run",
                      ["ratio", "wall time", "wall, round by round", "rounds within the target",
                       "CPU time (this thread)", "target", "status (wall / CPU)"], rows,
                      caption=f"The issue's targets are the first two rows. CPU µs per step: bare + cantools + python-can "
                              f"{median(bare_cpu['bare + cantools + python-can']):.2f}"
                              + (f", with wire timing {median(bare_cpu[wire_row]):.2f}" if bitrate else "")
                              + ", hil inproc "
                              f"{median(hil['hil inproc, no recording']['cpu']):.1f} (no recording), "
                              f"{median(hil['hil inproc, recording']['cpu']):.1f} (recording).")
    show(t_targets)

    # 4. Breakdown: instrumented runs, alternately without and with recording, medians.
    runs = {False: [], True: []}
    for _ in range(max(1, min(repeats, 3))):
        for rec in (False, True):
            runs[rec].append(instrumented(a.scenario, d2, rec))
    parts = {rec: {k: median(p[k] for p in rs) for k in rs[0]} for rec, rs in runs.items()}
    norec, rec = parts[False], parts[True]
    inner = {False: [], True: []}
    for _ in range(max(1, min(repeats, 3))):
        for r in (False, True):
            inner[r].append(instrumented(a.scenario, d2, r, inner=True))
    inner_parts = {r: {k: median(p.get(k, 0.0) for p in rs) for k in inner_calls()} for r, rs in inner.items()}
    sps = rec["samples_per_step"]
    node_keys = [k for k in norec if k.endswith(".step")]
    inside = lambda p: sum(p[k] for k in node_keys) + p["prepare"]  # noqa: E731
    rows = [(k.replace(".step", " step"), f"{norec[k]:.1f}", f"{rec[k]:.1f}") for k in node_keys]
    rows.append(("prepare, all 5 hosts (inputs visible, CAN frames synced)", f"{norec['prepare']:.1f}", f"{rec['prepare']:.1f}"))
    rows.append(("runner loop (schedule, watchdog, frame counts, recorder flush)",
                 f"{norec['loop'] - inside(norec):.1f}", f"{rec['loop'] - inside(rec):.1f}"))
    rows.append(("= whole virtual-time loop per step", f"{norec['loop']:.1f}", f"{rec['loop']:.1f}"))
    for k in inner_calls():
        no, yes = inner_parts[False][k], inner_parts[True][k]
        rows.append((k, f"{no:.1f}" if no else "-", f"{yes:.1f}" if yes else "-"))
    per_sample = (rec["loop"] - norec["loop"]) / sps
    bare_can_us = median(bare["bare + cantools"]) - base
    bare_bus_us = median(bare["bare + cantools + python-can"]) - median(bare["bare + cantools"])
    t2 = table(
        f"Where an inproc step goes (µs per 1 ms step, median of {len(runs[False])} runs of {d2:g} s; node steps include "
        "publishing: message, header, JSON encode, link push, and with recording the recorder's add)",
        ["part", "no recording", "recording"],
        rows,
        caption=f"Recording: {sps:.1f} samples / step, {per_sample:.2f} µs / sample. For scale: the slice's arithmetic "
                f"{base:.2f} µs; cantools encode+decode of both frames +{bare_can_us:.1f} µs; python-can Message + "
                f"virtual bus +{bare_bus_us:.1f} µs. Timers add ~0.1 µs per wrapped call (10 per step). The "
                "'of which' rows are inside the parts above, each timed in runs of its own.",
    )
    show(t2)
    if a.markdown:
        print(markdown(t1))
        print()
        print(markdown(t_targets))
        print()
        print(markdown(t2))
    console.print(f"[dim]{load_line()}[/]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
