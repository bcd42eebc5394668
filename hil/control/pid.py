"""Discrete PID: derivative on the measurement through a first-order filter, output limits, and
back-calculation anti-windup (the integrator is bled by the amount the output was clipped)."""

from __future__ import annotations

import math

from hil.node import Node, Params
from hil.time.duration import Duration, to_ns


class PIDParams(Params):
    kp: float = 1.0
    ki: float = 0.0
    kd: float = 0.0
    #: Time constant of the derivative's low-pass filter (0: unfiltered).
    derivative_tau: Duration = 0
    u_min: float = -math.inf
    u_max: float = math.inf
    #: Anti-windup gain of the back-calculation, in 1/s (default ki/kp, the usual choice; 0 disables).
    kaw: float | None = None
    #: Feed-forward added to the output.
    bias: float = 0.0


class PID(Node):
    """u = kp e + ki ∫e − kd d(y_f)/dt + bias, clipped to [u_min, u_max]."""

    Params = PIDParams

    def setup(self) -> None:
        self.setpoint = self.input("setpoint")
        self.measurement = self.input("measurement")
        self.u = self.output("u")
        self.error = self.output("error")

    def start(self, t_ns: int) -> None:
        self._tau_s = to_ns(self.params.derivative_tau) / 1e9
        self.integral = 0.0
        self.y_filtered: float | None = None
        self.d_filtered = 0.0
        self.last_t: int | None = None

    def set_param(self, name, value) -> None:
        super().set_param(name, value)
        self._tau_s = to_ns(self.params.derivative_tau) / 1e9

    def step(self, t_ns: int) -> None:
        setpoint, measurement = self.setpoint.msg, self.measurement.msg
        if setpoint is None or measurement is None:
            return
        p = self.params
        kp, ki, kd, lo, hi = p.kp, p.ki, p.kd, p.u_min, p.u_max
        r, y = setpoint.value, measurement.value
        e = r - y
        dt = (t_ns - self.last_t) / 1e9 if self.last_t is not None else 0.0
        self.last_t = t_ns
        if dt > 0 and self.y_filtered is not None:
            tau = self._tau_s
            alpha = dt / (tau + dt) if tau > 0 else 1.0
            y_f = self.y_filtered + alpha * (y - self.y_filtered)
            self.d_filtered = (y_f - self.y_filtered) / dt
            self.y_filtered = y_f
        elif self.y_filtered is None:
            self.y_filtered = y
        raw = kp * e + self.integral - kd * self.d_filtered + p.bias
        u = min(max(raw, lo), hi)
        kaw = p.kaw if p.kaw is not None else (ki / kp if kp else 0.0)
        # Integrate after computing u (forward Euler), bleeding off what the limits cut.
        self.integral += dt * (ki * e + kaw * (u - raw))
        self.u.publish_value(u)
        self.error.publish_value(e)
