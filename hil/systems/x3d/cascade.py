"""``x3d.pid``: the paper's PID cascade for the X3D (Shakeel et al. 2022, §3.1, Eqs. 13–18, Table 3).

Outer loops (position, slow): x and y PIDs give the attitude set-points, z a thrust beyond hover. Inner
loops (attitude, fast): φ, θ, ψ PIDs give Euler-angle rates, turned into body-rate commands by EBH(Θ)
(Eq. 16), saturated (Eq. 17) and sent with the thrust (Eq. 18). Default gains are Table 3 (all K_I = 0:
the paper's PIDs are PDs). The paper leaves the structure open (digest pitfall 8); the choices here are
the digest's reconstruction, each a parameter:

- position derivative on the measurement (the velocity), attitude derivative on the error
  (Eq. 13's discrete form, differenced at the attitude samples);
- ``attitude_output: torque`` (default): the attitude PIDs output torques (N·m) on the rigid body of the
  Table 2 inertias (``inertia``), whose rates the node integrates into the rate command — the vehicle's
  rotational dynamics that the rate-commanded plant hides; the x/y PIDs then output accelerations
  (m/s², divided by g into angles). This is the digest's reading (d), the only one of its four that is
  stable with a real loop delay (phase margin 39°, delay margin 0.4 s on the linear model).
  ``attitude_output: rate`` is the literal Eq. 16 reading: the attitude PIDs output Euler-angle rates and
  the x/y PIDs angles in rad. On the linear model that loop has ζ ≈ 0.016 (poles −0.053 ± 3.24j) and a
  delay margin below the MAVLink loop's 20–30 ms: it diverges on the emulated X3D.
- the z PID outputs newtons beyond the hover thrust m·g (a feed-forward the paper needs but never names);
- set-points limited to ``tilt_max`` (not in the paper: without it a 1 m step may ask for a large tilt).

Neither reading reproduces the paper's PID rows from Table 3 alone (digest pitfall 8); the report says so.
"""

from __future__ import annotations

from typing import Literal

import msgspec

from .quad import Derivative, QuadController, QuadParams, QuadState, TorqueToRate, clip, ebh




class X3DPIDParams(QuadParams):
    #: Table 3: altitude (Z), position (X, Y) and attitude (φ, θ, ψ) gains.
    kp_z: float = 1.5
    ki_z: float = 0.0
    kd_z: float = 0.5
    kp_xy: float = 2.0
    ki_xy: float = 0.0
    kd_xy: float = 1.0
    kp_att: float = 1.0
    ki_att: float = 0.0
    kd_att: float = 0.1
    #: What the attitude PIDs output (see the module docstring).
    attitude_output: Literal["torque", "rate"] = "torque"
    #: I_xx, I_yy, I_zz (kg·m²) of ``attitude_output: torque``: Table 2 (the ``consistent`` profile of the
    #: digest is [6.228e-3, 6.228e-3, 1.121e-2]).
    inertia: list[float] = msgspec.field(default_factory=lambda: [0.022, 0.022, 0.0018])
    #: Limit of the roll/pitch set-points (rad) [inferred].
    tilt_max: float = 0.35
    #: Limit of each integrator's contribution (rad, or N for z).
    i_max: float = 0.2


class X3DPID(QuadController):
    """The paper's PID cascade for the X3D (Shakeel et al. 2022, Table 3)."""

    Params = X3DPIDParams

    def setup(self) -> None:
        super().setup()
        p = self.params
        self.body = TorqueToRate(p.inertia, p.rate_max, p.yaw_rate_max)

    def start(self, t_ns: int) -> None:
        self.i = [0.0] * 6  # integrators: x, y, z, roll, pitch, yaw
        self.d = [Derivative() for _ in range(3)]  # attitude errors
        self.last_t: int | None = None
        self.body.reset()

    def _integrate(self, k: int, ki: float, e: float, dt: float) -> float:
        if ki:
            self.i[k] = clip(self.i[k] + ki * e * dt, self.params.i_max)
        return self.i[k]

    def control(self, t_ns: int, s: QuadState) -> tuple[float, float, float, float]:
        p = self.params
        dt = (t_ns - self.last_t) / 1e9 if self.last_t is not None else 0.0
        self.last_t = t_ns
        ex, ey, ez = s.x_ref - s.x, s.y_ref - s.y, s.z_ref - s.z
        ux = p.kp_xy * ex - p.kd_xy * s.vx + self._integrate(0, p.ki_xy, ex, dt)
        uy = p.kp_xy * ey - p.kd_xy * s.vy + self._integrate(1, p.ki_xy, ey, dt)
        dthrust = p.kp_z * ez - p.kd_z * s.vz + self._integrate(2, p.ki_z, ez, dt)
        return self.attitude(s, ux, uy, dthrust, dt)

    def attitude(self, s: QuadState, ux: float, uy: float, dthrust: float, dt: float):
        """The inner loops: x/y outputs (m/s², or rad in the rate reading) -> attitude set-points -> the
        attitude PIDs -> body rates; (p, q, r, δT)."""
        p = self.params
        torque = p.attitude_output == "torque"
        scale = 1.0 / p.g if torque else 1.0  # an acceleration set-point -> an angle
        # ẍ = g·pitch, ÿ = −g·roll: positive pitch moves +x, positive roll moves −y
        pitch_d = clip(scale * ux, p.tilt_max)
        roll_d = -clip(scale * uy, p.tilt_max)
        w = [0.0, 0.0, 0.0]
        for k, e in ((0, roll_d - s.roll), (1, pitch_d - s.pitch), (2, -s.yaw_err)):
            de = self.d[k].update(s.t_att, e)
            u = p.kp_att * e + p.kd_att * de + self._integrate(3 + k, p.ki_att, e, dt)
            w[k] = self.body.update(k, u, dt) if torque else u
        return (*ebh(s.roll, s.pitch, w[0], w[1], w[2]), dthrust)
