"""``x3d.mrac``: model-reference adaptive PID with the MIT rule (Shakeel et al. 2022, §3.4, Eqs. 26–35, Table 5).

The position loops (x, y, z) are PIDs, u = K_P·e + K_I·∫e − K_D·ẏ_p (Eq. 28, derivative on the
measurement: the velocity), whose gains adapt so that the plant follows the reference model
G_m(s) = ω_n² / (s² + 2ζω_n·s + ω_n²) of Table 5 (settling 20 s, ζ = 0.707, no steady-state error).
With ε = y_p − y_m (Eq. 32) and D(s) the model's denominator, the MIT rule (Eqs. 33–34) is

    dK_P/dt = −γ_P·ε·[s/D]e,   dK_I/dt = −γ_I·ε·[1/D]e,   dK_D/dt = +γ_D·ε·[s²/D]y_p

(with γ_D in the K_D law, where the paper's Eq. 35 has γ_P). The sign assumes a positive plant gain; the
channel mapping of :mod:`hil.systems.x3d.quad` makes every position chain positive (digest pitfall 12). The
gains start at Table 3's and are kept within [0, ``gain_max``·initial] (a projection the paper does not
have; the MIT rule is known to diverge at high γ, which the paper calls "impulsive"). The attitude loops
are the PID cascade's (:mod:`hil.systems.x3d.cascade`): the paper adapts six loops, but a 20 s reference model
is a position model.

``reference_model``: ``intended`` (default) is Table 5: ω_n² = 0.1058, 2ζω_n = 0.4599. ``as_printed`` is
Eq. 27, 0.1058 / (s² + 0.1496·s + 0.1058): its 0.1496 is 2ζ·ω_n², not 2ζ·ω_n, so ζ = 0.23 and the model
overshoots 47.6 % (digest pitfall 6). The adaptation gains γ are not in the paper ([I]).

Adaptation runs while ``adapt`` is true; before, the reference model follows the plant (a timeline
``param: {ctl.adapt: true}`` at the hand-over to offboard starts it from where the vehicle is).
Outputs beyond the base's: ``ym_x ym_y ym_z`` (the model, m, yaw-aligned ENU) and ``kp_x kp_y kp_z ki_x ...
kd_z`` (the gains).
"""

from __future__ import annotations

import math
from typing import Literal

import msgspec

from hil.node import NodeError
from hil.time.duration import Duration, to_ns

from .cascade import X3DPID, X3DPIDParams
from .quad import QuadState

#: Table 5 / Eq. 27: ω_n² and the two readings of 2ζω_n.
OMEGA_N2 = 0.1058
DAMPING = {"intended": 2 * 0.707 * math.sqrt(OMEGA_N2), "as_printed": 0.1496}


class X3DMRACParams(X3DPIDParams):
    reference_model: Literal["intended", "as_printed"] = "intended"
    #: MIT-rule adaptation gains γ_P, γ_I, γ_D [I].
    gamma: list[float] = msgspec.field(default_factory=lambda: [0.05, 0.01, 0.05])
    #: Gains stay within [0, gain_max × their Table 3 value] (K_I within [0, gain_max]).
    gain_max: float = 5.0
    adapt: bool = True
    #: Period of the ``ym_*`` and gain outputs (they are for plots; 12 samples a step would cost more
    #: than the control).
    monitor_period: Duration = "100ms"


class _Axis:
    """One adaptive loop: reference model, the three sensitivity filters, the gains."""

    __slots__ = ("kp", "ki", "kd", "integral", "xm", "vm", "fe", "dfe", "fy", "dfy")

    def __init__(self, kp: float, ki: float, kd: float):
        self.kp, self.ki, self.kd = kp, ki, kd
        self.integral = 0.0
        self.xm = self.vm = self.fe = self.dfe = self.fy = self.dfy = 0.0

    def follow(self, y: float, v: float) -> None:
        """Not adapting: the model sits on the plant, the filters at rest."""
        self.xm, self.vm = y, v
        self.fe = self.dfe = self.dfy = 0.0
        self.fy = y / OMEGA_N2  # [1/D] of a constant y: its steady state


class X3DMRAC(X3DPID):
    """Model-reference adaptive PID for the X3D, MIT rule (Shakeel et al. 2022, Table 5)."""

    Params = X3DMRACParams

    def setup(self) -> None:
        super().setup()
        p = self.params
        if len(p.gamma) != 3 or min(p.gamma) < 0:
            raise NodeError(f"{self.name}: gamma needs three non-negative gains (γ_P, γ_I, γ_D), got {p.gamma}")
        self.o_model = [self.output(f"ym_{a}", unit="m") for a in "xyz"]
        self.o_gains = {f"{g}_{a}": self.output(f"{g}_{a}") for a in "xyz" for g in ("kp", "ki", "kd")}

    def start(self, t_ns: int) -> None:
        super().start(t_ns)
        p = self.params
        self.axes = [_Axis(p.kp_xy, p.ki_xy, p.kd_xy), _Axis(p.kp_xy, p.ki_xy, p.kd_xy), _Axis(p.kp_z, p.ki_z, p.kd_z)]
        self.limits = [(p.kp_xy, p.ki_xy, p.kd_xy)] * 2 + [(p.kp_z, p.ki_z, p.kd_z)]
        self.a1 = DAMPING[p.reference_model]
        self.monitor_ns = to_ns(p.monitor_period)
        self.next_monitor = t_ns

    def control(self, t_ns: int, s: QuadState) -> tuple[float, float, float, float]:
        p = self.params
        dt = (t_ns - self.last_t) / 1e9 if self.last_t is not None else 0.0
        self.last_t = t_ns
        a0, a1 = OMEGA_N2, self.a1
        gp, gi, gd = p.gamma
        u = []
        for k, (ax, y, v, r) in enumerate(zip(self.axes, (s.x, s.y, s.z), (s.vx, s.vy, s.vz),
                                              (s.x_ref, s.y_ref, s.z_ref))):
            e = r - y
            if not p.adapt or dt <= 0:
                ax.follow(y, v)
            else:
                # reference model and sensitivity filters, semi-implicit Euler (their poles are slow)
                ax.vm += dt * (a0 * (r - ax.xm) - a1 * ax.vm)
                ax.xm += dt * ax.vm
                ax.dfe += dt * (e - a1 * ax.dfe - a0 * ax.fe)
                ax.fe += dt * ax.dfe
                ddfy = y - a1 * ax.dfy - a0 * ax.fy  # [s²/D] y_p
                ax.dfy += dt * ddfy
                ax.fy += dt * ax.dfy
                eps = y - ax.xm
                kp0, ki0, kd0 = self.limits[k]
                ax.kp = min(max(ax.kp - dt * gp * eps * ax.dfe, 0.0), p.gain_max * kp0)
                ax.ki = min(max(ax.ki - dt * gi * eps * ax.fe, 0.0), p.gain_max * max(ki0, 1.0))
                ax.kd = min(max(ax.kd + dt * gd * eps * ddfy, 0.0), p.gain_max * kd0)
                ax.integral = min(max(ax.integral + dt * e, -p.i_max / max(ax.ki, 1e-9)), p.i_max / max(ax.ki, 1e-9)) \
                    if ax.ki > 0 else ax.integral
            u.append(ax.kp * e + ax.ki * ax.integral - ax.kd * v)
        if t_ns >= self.next_monitor:
            self.next_monitor = t_ns + self.monitor_ns
            for port, ax in zip(self.o_model, self.axes):
                port.publish(value=ax.xm)
            for a, ax in zip("xyz", self.axes):
                self.o_gains[f"kp_{a}"].publish(value=ax.kp)
                self.o_gains[f"ki_{a}"].publish(value=ax.ki)
                self.o_gains[f"kd_{a}"].publish(value=ax.kd)
        return self.attitude(s, u[0], u[1], u[2], dt)
