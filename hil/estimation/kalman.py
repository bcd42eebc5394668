"""Kalman filter nodes on filterpy: ``kf`` (linear), ``ekf`` (extended) and ``ukf`` (unscented).

Each runs a model of :mod:`hil.estimation.models` (``model:`` by name or ``"module:function"``, built from
``model_params``) and is configured from the scenario: the process-noise intensities ``q`` (the model's
own, so Q follows the step length), the measurement noise ``R`` per measurement group (a variance, a list
of variances or a full matrix), the initial state ``x0`` and covariance ``P0`` by state name.

Multi-rate: the filter predicts at every step of its period (over the time since its last step, with the
latest control inputs); a measurement is an update at the step its sample becomes visible. A group updates
with the components that are fresh at the step (a position whose x, y and z arrive together is one update
of dimension 3). Only the groups named in ``R`` are used (and their inputs declared).

Ports: the control inputs of the model (Scalars; the filter waits for all of them before its first step),
the inputs of each measurement group used; out: one Scalar per state (``x``, ``vx``...), ``estimate``
(``hil.Estimate``: mean and covariance by state name) at every step and ``innovation_<group>``
(``hil.Innovation``: residual, its covariance, NIS) at every update. The ``nees`` and ``nis`` checks read
those.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hil.bus.schemas import Estimate, Innovation
from hil.node import Node, NodeError, Params

from . import models as _models
from .models import Measurement, Model

Matrix = float | list[float | list[float]]  # a variance, variances, or matrix rows


class KalmanParams(Params, kw_only=True):
    #: A model of ``hil.estimation.models.MODELS`` or ``"module:function"`` (a factory returning a Model).
    model: str
    #: Keyword arguments of the model's factory (e.g. ``{counts_per_rev: 16384}``, ``{frame: ned}``).
    model_params: dict[str, Any] = {}
    #: Process-noise intensities of the model (one number, or one per the model's ``q_names``); default the model's.
    q: float | list[float] | None = None
    #: Measurement noise per group used: a variance, one variance per component, or the full matrix.
    R: dict[str, Matrix]
    #: Initial state by state name (others 0).
    x0: dict[str, float] = {}
    #: Initial covariance: one variance for every state, or variances by state name (every state).
    P0: float | dict[str, float] = 1.0


def _matrix(value: Matrix, n: int, what: str) -> np.ndarray:
    """A covariance from a variance, a list of variances or a full matrix; symmetric positive definite."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        m = np.eye(n) * float(a)
    elif a.ndim == 1 and a.size == n:
        m = np.diag(a)
    elif a.shape == (n, n):
        m = a
    else:
        raise NodeError(f"{what}: expected a variance, {n} variances or a {n}x{n} matrix, got {value!r}")
    if not np.allclose(m, m.T) or np.any(np.linalg.eigvalsh(m) <= 0):
        raise NodeError(f"{what}: must be symmetric positive definite, got {value!r}")
    return m


def _wrap(d: np.ndarray, periods: tuple[float | None, ...]) -> np.ndarray:
    """Residuals of wrapping components to [-W/2, W/2) (a copy, of any shape holding them in order)."""
    out = np.array(d, dtype=float)
    flat = out.reshape(-1)
    for i, w in enumerate(periods):
        if w is not None:
            flat[i] -= w * math.floor(flat[i] / w + 0.5)
    return out


class _KalmanNode(Node):
    """The filter-independent part: model, ports, configuration, the step; subclasses wrap filterpy."""

    Params = KalmanParams
    period = "10ms"

    def setup(self) -> None:
        p = self.params
        try:
            self.model: Model = _models.load(p.model, p.model_params, [self.ctx.base_dir])
        except ValueError as exc:
            raise NodeError(f"{self.name}: {exc}") from None
        m = self.model
        self._check_model(m)
        unknown = sorted(set(p.R) - set(m.measurements))
        if unknown or not p.R:
            raise NodeError(f"{self.name}: R: {'no measurement group ' + ', '.join(map(repr, unknown)) if unknown else 'empty'}"
                            f"; model {p.model!r} has: {', '.join(m.measurements)}")
        self._configure()
        self.controls = [self.input(n, unit=u) for n, u in zip(m.inputs, m.input_units or ("",) * len(m.inputs))]
        self.groups: list[tuple[str, Measurement, list]] = []
        self.innovation_out = {}
        for g in p.R:
            meas = m.measurements[g]
            self.groups.append((g, meas, [self.input(n, unit=u) for n, u in zip(meas.inputs, meas.units)]))
            self.innovation_out[g] = self.output(f"innovation_{g}", Innovation)
        self.state_out = [self.output(n, unit=u) for n, u in zip(m.states, m.units)]
        self.estimate_out = self.output("estimate", Estimate)

    def _check_model(self, m: Model) -> None:
        """A filter's own requirement of its model (the linear filter's: a linear model)."""

    def _configure(self) -> None:
        """Matrices from the parameters (again after a timeline ``param:`` change)."""
        p, m = self.params, self.model
        q = m.q_default if p.q is None else ([p.q] if isinstance(p.q, (int, float)) else p.q)
        if len(q) != len(m.q_default):
            raise NodeError(f"{self.name}: q: model {p.model!r} takes {len(m.q_default)} intensities "
                            f"({'; '.join(m.q_names)}), got {len(q)}")
        self.q = np.asarray(q, dtype=float)
        self.R = {g: _matrix(v, len(m.measurements[g].inputs), f"{self.name}: R.{g}") for g, v in p.R.items()}
        unknown = sorted(set(p.x0) - set(m.states))
        if isinstance(p.P0, dict):
            unknown += sorted(set(p.P0) - set(m.states))
            missing = [s for s in m.states if s not in p.P0]
            if missing:
                raise NodeError(f"{self.name}: P0: no variance for {', '.join(missing)}")
            self.P0 = _matrix([p.P0[s] for s in m.states], m.dim, f"{self.name}: P0")
        else:
            self.P0 = _matrix(p.P0, m.dim, f"{self.name}: P0")
        if unknown:
            raise NodeError(f"{self.name}: no state {', '.join(map(repr, unknown))}; model states: {', '.join(m.states)}")
        self.x0 = np.array([float(p.x0.get(s, 0.0)) for s in m.states])
        self._cache: dict[int, tuple] = {}

    def set_param(self, name, value) -> None:
        super().set_param(name, value)
        self._configure()

    def start(self, t_ns: int) -> None:
        self.last_t: int | None = None
        self._init_filter(self.x0.copy(), self.P0.copy())

    # -- what a filter implements --------------------------------------------------------------------
    def _init_filter(self, x: np.ndarray, P: np.ndarray) -> None:
        raise NotImplementedError

    def _predict(self, u: np.ndarray, dt: float, dt_ns: int) -> None:
        raise NotImplementedError

    def _update(self, meas: Measurement, rows: list[int], z: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Update with components ``rows`` of the group; returns (y, S, S⁻¹)."""
        raise NotImplementedError

    def _mean_cov(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    # -- the step --------------------------------------------------------------------------------------
    def step(self, t_ns: int) -> None:
        if any(c.msg is None for c in self.controls):
            # x0 is the state at the step before the inputs are in: the first prediction spans one period
            self.last_t = t_ns
            return
        u = np.array([c.msg.value for c in self.controls])
        if self.model.control is not None:
            u = self.model.control(u)
        if self.last_t is not None and t_ns > self.last_t:
            dt_ns = t_ns - self.last_t
            self._predict(u, dt_ns / 1e9, dt_ns)
        self.last_t = t_ns
        for g, meas, ports in self.groups:
            rows = [i for i, port in enumerate(ports) if port.fresh]
            if not rows:
                continue
            z = np.array([ports[i].msg.value for i in rows])
            R = self.R[g] if len(rows) == len(ports) else self.R[g][np.ix_(rows, rows)]
            y, S, SI = self._update(meas, rows, z, R)
            names = [meas.inputs[i] for i in rows]
            yl = y.ravel().tolist()
            self.innovation_out[g].publish(Innovation(
                y=dict(zip(names, yl)), S={a: dict(zip(names, r)) for a, r in zip(names, S.tolist())},
                nis=float(y.ravel() @ SI @ y.ravel()), dim=len(rows)))
        x, P = self._mean_cov()
        xl = x.tolist()
        for port, v in zip(self.state_out, xl):
            port.publish(value=v)
        names = self.model.states
        self.estimate_out.publish(Estimate(x=dict(zip(names, xl)),
                                           P={a: dict(zip(names, r)) for a, r in zip(names, P.tolist())}))

    def _wrap_states(self, x: np.ndarray) -> None:
        for i in self.model.angles:
            x[i] = _models.wrap_angle(x[i])


class KalmanFilterNode(_KalmanNode):
    """``kf``: filterpy's KalmanFilter on a linear model (F, B and Q cached per step length)."""

    def _check_model(self, m: Model) -> None:
        if not m.linear:
            raise NodeError(f"{self.name}: model {self.params.model!r} is nonlinear: use an ekf or ukf node")

    def _init_filter(self, x, P) -> None:
        from filterpy.kalman import KalmanFilter

        m = self.model
        self.kf = KalmanFilter(dim_x=m.dim, dim_z=1, dim_u=len(m.inputs))
        self.kf.x = x.reshape(-1, 1)
        self.kf.P = P

    def _predict(self, u, dt, dt_ns) -> None:
        m = self.model
        mats = self._cache.get(dt_ns)
        if mats is None or m.Q_varies:
            B = m.linear_B(dt) if m.linear_B is not None else None
            mats = self._cache[dt_ns] = (m.linear_F(dt), B, m.Q(self.kf.x.ravel(), u, dt, self.q))
        F, B, Q = mats
        self.kf.predict(u=u.reshape(-1, 1) if B is not None else None, B=B, F=F, Q=Q)
        if m.angles:
            self._wrap_states(self.kf.x[:, 0])

    def _update(self, meas, rows, z, R):
        kf = self.kf
        x = kf.x.ravel()
        H = meas.H(x)[rows]
        wraps = tuple(meas.wrap[i] for i in rows)
        if any(w is not None for w in wraps):  # z moved to within half a period of h(x): the residual wraps
            hx = H @ x
            z = hx + _wrap(z - hx, wraps)
        kf.update(z.reshape(-1, 1), R=R, H=H)  # a column z: with an explicit H filterpy 2.0 needs one
        if self.model.angles:
            self._wrap_states(kf.x[:, 0])
        return kf.y, kf.S, kf.SI

    def _mean_cov(self):
        return self.kf.x.ravel(), self.kf.P


class ExtendedKalmanFilterNode(_KalmanNode):
    """``ekf``: filterpy's ExtendedKalmanFilter with the model's f and Jacobians."""

    def _init_filter(self, x, P) -> None:
        from filterpy.kalman import ExtendedKalmanFilter

        model = self.model

        class _EKF(ExtendedKalmanFilter):
            def predict_x(self, u=0):  # the model's f instead of F x + B u (filterpy's documented hook)
                self.x = model.f(self.x.ravel(), u, self.dt).reshape(-1, 1)

        self.ekf = _EKF(dim_x=model.dim, dim_z=1)
        self.ekf.x = x.reshape(-1, 1)
        self.ekf.P = P

    def _predict(self, u, dt, dt_ns) -> None:
        m, ekf = self.model, self.ekf
        x = ekf.x.ravel()
        ekf.dt = dt
        ekf.F = m.F(x, u, dt)
        ekf.Q = self._Q(x, u, dt, dt_ns)
        ekf.predict(u=u)
        if m.angles:
            self._wrap_states(ekf.x[:, 0])

    def _Q(self, x, u, dt, dt_ns) -> np.ndarray:
        m = self.model
        if m.Q_varies:
            return m.Q(x, u, dt, self.q)
        Q = self._cache.get(dt_ns)
        if Q is None:
            Q = self._cache[dt_ns] = m.Q(x, u, dt, self.q)
        return Q

    def _update(self, meas, rows, z, R):
        wraps = tuple(meas.wrap[i] for i in rows)
        ekf = self.ekf
        ekf.update(z.reshape(-1, 1), HJacobian=lambda x: meas.H(x.ravel())[rows],
                   Hx=lambda x: meas.h(x.ravel())[rows].reshape(-1, 1), R=R,
                   residual=lambda a, b: _wrap(a - b, wraps))
        if self.model.angles:
            self._wrap_states(ekf.x[:, 0])
        return ekf.y, ekf.S, ekf.SI

    def _mean_cov(self):
        return self.ekf.x.ravel(), self.ekf.P


class UKFParams(KalmanParams, kw_only=True):
    #: Merwe's scaled sigma points (filterpy ``MerweScaledSigmaPoints``).
    alpha: float = 0.1
    beta: float = 2.0
    kappa: float = 0.0


def _circular_mean(values: np.ndarray, weights: np.ndarray, period: float) -> float:
    k = 2.0 * math.pi / period
    return math.atan2(float(weights @ np.sin(k * values)), float(weights @ np.cos(k * values))) / k


class UnscentedKalmanFilterNode(_KalmanNode):
    """``ukf``: filterpy's UnscentedKalmanFilter; angular states and wrapping measurements are averaged on
    the circle and their residuals wrapped."""

    Params = UKFParams

    def _init_filter(self, x, P) -> None:
        from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

        m, p = self.model, self.params
        angles = m.angles
        wraps = tuple(2.0 * math.pi if i in angles else None for i in range(m.dim))

        def residual_x(a, b):
            return _wrap(np.subtract(a, b), wraps)

        def mean_x(sigmas, Wm):
            x = Wm @ sigmas
            for i in angles:
                x[i] = _circular_mean(sigmas[:, i], Wm, 2.0 * math.pi)
            return x

        points = MerweScaledSigmaPoints(m.dim, alpha=p.alpha, beta=p.beta, kappa=p.kappa, subtract=residual_x)
        self.ukf = UnscentedKalmanFilter(dim_x=m.dim, dim_z=1, dt=self.ctx.period_ns / 1e9 or 0.01,
                                         hx=None, fx=lambda x, dt, u: m.f(x, u, dt), points=points,
                                         x_mean_fn=mean_x if angles else None,
                                         residual_x=residual_x if angles else None)
        self.ukf.x = x
        self.ukf.P = P
        self._stale = True  # the sigma points do not reflect (x, P) until a predict

    def _predict(self, u, dt, dt_ns) -> None:
        ukf = self.ukf
        ukf.Q = self.model.Q(ukf.x, u, dt, self.q) if self.model.Q_varies else self._Q(u, dt, dt_ns)
        ukf.predict(dt=dt, u=u)
        self._stale = False

    def _Q(self, u, dt, dt_ns):
        Q = self._cache.get(dt_ns)
        if Q is None:
            Q = self._cache[dt_ns] = self.model.Q(self.ukf.x, u, dt, self.q)
        return Q

    def _update(self, meas, rows, z, R):
        ukf = self.ukf
        if self._stale:  # an update since the last predict (or none yet): sigma points of the current (x, P)
            ukf.sigmas_f = ukf.points_fn.sigma_points(ukf.x, ukf.P)
        wraps = tuple(meas.wrap[i] for i in rows)
        if any(w is not None for w in wraps):
            def mean_z(sigmas, Wm):
                zm = Wm @ sigmas
                for j, w in enumerate(wraps):
                    if w is not None:
                        zm[j] = _circular_mean(sigmas[:, j], Wm, w)
                return zm
            ukf.z_mean, ukf.residual_z = mean_z, lambda a, b: _wrap(np.subtract(a, b), wraps)
        else:
            ukf.z_mean, ukf.residual_z = None, np.subtract
        ukf.update(z, R=R, hx=lambda x: meas.h(x)[rows])
        if self.model.angles:
            self._wrap_states(ukf.x)
        self._stale = True
        return ukf.y, ukf.S, ukf.SI

    def _mean_cov(self):
        return self.ukf.x, self.ukf.P
