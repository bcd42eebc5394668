"""Node type ``can.wheel_encoders``: N emulated wheel encoders on CAN, one frame per wheel (ID 0x100 + n).

Each wheel has a 14-bit magnetic encoder (16,384 counts per revolution, Lu et al. 2021) that sends its own
8-byte frame ``Wheel<n>`` of the DBC (``dbc/wheel_encoders.dbc`` unless ``dbc`` names another with the same
messages): ``Count`` (single-turn angle 0..16383, wrapping in both directions), ``SampleTime`` (the sample time
on the encoder's own clock, 10 us ticks, wrapping every 0.65536 s), ``Sequence`` (0..255), ``Fault`` and
``OnSync``. One CAN ID per wheel, not one frame of all wheels: each wheel's encoder is its own node on
real hardware, the same frame serves three wheels (an omni base) or four (the odometer) or more, a wheel
that fails or drifts does so alone, and 8 bytes hold one wheel's count with its time stamp and sequence
(four 14-bit counts would fill a frame and leave no room for either).

Sample clock (``sample_clock``):

- ``sync`` (default): every encoder samples at the SYNC frame (``Sync``, CANopen COB-ID 0x080, no data;
  the odometry host sends it, e.g. a ``can.bridge`` playing ``OdometryHost`` at the odometry rate) and
  answers with its frame at its next step; all wheels share the sample instant (the SYNC's stamp when it
  falls since the device's previous step, as an emulated sender's does, else the step that received
  it) and the ``Sequence`` (the SYNC's number), which is what the odometry equations assume.
- ``free``: each encoder samples on its own oscillator every ``sample_period`` of its local time; the
  oscillator runs ``drift_ppm`` fast (per wheel), so the wheels' sample instants drift apart and the
  receiver sees the skew.

A sample is the wheel angle at its instant, linear through the plant's last two samples (the plant's
sample of a step is visible only after that step, so the newest is up to one plant period old).

Inputs: the plant's wheel angles ``phi_1 .. phi_N`` [rad] (``input: angle``, e.g. the odometer_deck FMU)
or wheel speeds ``omega_1 .. omega_N`` [rad/s] (``input: speed``, integrated with the speed held over
each step, as an FMU holds its inputs). Errors, per wheel (a number for all wheels or a list), drawn from
the scenario seed where random:

- ``radius_error`` ε: the odometry's nominal radius overstates the wheel's true rolling radius by the
  fraction ε (R_nominal = R_true (1 + ε)), so the wheel turns 1 + ε times the nominal angle and an
  odometer on the nominal radius reads every distance 1 + ε times too long; ``radius_error_std`` adds a
  seeded draw per wheel at start.
- ``slip``: the fraction of the wheel's motion the encoder misses (0..1); ``slip_std`` adds a seeded
  random fraction |N(0, std)| per step.
- ``noise_counts``: Gaussian reading noise (std in counts, rounded), seeded, not accumulated.

Outputs on the hil bus: ``angle_<n>`` [rad], the encoder's true angle at each sample it sends (before
quantisation and noise), and ``stats`` (frames sent, SYNCs, frames ignored, and the bus counters).
"""

from __future__ import annotations

import math
from typing import Literal

import can
import numpy as np

from hil.bus.schemas import Record
from hil.drivers.can import dbc as dbcs
from hil.drivers.can.port import CanPort
from hil.node import Node, NodeError, Params
from hil.time import Duration
from hil.time.duration import to_ns

#: The DBC shipped for this device: ``Sync`` and ``Wheel1`` .. ``Wheel4``.
WHEEL_ENCODERS_DBC = dbcs.builtin()["wheel_encoders"]
SYNC = "Sync"
TWO_PI = 2.0 * math.pi
STAMP_TICK_NS = 10_000  # the SampleTime signal's 10 us tick
STAMP_WRAP = 1 << 16


def per_wheel(value: float | list[float], n: int, what: str) -> list[float]:
    """A per-wheel parameter: one number for every wheel, or one per wheel."""
    if isinstance(value, (int, float)):
        return [float(value)] * n
    if len(value) != n:
        raise ValueError(f"{what}: expected one number or {n} (one per wheel), got {len(value)}")
    return [float(v) for v in value]


class _Wheel:
    """One encoder: its frame, its error parameters, its angle history and its own clock."""

    __slots__ = ("index", "message", "frame_id", "extended", "signals", "eps", "slip", "drift",
                 "angle", "prev_t", "prev_angle", "last_t", "last_angle", "next_local", "seq", "out")

    def __init__(self, index: int, message, out):
        self.index = index
        self.message = message
        self.frame_id = message.frame_id
        self.extended = bool(message.is_extended_frame)
        self.signals = {s.name for s in message.signals}
        self.out = out


class WheelEncoders(Node):
    """N emulated wheel encoders: plant wheel angles (or speeds) in, one CAN frame per wheel and sample out."""

    class Params(Params):
        device: str
        #: DBC with ``Wheel1`` .. ``Wheel<N>`` (and ``Sync`` for the sync clock); default hil's wheel_encoders.dbc.
        dbc: str | None = None
        #: Number of wheels (the shipped DBC has four; a DBC of your own may have more).
        wheels: int = 4
        #: ``angle``: inputs ``phi_<n>`` [rad]; ``speed``: inputs ``omega_<n>`` [rad/s], integrated.
        input: Literal["angle", "speed"] = "angle"
        counts_per_rev: int = 16384
        #: ``sync``: sample on every SYNC frame; ``free``: every ``sample_period`` of each wheel's own clock.
        sample_clock: Literal["sync", "free"] = "sync"
        sample_period: Duration = "5ms"
        #: Free-running clocks: how fast each wheel's oscillator runs [ppm] (one number or one per wheel).
        drift_ppm: float | list[float] = 0.0
        radius_error: float | list[float] = 0.0
        radius_error_std: float = 0.0
        slip: float | list[float] = 0.0
        slip_std: float = 0.0
        noise_counts: float = 0.0
        stats_period: Duration = "100ms"
        #: Also write this device's own candump log (the bridge's log already holds every frame of the bus).
        can_log: bool = False

    period = "1ms"
    device_kind = "can"

    def setup(self) -> None:
        p = self.params
        n = p.wheels
        if n < 1:
            raise ValueError(f"{self.name}: wheels must be at least 1, got {n}")
        if p.counts_per_rev < 2:
            raise ValueError(f"{self.name}: counts_per_rev must be at least 2")
        self._eps = per_wheel(p.radius_error, n, f"{self.name}: radius_error")
        self._slip = per_wheel(p.slip, n, f"{self.name}: slip")
        self._drift = per_wheel(p.drift_ppm, n, f"{self.name}: drift_ppm")
        if any(not 0.0 <= s < 1.0 for s in self._slip):
            raise ValueError(f"{self.name}: slip must be in [0, 1), got {p.slip}")
        if any(e <= -1.0 for e in self._eps):
            raise ValueError(f"{self.name}: radius_error must be above -1, got {p.radius_error}")
        if min(p.radius_error_std, p.slip_std, p.noise_counts) < 0:
            raise ValueError(f"{self.name}: radius_error_std, slip_std and noise_counts must be >= 0")
        self._period_ns = to_ns(p.sample_period)
        if p.sample_clock == "free" and self._period_ns <= 0:
            raise ValueError(f"{self.name}: sample_period must be positive for a free-running clock")
        self.db = dbcs.load(dbcs.resolve(p.dbc, self.ctx) if p.dbc else WHEEL_ENCODERS_DBC)
        by_name = {m.name: m for m in self.db.messages}
        missing = [f"Wheel{i}" for i in range(1, n + 1) if f"Wheel{i}" not in by_name]
        if p.sample_clock == "sync" and SYNC not in by_name:
            missing.append(SYNC)
        if missing:
            raise NodeError(f"{self.name}: the DBC {p.dbc or 'wheel_encoders'} has no message "
                            f"{', '.join(missing)} (it has: {', '.join(sorted(by_name))})")
        self.wheels: list[_Wheel] = []
        for i in range(1, n + 1):
            msg = by_name[f"Wheel{i}"]
            try:
                count = msg.get_signal_by_name("Count")
            except KeyError:
                raise NodeError(f"{self.name}: DBC message Wheel{i} has no Count signal") from None
            if count.maximum is not None and p.counts_per_rev > count.maximum + 1:
                raise ValueError(f"{self.name}: counts_per_rev {p.counts_per_rev} does not fit Wheel{i}.Count "
                                 f"(max {count.maximum})")
            self.wheels.append(_Wheel(i, msg, self.output(f"angle_{i}", unit="rad")))
        self._sync = by_name.get(SYNC)
        prefix, unit = ("phi", "rad") if p.input == "angle" else ("omega", "rad/s")
        self.plant_in = [self.input(f"{prefix}_{i}", unit=unit) for i in range(1, n + 1)]
        self.stats_out = self.output("stats", Record)
        self.stats: dict[str, int] = dict.fromkeys(("sent", "send_errors", "syncs", "ignored"), 0)
        self._stats_period = to_ns(p.stats_period)
        self.port: CanPort = self.device(p.device, "can", log=p.can_log)

    def start(self, t_ns: int) -> None:
        p = self.params
        radius_rng, self._slip_rng, self._noise_rng = self.ctx.rng.spawn(3)
        draws = radius_rng.normal(0.0, p.radius_error_std, len(self.wheels)) if p.radius_error_std > 0 else None
        for k, w in enumerate(self.wheels):
            w.eps = self._eps[k] + (float(draws[k]) if draws is not None else 0.0)
            w.slip = self._slip[k]
            w.drift = self._drift[k] * 1e-6
            w.angle = 0.0  # encoder-side angle (radius error and slip applied) at last_t
            w.prev_t = w.last_t = None
            w.prev_angle = w.last_angle = 0.0
            w.next_local = 0
            w.seq = 0
        self._plant_last: list[float | None] = [None] * len(self.wheels)
        self._speed_t: int | None = None
        self._speed: list[float] = [0.0] * len(self.wheels)
        self._t0 = t_ns
        self._sync_seq = 0
        self._t_prev: int | None = t_ns  # a SYNC from before the start is sampled when it is received
        self._next_stats = t_ns + self._stats_period if self._stats_period > 0 else None

    # -- the wheels' angles ------------------------------------------------------------------------
    def _advance(self, w: _Wheel, t_ns: int, d_plant: float, slip_draw: float) -> None:
        """The plant turned wheel ``w`` by ``d_plant`` up to ``t_ns``: the encoder turns (1 + ε)(1 - slip) of it."""
        w.angle += d_plant * (1.0 + w.eps) * (1.0 - min(w.slip + slip_draw, 1.0))
        w.prev_t, w.prev_angle = w.last_t, w.last_angle
        w.last_t, w.last_angle = t_ns, w.angle

    def _read_plant(self, t_ns: int) -> None:
        p = self.params
        n = len(self.wheels)
        draws = np.abs(self._slip_rng.normal(0.0, p.slip_std, n)) if p.slip_std > 0 else None
        if p.input == "speed":
            if self._speed_t is not None and t_ns > self._speed_t:
                dt = (t_ns - self._speed_t) / 1e9
                for k, w in enumerate(self.wheels):
                    self._advance(w, t_ns, self._speed[k] * dt, float(draws[k]) if draws is not None else 0.0)
            elif self._speed_t is None:
                for w in self.wheels:
                    self._advance(w, t_ns, 0.0, 0.0)
            self._speed_t = t_ns
            for k, port in enumerate(self.plant_in):
                if port.msg is not None:
                    self._speed[k] = port.msg.value
            return
        for k, (w, port) in enumerate(zip(self.wheels, self.plant_in)):
            for header, msg in port.samples:
                last = self._plant_last[k]
                d = 0.0 if last is None else msg.value - last
                self._plant_last[k] = msg.value
                self._advance(w, header.t_ns, d, float(draws[k]) if draws is not None and last is not None else 0.0)

    @staticmethod
    def _angle_at(w: _Wheel, t_ns: int) -> float:
        """The encoder angle at ``t_ns``: linear through the last two plant samples (interpolated between
        them, extrapolated past the newest: the plant's sample of a step is visible only after it)."""
        if w.prev_t is None or w.last_t is None or w.last_t == w.prev_t or t_ns == w.last_t:
            return w.last_angle
        return w.prev_angle + (w.last_angle - w.prev_angle) * (t_ns - w.prev_t) / (w.last_t - w.prev_t)

    # -- frames --------------------------------------------------------------------------------------
    def _send(self, w: _Wheel, t_ns: int, sample_ns: int, local_ns: int, seq: int, on_sync: bool) -> None:
        p = self.params
        angle = self._angle_at(w, sample_ns)
        count = math.floor(angle * p.counts_per_rev / TWO_PI)
        if p.noise_counts > 0.0:
            count += int(round(self._noise_rng.normal(0.0, p.noise_counts)))
        values = {"Count": count % p.counts_per_rev}
        optional = {"SampleTime": (local_ns // STAMP_TICK_NS) % STAMP_WRAP, "Sequence": seq & 0xFF, "Fault": 0,
                    "OnSync": int(on_sync)}
        values.update({k: v for k, v in optional.items() if k in w.signals})
        data = w.message.encode(values, scaling=False, strict=True)
        frame = can.Message(arbitration_id=w.frame_id, is_extended_id=w.extended, data=data, check=False)
        if self.port.send(frame, t_ns):
            self.stats["sent"] += 1
        else:
            self.stats["send_errors"] += 1
        w.out.publish(value=angle)

    def _sync_instant(self, frame: can.Message, t_ns: int) -> int:
        """When the SYNC was on the bus: its stamp (an emulated sender's simulated time) when that falls since
        the previous step, else now (a real adapter stamps frames with its own clock)."""
        stamp_ns = round(frame.timestamp * 1e9)
        return stamp_ns if self._t_prev is not None and self._t_prev <= stamp_ns <= t_ns else t_ns

    def step(self, t_ns: int) -> None:
        p = self.params
        self._read_plant(t_ns)
        syncs = []
        for frame in self.port.receive():
            if (self._sync is not None and frame.arbitration_id == self._sync.frame_id
                    and frame.is_extended_id == bool(self._sync.is_extended_frame)):
                syncs.append(frame)
            elif not frame.is_error_frame:
                self.stats["ignored"] += 1
        if p.sample_clock == "sync":
            for frame in syncs:  # every encoder samples at the SYNC, on the one clock of this device
                self.stats["syncs"] += 1
                sample_ns = self._sync_instant(frame, t_ns)
                for w in self.wheels:
                    self._send(w, t_ns, sample_ns, sample_ns - self._t0, self._sync_seq, True)
                self._sync_seq += 1
        else:
            for w in self.wheels:
                while True:  # the real time at which the wheel's own clock reaches its next sample
                    sample_ns = self._t0 + round(w.next_local / (1.0 + w.drift))
                    if sample_ns > t_ns:
                        break
                    self._send(w, t_ns, sample_ns, w.next_local, w.seq, False)
                    w.seq += 1
                    w.next_local += self._period_ns
        self._t_prev = t_ns
        if self._next_stats is not None and t_ns >= self._next_stats:
            self.stats_out.publish(fields={**self.stats, **self.port.bus_stats()})
            while self._next_stats <= t_ns:
                self._next_stats += self._stats_period
