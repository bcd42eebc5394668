"""Node type ``encoder.speed``: angle (unwrapped) and speed from a wrapping encoder count.

The count wraps modulo ``counts_per_rev``; each new count is unwrapped by the shortest signed difference
to the previous one (so the shaft must turn less than half a revolution between two samples). The speed is
the angle difference over the time between the counts: their frame timestamps with ``stamped: true`` and the
``stamp`` input wired (a CAN bridge's ``<Message>.stamp``), else their publication times. Timestamps of the
measurement keep the speed right when counts arrive in bursts (real time, across processes); optionally
through a first-order low-pass with time constant ``filter_tau`` (exact discretisation,
``alpha = 1 - exp(-dt / tau)``; 0 = no filter).
"""

from __future__ import annotations

from math import exp, pi

from hil.node import Node, Params, nested_params
from hil.time import Duration
from hil.time.duration import to_ns


@nested_params("EncoderSpeed.Params")
class EncoderSpeedParams(Params):
    counts_per_rev: int = 16384
    filter_tau: Duration = 0
    #: Pair every count with the ``stamp`` published with it (same publication time) and differentiate
    #: over the stamps. Counts wait for their stamp: across processes in real time the two arrive apart.
    stamped: bool = False


class EncoderSpeed(Node):
    """count [counts, wrapping] (+ stamp [s]) -> angle [rad, unwrapped], speed [rad/s]."""

    Params = EncoderSpeedParams

    def setup(self) -> None:
        if self.params.counts_per_rev < 2:
            raise ValueError(f"{self.name}: counts_per_rev must be at least 2")
        self.count = self.input("count", unit="counts")
        self.stamp = self.input("stamp", unit="s")
        self.angle_out = self.output("angle", unit="rad")
        self.speed_out = self.output("speed", unit="rad/s")
        self._tau_s = to_ns(self.params.filter_tau) / 1e9

    def start(self, t_ns: int) -> None:
        self._raw: int | None = None  # last raw count
        self._unwrapped = 0  # counts, unwrapped (integer: exact over any number of turns)
        self._angle_prev = 0.0
        self._t_prev: int | None = None  # measurement time of the last count used
        self._counts: list[tuple[int, float]] = []  # (publication time, count) waiting for their stamp
        self._stamps: dict[int, list[float]] = {}  # publication time -> stamps, in order
        self.angle = 0.0
        self.speed = 0.0

    def _measurements(self) -> list[tuple[int, float]]:
        """(measurement time ns, count) of the counts that can be used now."""
        counts, stamps = self.count.samples, self.stamp.samples
        if not self.params.stamped:
            return [(h.t_ns, msg.value) for h, msg in counts]
        if (not self._counts and not self._stamps and len(counts) == 1 and len(stamps) == 1
                and counts[0][0].t_ns == stamps[0][0].t_ns):  # the usual: one count and its stamp, none waiting
            return [(round(stamps[0][1].value * 1e9), counts[0][1].value)]
        for h, msg in stamps:
            self._stamps.setdefault(h.t_ns, []).append(msg.value)
        self._counts += [(h.t_ns, msg.value) for h, msg in counts]
        ready = []
        while self._counts and self._stamps.get(self._counts[0][0]):
            t_pub, value = self._counts.pop(0)
            stamps = self._stamps[t_pub]
            ready.append((round(stamps.pop(0) * 1e9), value))
            if not stamps:
                del self._stamps[t_pub]
        return ready

    def step(self, t_ns: int) -> None:
        measured = self._measurements()
        if measured:
            n = self.params.counts_per_rev
            half = n // 2
            for _, value in measured:
                raw = int(round(value)) % n
                if self._raw is None:
                    self._unwrapped = raw
                else:
                    self._unwrapped += (raw - self._raw + half) % n - half
                self._raw = raw
            self.angle = self._unwrapped * (2.0 * pi / n)
            t_meas = measured[-1][0]
            if self._t_prev is not None and t_meas > self._t_prev:
                dt = (t_meas - self._t_prev) / 1e9
                raw_speed = (self.angle - self._angle_prev) / dt
                if self._tau_s > 0.0:
                    self.speed += (1.0 - exp(-dt / self._tau_s)) * (raw_speed - self.speed)
                else:
                    self.speed = raw_speed
            self._angle_prev = self.angle
            self._t_prev = t_meas
        if self._raw is not None:
            self.angle_out.publish_value(self.angle)
            self.speed_out.publish_value(self.speed)
