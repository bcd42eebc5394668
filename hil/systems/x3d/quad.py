"""What the X3D controllers share: their ports, the frames, the yaw-aligned errors and the saturated outputs.

A controller of the rate-commanded X3D (the paper's reduced model, FMU profile 0) reads the nine states
``x y z roll pitch yaw vx vy vz`` and the references ``x_ref y_ref z_ref yaw_ref``, and commands body
rates and a collective thrust: ``p_cmd q_cmd r_cmd`` (rad/s), ``thrust`` (N) and ``thrust_norm``
(thrust / thrust_max, what SET_ATTITUDE_TARGET carries).

``frame: ned`` (default, the MAVLink driver's outputs): states and references are NED positions and
velocities and NED/FRD Euler angles, rates go out FRD. ``frame: enu``: ENU/FLU in and out, as the FMU has
them. Inside, every controller works in ENU/FLU with position and velocity rotated into the yaw-aligned
frame (the models are linearised at yaw 0), where small-angle hover dynamics are ẍ = g·pitch, ÿ = −g·roll
(the FMU's convention; the paper's Eq. 12 pairs x with roll, see ``fmus/x3d/README.md``).

A subclass implements :meth:`QuadController.control`, which gets a :class:`QuadState` and returns
``(p, q, r, δT)`` (FLU rad/s, N of thrust beyond hover); the base saturates (Eq. 17–18), adds the hover
thrust (divided by cos φ·cos θ when ``tilt_compensation``) and publishes.
"""

from __future__ import annotations

import math
from typing import Literal

from hil.node import Node, NodeError, Params

STATE = ("x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz")
REFS = ("x", "y", "z", "yaw")
_HALF_PI = math.pi / 2


class QuadParams(Params):
    frame: Literal["ned", "enu"] = "ned"
    mass: float = 0.54
    g: float = 9.807
    #: Thrust of thrust_norm = 1 (N): the vehicle's; the emulated X3D's is 10.59 (≈ 2·m·g).
    thrust_max: float = 10.59
    #: Rate command limits (rad/s), the FMU's Eq. 17 saturation.
    rate_max: float = 3.5
    yaw_rate_max: float = 1.75
    #: Divide the thrust by cos(roll)·cos(pitch), so a tilt does not cost altitude (the paper's linear
    #: model has no such coupling).
    tilt_compensation: bool = True


class QuadState:
    """One step's measurements and references, in ENU/FLU with x, y and velocities yaw-aligned.

    ``x y z vx vy vz`` are the state, ``x_ref y_ref z_ref`` the references (in the same frame), ``roll pitch
    yaw`` the attitude, ``yaw_err`` = yaw − yaw_ref wrapped to (−π, π], ``t_att`` the time stamp of the
    attitude sample (to differentiate only fresh ones)."""

    __slots__ = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "yaw_err", "x_ref", "y_ref", "z_ref",
                 "t_att")


def ebh(roll: float, pitch: float, droll: float, dpitch: float, dyaw: float) -> tuple[float, float, float]:
    """Body rates (p, q, r) that give the Euler-angle rates (φ̇, θ̇, ψ̇): EBH(Θ) = BEH(Θ)⁻¹ of the paper's
    Eq. 16 (digest §1.6)."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    return (droll - sp * dyaw, cr * dpitch + sr * cp * dyaw, -sr * dpitch + cr * cp * dyaw)


def clip(v: float, limit: float) -> float:
    return limit if v > limit else (-limit if v < -limit else v)


class QuadController(Node):
    """Base of the X3D controllers (see the module docstring)."""

    Params = QuadParams
    period = "10ms"

    def setup(self) -> None:
        self.meas = [self.input(n, unit=u) for n, u in zip(STATE, ("m",) * 3 + ("rad",) * 3 + ("m/s",) * 3)]
        self.refs = [self.input(f"{n}_ref", unit="rad" if n == "yaw" else "m") for n in REFS]
        self.o_rates = [self.output(n, unit="rad/s") for n in ("p_cmd", "q_cmd", "r_cmd")]
        self.o_thrust = self.output("thrust", unit="N")
        self.o_norm = self.output("thrust_norm", unit="1")
        self.state = QuadState()

    def control(self, t_ns: int, s: QuadState) -> tuple[float, float, float, float]:
        """(p, q, r, δT): FLU body rates (rad/s) and thrust beyond hover (N), before saturation."""
        raise NotImplementedError

    def _read(self) -> QuadState | None:
        meas = self.meas
        for port in meas:
            if port.msg is None:
                return None
        x, y, z, roll, pitch, yaw, vx, vy, vz = (port.msg.value for port in meas)
        r = [port.msg.value if port.msg is not None else None for port in self.refs]
        if self.params.frame == "ned":  # -> ENU/FLU (drivers/mavlink/frames.py)
            x, y, z, vx, vy, vz = y, x, -z, vy, vx, -vz
            pitch, yaw = -pitch, _HALF_PI - yaw
            r = [r[1], r[0], -r[2] if r[2] is not None else None,
                 _HALF_PI - r[3] if r[3] is not None else None]
        xr = r[0] if r[0] is not None else x
        yr = r[1] if r[1] is not None else y
        s = self.state
        c, sn = math.cos(yaw), math.sin(yaw)
        s.x, s.y = c * x + sn * y, -sn * x + c * y
        s.x_ref, s.y_ref = c * xr + sn * yr, -sn * xr + c * yr
        s.vx, s.vy = c * vx + sn * vy, -sn * vx + c * vy
        s.z, s.vz = z, vz
        s.z_ref = r[2] if r[2] is not None else z
        s.roll, s.pitch, s.yaw = roll, pitch, yaw
        s.yaw_err = math.remainder(yaw - r[3], 2 * math.pi) if r[3] is not None else 0.0
        s.t_att = self.meas[3].t_ns
        return s

    def step(self, t_ns: int) -> None:
        s = self._read()
        if s is None:
            return
        p_cmd, q_cmd, r_cmd, dthrust = self.control(t_ns, s)
        p = self.params
        hover = p.mass * p.g
        thrust = hover + dthrust
        if p.tilt_compensation:
            thrust /= max(0.5, math.cos(s.roll) * math.cos(s.pitch))
        thrust = min(max(thrust, 0.0), p.thrust_max)
        rates = (clip(p_cmd, p.rate_max), clip(q_cmd, p.rate_max), clip(r_cmd, p.yaw_rate_max))
        if p.frame == "ned":
            rates = (rates[0], -rates[1], -rates[2])
        for port, v in zip(self.o_rates, rates):
            port.publish(value=float(v))
        self.o_thrust.publish(value=float(thrust))
        self.o_norm.publish(value=float(thrust / p.thrust_max))


class Derivative:
    """d/dt of a signal sampled at the time stamps of its measurement: updated only when the stamp moves
    (a held sample would read as a zero derivative, then a spike)."""

    __slots__ = ("value", "_t", "_v")

    def __init__(self) -> None:
        self.value, self._t, self._v = 0.0, None, 0.0

    def update(self, t_ns: int | None, v: float) -> float:
        if t_ns is None:
            return self.value
        if self._t is None:
            self._t, self._v = t_ns, v
        elif t_ns != self._t:
            self.value = (v - self._v) * 1e9 / (t_ns - self._t)
            self._t, self._v = t_ns, v
        return self.value


class TorqueToRate:
    """Euler-angle rates of a rigid body driven by attitude torques: ω̇ = τ / I, held within the rate limits.

    It lets a controller written for a torque-actuated X3D (the paper's Simulink plant, with Table 2's
    inertias) command the rate-commanded vehicle: the rates the body would have are the rate command."""

    __slots__ = ("w", "inertia", "limits")

    def __init__(self, inertia: list[float], rate_max: float, yaw_rate_max: float):
        if len(inertia) != 3 or min(inertia) <= 0:
            raise NodeError(f"inertia: expected three positive values (I_xx, I_yy, I_zz), got {inertia}")
        self.w = [0.0, 0.0, 0.0]
        self.inertia = inertia
        self.limits = (rate_max, rate_max, yaw_rate_max)

    def reset(self) -> None:
        self.w = [0.0, 0.0, 0.0]

    def update(self, k: int, torque: float, dt: float) -> float:
        self.w[k] = clip(self.w[k] + torque / self.inertia[k] * dt, self.limits[k])
        return self.w[k]
