"""Node type ``encoder.speed``: angle (unwrapped) and speed from a wrapping encoder count.

The count wraps modulo ``counts_per_rev``; each new count is unwrapped by the shortest signed difference
to the previous one (so the shaft must turn less than half a revolution between two samples). The speed is
the angle difference over the time between the counts: their frame timestamps when the optional ``stamp``
input is wired (a CAN bridge's ``<Message>.stamp``), else their publication times. Timestamps of the
measurement keep the speed right when counts arrive in bursts (real time, across processes); optionally
through a first-order low-pass with time constant ``filter_tau`` (exact discretisation,
``alpha = 1 - exp(-dt / tau)``; 0 = no filter).
"""

from __future__ import annotations

import math

from hil.node import Node, Params
from hil.time import Duration
from hil.time.duration import to_ns


class EncoderSpeed(Node):
    """count [counts, wrapping] -> angle [rad, unwrapped], speed [rad/s]."""

    class Params(Params):
        counts_per_rev: int = 16384
        filter_tau: Duration = 0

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
        self._t_prev: int | None = None  # publication time of the last count used
        self.angle = 0.0
        self.speed = 0.0

    def step(self, t_ns: int) -> None:
        port = self.count
        if port.fresh:
            n = self.params.counts_per_rev
            half = n // 2
            for _, msg in port.samples:
                raw = int(round(msg.value)) % n
                if self._raw is None:
                    self._unwrapped = raw
                else:
                    self._unwrapped += (raw - self._raw + half) % n - half
                self._raw = raw
            self.angle = self._unwrapped * (2.0 * math.pi / n)
            stamp = self.stamp
            t_meas = round(stamp.value * 1e9) if stamp.msg is not None else port.samples[-1][0].t_ns
            if self._t_prev is not None and t_meas > self._t_prev:
                dt = (t_meas - self._t_prev) / 1e9
                raw_speed = (self.angle - self._angle_prev) / dt
                if self._tau_s > 0.0:
                    self.speed += (1.0 - math.exp(-dt / self._tau_s)) * (raw_speed - self.speed)
                else:
                    self.speed = raw_speed
            self._angle_prev = self.angle
            self._t_prev = t_meas
        if self._raw is not None:
            self.angle_out.publish(value=self.angle)
            self.speed_out.publish(value=self.speed)
