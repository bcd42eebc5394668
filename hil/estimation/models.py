"""Process and measurement models for the Kalman filter nodes, by name or as ``"module:function"``.

A model is a :class:`Model`: named states (with units; angular states wrap), control inputs (Scalar ports
that drive the prediction, such as an IMU or wheel odometry), the transition ``f(x, u, dt)`` with its
Jacobian, the process noise ``Q(x, u, dt, q)`` from the model's own noise intensities ``q``, and measurement
groups (:class:`Measurement`): a group is a set of Scalar inputs updated together, with ``h(x)``, its
Jacobian and, per component, the period its residual wraps at (an angle, an encoder count). A linear model
also gives ``F(dt)`` and ``B(dt)``, for the linear Kalman filter.

A scenario names a model of :data:`MODELS` (``model: constant_velocity``) or a factory of its own
(``model: "mymodels:pendulum"``, looked up beside the scenario first, like node modules); a factory takes
the node's ``model_params`` as keyword arguments and returns a :class:`Model`.

Shipped: ``constant_velocity`` and ``constant_acceleration`` (1-D kinematics, e.g. an encoder shaft:
position or wrapping encoder counts measured), ``x3d_translational`` (the X3D's position and velocity, driven
by the accelerometer and attitude, corrected by position) and ``planar_odometry`` (a unicycle or an
omnidirectional base: pose and yaw rate, driven by wheel-odometry velocity, corrected by gyro, odometry yaw
rate and pose).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from filterpy.common import Q_continuous_white_noise

TWO_PI = 2.0 * math.pi

Vec = np.ndarray


@dataclass(frozen=True)
class Measurement:
    """A group of Scalar inputs updated together: ``z = h(x) + v``, ``v ~ N(0, R)``."""

    #: Input port names, one per component of z.
    inputs: tuple[str, ...]
    h: Callable[[Vec], Vec]
    #: Jacobian of h at x (constant for a linear h).
    H: Callable[[Vec], np.ndarray]
    units: tuple[str, ...] = ()
    #: Per component: the period the residual wraps at (2π for an angle, N for an N-count encoder), or None.
    wrap: tuple[float | None, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.inputs)
        if not self.units:
            object.__setattr__(self, "units", ("",) * n)
        if not self.wrap:
            object.__setattr__(self, "wrap", (None,) * n)
        if len(self.units) != n or len(self.wrap) != n:
            raise ValueError(f"measurement {self.inputs}: units and wrap need one entry per input")


@dataclass(frozen=True)
class Model:
    """A discrete-time process model over named states, with its measurement groups."""

    states: tuple[str, ...]
    units: tuple[str, ...]
    #: x' = f(x, u, dt), u as :attr:`control` makes it from the control inputs.
    f: Callable[[Vec, Vec, float], Vec]
    #: Jacobian df/dx at (x, u, dt).
    F: Callable[[Vec, Vec, float], np.ndarray]
    #: Discrete process-noise covariance over dt, from the model's intensities q (see each model).
    Q: Callable[[Vec, Vec, float, Vec], np.ndarray]
    #: Default intensities q, and what each one is (for errors and docs).
    q_default: tuple[float, ...]
    q_names: tuple[str, ...]
    measurements: Mapping[str, Measurement]
    #: Control input port names (Scalars the prediction needs every step) and their units.
    inputs: tuple[str, ...] = ()
    input_units: tuple[str, ...] = ()
    #: The control vector u from the control inputs' values (default: the values themselves).
    control: Callable[[Vec], Vec] | None = None
    #: Indices of angular states (wrapped to (-π, π], averaged on the circle by the UKF).
    angles: tuple[int, ...] = ()
    #: Linear models: x' = F(dt) x + B(dt) u with F, B independent of x (what the linear filter needs).
    linear_F: Callable[[float], np.ndarray] | None = None
    linear_B: Callable[[float], np.ndarray] | None = None
    #: Whether Q depends on x or u (else it is computed once per step length).
    Q_varies: bool = False
    doc: str = field(default="", compare=False)

    @property
    def linear(self) -> bool:
        return self.linear_F is not None

    @property
    def dim(self) -> int:
        return len(self.states)


@functools.lru_cache(maxsize=64)
def _white_noise_block(dt: float) -> np.ndarray:
    """filterpy's 2-state continuous white noise over dt for a unit spectral density (slow to build: cached)."""
    block = Q_continuous_white_noise(2, dt, 1.0)
    block.flags.writeable = False
    return block


def wrap_angle(a: float | np.ndarray) -> Any:
    """To (-π, π]."""
    return np.remainder(np.asarray(a) + math.pi, TWO_PI) - math.pi


# --- 1-D kinematics ---------------------------------------------------------------------------------


def _kinematic(order: int, states: list[str] | None, unit: str, counts_per_rev: int | None, q: float) -> Model:
    names = tuple(states) if states is not None else ("pos", "vel", "acc")[:order]
    if len(names) != order:
        raise ValueError(f"states: {order} names needed, got {list(names)}")
    units = (unit, f"{unit}/s", f"{unit}/s^2")[:order]

    def F(dt: float) -> np.ndarray:
        m = np.eye(order)
        for i in range(order):
            for j in range(i + 1, order):
                m[i, j] = dt ** (j - i) / math.factorial(j - i)
        return m

    def Qd(x: Vec, u: Vec, dt: float, qv: Vec) -> np.ndarray:
        return Q_continuous_white_noise(order, dt, float(qv[0]))

    H_pos = np.zeros((1, order))
    H_pos[0, 0] = 1.0
    meas: dict[str, Measurement] = {
        "position": Measurement(("position",), lambda x: x[:1], lambda x: H_pos, (unit,)),
    }
    if counts_per_rev is not None:
        if counts_per_rev < 2:
            raise ValueError("counts_per_rev must be at least 2")
        k = counts_per_rev / TWO_PI
        H_cnt = H_pos * k
        meas["count"] = Measurement(("count",), lambda x: x[:1] * k, lambda x: H_cnt, ("counts",),
                                    (float(counts_per_rev),))
    return Model(
        states=names, units=units,
        f=lambda x, u, dt: F(dt) @ x, F=lambda x, u, dt: F(dt), Q=Qd,
        q_default=(q,), q_names=(f"spectral density of the white {'acceleration' if order == 2 else 'jerk'} "
                                 f"[({unit}/s^{order})^2 s]",),
        measurements=meas, linear_F=F, linear_B=None,
    )


def constant_velocity(states: list[str] | None = None, unit: str = "rad", counts_per_rev: int | None = None,
                      q: float = 1.0) -> Model:
    """States ``pos, vel`` (names: ``states``), white-acceleration noise of spectral density q.

    Measurements: ``position`` (in ``unit``) and, with ``counts_per_rev``, ``count``: a wrapping encoder count
    (``pos`` in rad; the residual wraps at ``counts_per_rev``, so the filter tracks the unwrapped angle)."""
    return _kinematic(2, states, unit, counts_per_rev, q)


def constant_acceleration(states: list[str] | None = None, unit: str = "rad", counts_per_rev: int | None = None,
                          q: float = 1.0) -> Model:
    """States ``pos, vel, acc``, white-jerk noise of spectral density q; measurements as constant_velocity."""
    return _kinematic(3, states, unit, counts_per_rev, q)


# --- the X3D, translational ---------------------------------------------------------------------------


def _rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Body -> world, Z-Y-X Euler (the same formula for FRD -> NED and FLU -> ENU)."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def x3d_translational(frame: str = "ned", g: float = 9.807, accel_noise_std: float = 0.1,
                      accel_psd: float = 0.0) -> Model:
    """The X3D's translational motion: states ``x y z vx vy vz`` (world, ``frame`` ned or enu), driven by the
    accelerometer (specific force, body FRD for ned / FLU for enu: inputs ``ax ay az``) rotated into the world
    by the attitude (inputs ``roll pitch yaw``, Z-Y-X, the driver's), plus gravity::

        a_world = R(roll, pitch, yaw) · f_body + g e_down        p' = p + v dt + a dt²/2,  v' = v + a dt

    The prediction is as good as the IMU: q = (σ_a², q_a) — the accelerometer's white noise variance per
    sample (held over the step, so Q = σ_a² B Bᵀ) and an optional white-acceleration spectral density for
    what the IMU does not see. Measurement ``position`` (inputs ``pos_x pos_y pos_z``, the driver's local
    position in the same frame)."""
    if frame not in ("ned", "enu"):
        raise ValueError(f"frame: expected 'ned' or 'enu', got {frame!r}")
    gvec = np.array([0.0, 0.0, g if frame == "ned" else -g])

    def F(dt: float) -> np.ndarray:
        m = np.eye(6)
        m[0, 3] = m[1, 4] = m[2, 5] = dt
        return m

    def B(dt: float) -> np.ndarray:
        return np.vstack([np.eye(3) * (0.5 * dt * dt), np.eye(3) * dt])

    def control(v: Vec) -> Vec:
        return _rotation(v[3], v[4], v[5]) @ v[:3] + gvec

    def Qd(x: Vec, u: Vec, dt: float, qv: Vec) -> np.ndarray:
        b = B(dt)
        q = float(qv[0]) * (b @ b.T)
        if len(qv) > 1 and qv[1] > 0:
            q1 = Q_continuous_white_noise(2, dt, float(qv[1]))
            for i in range(3):
                q[np.ix_((i, i + 3), (i, i + 3))] += q1
        return q

    H = np.hstack([np.eye(3), np.zeros((3, 3))])
    pos = Measurement(("pos_x", "pos_y", "pos_z"), lambda x: x[:3], lambda x: H, ("m", "m", "m"))
    return Model(
        states=("x", "y", "z", "vx", "vy", "vz"), units=("m",) * 3 + ("m/s",) * 3,
        f=lambda x, u, dt: F(dt) @ x + B(dt) @ u, F=lambda x, u, dt: F(dt), Q=Qd,
        q_default=(accel_noise_std ** 2, accel_psd),
        q_names=("accelerometer noise variance per sample [(m/s^2)^2]", "white-acceleration spectral density [m^2/s^3]"),
        measurements={"position": pos}, inputs=("ax", "ay", "az", "roll", "pitch", "yaw"),
        input_units=("m/s^2",) * 3 + ("rad",) * 3, control=control, linear_F=F, linear_B=B,
    )


# --- planar odometry ------------------------------------------------------------------------------------


def planar_odometry(drive: str = "unicycle", speed_noise_std: float = 0.05, yaw_accel_psd: float = 1.0) -> Model:
    """A planar base: states ``x y psi omega`` (world ENU, heading psi from +x, yaw rate omega), driven by
    wheel-odometry velocity in the body frame — ``v`` (forward, ``drive: unicycle``) or ``vx vy``
    (``drive: omni``) — rotated by the heading at mid-step; omega is a random walk::

        psi_m = psi + omega dt / 2        [x, y]' = [x, y] + R(psi_m) v_body dt        psi' = psi + omega dt

    q = (σ_v², q_ω): the odometry velocity's noise variance (white, per axis, over the step: Q_xy =
    σ_v² dt² R Rᵀ) and the spectral density of the yaw acceleration. Measurements: ``gyro`` (input ``gyro``,
    yaw rate), ``odom_omega`` (the odometry's own yaw rate, input ``odom_omega``) and ``pose`` (inputs
    ``pose_x pose_y pose_psi``; the heading residual wraps at 2π)."""
    if drive not in ("unicycle", "omni"):
        raise ValueError(f"drive: expected 'unicycle' or 'omni', got {drive!r}")
    omni = drive == "omni"

    def body(u: Vec) -> tuple[float, float]:
        return (float(u[0]), float(u[1])) if omni else (float(u[0]), 0.0)

    def f(x: Vec, u: Vec, dt: float) -> Vec:
        vx, vy = body(u)
        psi_m = x[2] + 0.5 * x[3] * dt
        c, s = math.cos(psi_m), math.sin(psi_m)
        return np.array([x[0] + dt * (c * vx - s * vy), x[1] + dt * (s * vx + c * vy),
                         math.remainder(x[2] + x[3] * dt, TWO_PI), x[3]])

    def F(x: Vec, u: Vec, dt: float) -> np.ndarray:
        vx, vy = body(u)
        psi_m = x[2] + 0.5 * x[3] * dt
        c, s = math.cos(psi_m), math.sin(psi_m)
        dx, dy = dt * (-s * vx - c * vy), dt * (c * vx - s * vy)
        return np.array([[1.0, 0.0, dx, 0.5 * dt * dx], [0.0, 1.0, dy, 0.5 * dt * dy],
                         [0.0, 0.0, 1.0, dt], [0.0, 0.0, 0.0, 1.0]])

    def Qd(x: Vec, u: Vec, dt: float, qv: Vec) -> np.ndarray:
        q = np.zeros((4, 4))
        sv = float(qv[0]) * dt * dt
        if omni:  # isotropic in the body frame: the same in the world
            q[0, 0] = q[1, 1] = sv
        else:  # along the heading only
            c, s = math.cos(x[2]), math.sin(x[2])
            q[0, 0], q[0, 1], q[1, 1] = sv * c * c, sv * c * s, sv * s * s
            q[1, 0] = q[0, 1]
        q[2:, 2:] = float(qv[1]) * _white_noise_block(dt)
        return q

    H_w = np.array([[0.0, 0.0, 0.0, 1.0]])
    H_pose = np.eye(4)[:3]
    meas = {
        "gyro": Measurement(("gyro",), lambda x: x[3:4], lambda x: H_w, ("rad/s",)),
        "odom_omega": Measurement(("odom_omega",), lambda x: x[3:4], lambda x: H_w, ("rad/s",)),
        "pose": Measurement(("pose_x", "pose_y", "pose_psi"), lambda x: x[:3], lambda x: H_pose,
                            ("m", "m", "rad"), (None, None, TWO_PI)),
    }
    inputs = ("vx", "vy") if omni else ("v",)
    return Model(
        states=("x", "y", "psi", "omega"), units=("m", "m", "rad", "rad/s"), f=f, F=F, Q=Qd,
        q_default=(speed_noise_std ** 2, yaw_accel_psd),
        q_names=("odometry velocity noise variance [(m/s)^2]", "yaw-acceleration spectral density [rad^2/s^3]"),
        measurements=meas, inputs=inputs, input_units=("m/s",) * len(inputs), angles=(2,), Q_varies=True,
    )


#: Model names a scenario may use -> factory.
MODELS: dict[str, Callable[..., Model]] = {
    "constant_velocity": constant_velocity,
    "constant_acceleration": constant_acceleration,
    "x3d_translational": x3d_translational,
    "planar_odometry": planar_odometry,
}


def load(name: str, params: Mapping[str, Any], search_path: list[str] | None = None) -> Model:
    """The model ``name`` (of :data:`MODELS`, or ``"module:function"``) built from ``params``."""
    if name in MODELS:
        factory = MODELS[name]
    elif ":" in name:
        from hil.registry import import_module

        mod, _, fn = name.partition(":")
        try:
            factory = getattr(import_module(mod, search_path or ()), fn)
        except (ImportError, AttributeError) as exc:
            raise ValueError(f"model {name!r} cannot be loaded: {exc}") from None
    else:
        raise ValueError(f"unknown model {name!r}; known models: {', '.join(MODELS)} (or 'module:function')")
    try:
        model = factory(**params)
    except TypeError as exc:
        raise ValueError(f"model {name!r}: bad model_params {dict(params)}: {exc}") from None
    if not isinstance(model, Model):
        raise ValueError(f"model {name!r} returned {type(model).__name__}, not a hil.estimation.models.Model")
    return model
