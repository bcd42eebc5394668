"""Calibration of the three-wheel omni base's nine kinematic parameters from recorded runs (Palacín et al.
2022, digest ``papers/odometry.md`` Part B4): the paper's procedure with scipy in place of MATLAB.

For a candidate p, every training run's logged wheel increments E(k) are integrated again with M⁻¹(p)
(Eq. 4, :func:`hil.systems.omni.kinematics.integrate`) and the final pose compared with the reference's final
pose: CF (Eq. 14) = ‖(Δx, Δy, Δθ)‖, θ in radians (erratum 7: the published numbers are radians).

* ``de`` (in place of the paper's GA): ``scipy.optimize.differential_evolution`` minimising the mean CF
  over the training runs, in the paper's bounds (Eq. 16), the nominal parameters in the first population
  (the paper's ``InitialPopulation``), ``tol`` 1e-6 (its ``FunctionTolerance``) with an absolute floor of
  1e-7, a fixed seed, then polished (L-BFGS-B).
* ``ls`` (in place of "Fmin", a bounded local method): ``scipy.optimize.least_squares`` (trust-region
  reflective, bounded) on the final-pose residuals from the nominal start, xtol 1e-10 (its StepTolerance).
  A sum of squares is smooth where the mean of norms is not, so it converges where fmincon stalls.

Validation (Eqs. 8–13) is on held-out runs: at every reference time t(p) the odometry sample nearest in
time, distance and |angle| errors, their RMS, maximum and final value, and CF — each the mean over runs.

Straight runs cannot observe R_a, R_b, R_c: their wheel speeds come from the nominal inverse kinematics
with ω = 0, orthogonal to (1, 1, 1), and ∂M⁻¹/∂R_i has three equal columns (the paper's Table 1), so
∂(M⁻¹ w)/∂R_i = 0 for those w at the nominal robot — only M⁻¹(1, 1, 1)ᵀ (rotation scale and coupling)
depends on R, and only rotation excites it. :func:`observability` shows it on the data itself.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import differential_evolution, least_squares

from hil.systems.omni.kinematics import LOWER, NOMINAL, PARAM_NAMES, STRATEGIES, UPPER, integrate, inverse, inverses

TWO_PI = 2.0 * math.pi


@dataclass
class Run:
    """One recorded run: what the robot logged (E(k), O(k)) and the reference (GT(p))."""

    trajectory: str
    replicate: int
    t_odo: np.ndarray  # (n + 1,) ns: the start pose, then one per increment
    increments: np.ndarray  # (n, 3) wheel-angle increments Δφ(k) [rad]
    t_gt: np.ndarray  # (m,) ns
    gt: np.ndarray  # (m, 3) x, y [m], θ [rad]
    start: np.ndarray = field(default_factory=lambda: np.zeros(3))
    odometry: np.ndarray | None = None  # (n + 1, 3): the poses the robot's odometry published, if recorded
    seed: int = 0
    source: str = ""


def wrap(a: np.ndarray) -> np.ndarray:
    return np.remainder(np.asarray(a) + math.pi, TWO_PI) - math.pi


class Batch:
    """Training runs stacked for fast evaluation of many candidates: the heading before each step is
    θ0 + M⁻¹[2]·Φ(k−1) with Φ the cumulative increments, so a candidate costs two dot products, a cos and a
    sin per step, and the final x, y are sums of the increments weighted by those (exactly Eq. 4)."""

    def __init__(self, runs: Sequence[Run]):
        if not runs:
            raise ValueError("no training runs")
        n = max(len(r.increments) for r in runs)
        inc = np.zeros((len(runs), n, 3))
        for i, r in enumerate(runs):
            inc[i, : len(r.increments)] = r.increments
        self.inc_t = inc.transpose(0, 2, 1).copy()  # (N, 3, n)
        self.phi_prev = np.concatenate([np.zeros((len(runs), 1, 3)), np.cumsum(inc, axis=1)[:, :-1]], axis=1)
        self.start = np.stack([r.start for r in runs])
        self.gt_final = np.stack([r.gt[-1] for r in runs])
        self.total = inc.sum(axis=1)  # Φ(n)

    def finals(self, Minv: np.ndarray) -> np.ndarray:
        """Final odometry poses (S, N, 3) of candidates M⁻¹ (S, 3, 3)."""
        Minv = np.asarray(Minv).reshape(-1, 3, 3)
        th0 = self.start[:, 2]
        prev = th0[:, None, None] + self.phi_prev @ Minv[:, 2].T  # (N, n, S): heading before each step
        C = self.inc_t @ np.cos(prev)  # (N, 3, S): Σ cos θ(k−1) Δφ(k)
        S = self.inc_t @ np.sin(prev)
        m0, m1 = Minv[:, 0].T[None], Minv[:, 1].T[None]  # (1, 3, S)
        x = self.start[:, 0, None] + (C * m0).sum(1) - (S * m1).sum(1)  # (N, S)
        y = self.start[:, 1, None] + (S * m0).sum(1) + (C * m1).sum(1)
        th = th0[:, None] + self.total @ Minv[:, 2].T
        return np.stack([x, y, th], axis=-1).transpose(1, 0, 2)

    def residuals(self, Minv: np.ndarray) -> np.ndarray:
        """(S, N, 3): reference − odometry at the end, the angle wrapped."""
        d = self.gt_final[None] - self.finals(Minv)
        d[..., 2] = wrap(d[..., 2])
        return d

    def cost(self, Minv: np.ndarray) -> np.ndarray:
        """Mean CF (Eq. 14) over the runs, per candidate (S,)."""
        return np.linalg.norm(self.residuals(Minv), axis=-1).mean(axis=-1)


@dataclass
class Fit:
    method: str  # "de" or "ls"
    params: np.ndarray  # (9,) R, r [m], δ [deg]
    Minv: np.ndarray
    cf_cal: float  # mean CF over the training runs at the result
    nfev: int
    nit: int
    message: str = ""


def fit(runs: Sequence[Run], method: str = "de", *, seed: int = 0, bounds: tuple = (LOWER, UPPER),
        x0: Sequence[float] = NOMINAL, maxiter: int = 1000, popsize: int = 10, tol: float = 1e-6) -> Fit:
    """Fit the nine parameters to ``runs`` (see the module's docstring for the two methods)."""
    batch = Batch(runs)
    lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
    x0 = np.clip(np.asarray(x0, float), lo, hi)
    if method == "de":
        def energy(X: np.ndarray) -> np.ndarray:  # X: (9, S), vectorised over the population
            X = np.atleast_2d(X.T) if X.ndim == 2 else X[None]
            out = np.empty(len(X))
            for i in range(0, len(X), 16):  # chunks keep the (S, N, n) work arrays small
                out[i:i + 16] = batch.cost(inverses(X[i:i + 16]))
            return out

        # atol: a population whose CF spread is below 0.1 µm has converged whatever its mean (a set the nine
        # parameters fit exactly has CF -> 0, where the relative tol alone never ends the search)
        res = differential_evolution(energy, list(zip(lo, hi)), x0=x0, tol=tol, atol=1e-7, seed=seed, maxiter=maxiter,
                                     popsize=popsize, polish=True, vectorized=True, updating="deferred")
        p = np.asarray(res.x)
        return Fit("de", p, inverse(p), float(batch.cost(inverse(p))[0]), int(res.nfev), int(res.nit),
                   str(res.message))
    if method == "ls":
        res = least_squares(lambda q: batch.residuals(inverse(q)).ravel(), x0, bounds=(lo, hi), method="trf",
                            xtol=1e-10, ftol=1e-12, gtol=1e-12, x_scale=hi - lo)
        p = np.asarray(res.x)
        return Fit("ls", p, inverse(p), float(batch.cost(inverse(p))[0]), int(res.nfev), int(res.nfev),
                   str(res.message))
    raise ValueError(f"method: expected 'de' or 'ls', got {method!r}")


METRICS = ("rms_dist", "rms_angle_deg", "max_dist", "max_angle_deg", "final_dist", "final_angle_deg", "cf")


def run_metrics(run: Run, Minv: np.ndarray) -> dict[str, float]:
    """Eqs. 8–14 for one run with odometry re-integrated by ``Minv``: errors at the reference times against
    the odometry sample nearest in time (OSS), distances in m, angles in degrees, CF with θ in radians."""
    odo = integrate(run.increments, Minv, run.start)
    idx = np.searchsorted(run.t_odo, run.t_gt)
    idx = np.clip(idx, 1, len(run.t_odo) - 1)
    nearer_left = (run.t_gt - run.t_odo[idx - 1]) <= (run.t_odo[idx] - run.t_gt)
    oss = odo[np.where(nearer_left, idx - 1, idx)]
    d = np.hypot(run.gt[:, 0] - oss[:, 0], run.gt[:, 1] - oss[:, 1])
    a = np.abs(wrap(run.gt[:, 2] - oss[:, 2]))
    final = run.gt[-1] - odo[-1]
    final[2] = wrap(final[2])
    return {"rms_dist": float(np.sqrt(np.mean(d ** 2))), "rms_angle_deg": math.degrees(np.sqrt(np.mean(a ** 2))),
            "max_dist": float(d.max()), "max_angle_deg": math.degrees(a.max()),
            "final_dist": float(d[-1]), "final_angle_deg": math.degrees(a[-1]), "cf": float(np.linalg.norm(final))}


def metrics(runs: Iterable[Run], Minv: np.ndarray) -> dict[str, float]:
    """Means over ``runs`` of :func:`run_metrics` (Table B-6's rows)."""
    rows = [run_metrics(r, Minv) for r in runs]
    if not rows:
        raise ValueError("no validation runs")
    return {k: float(np.mean([row[k] for row in rows])) for k in METRICS}


def split(runs: Sequence[Run], train_reps: int | None = None) -> tuple[list[Run], list[Run], int]:
    """Training and validation runs by repetition, as the paper (10 per trajectory: 5 and 5): the first
    ``train_reps`` repetitions (default half) train, the rest validate."""
    reps = sorted({r.replicate for r in runs})
    if len(reps) < 2:
        raise ValueError(f"need at least 2 repetitions per trajectory to train and validate, got {len(reps)}")
    k = len(reps) // 2 if train_reps is None else train_reps
    if not 1 <= k < len(reps):
        raise ValueError(f"train_reps: expected 1..{len(reps) - 1}, got {k}")
    train = [r for r in runs if r.replicate in reps[:k]]
    return train, [r for r in runs if r.replicate in reps[k:]], k


@dataclass
class Row:
    """One line of the table (Table B-4 with Table B-6's metrics): a strategy, method and repetitions."""

    label: str  # e.g. "STE-DE5"; "None" for the uncalibrated odometry
    strategy: str
    method: str
    reps: int
    trajectories: tuple[str, ...]
    n_train: int
    fit: Fit | None
    validation: dict[str, float]


@dataclass
class Table:
    nominal_Minv: np.ndarray
    rows: list[Row]
    n_validation: int
    train_reps: int
    planted: np.ndarray | None = None

    def row(self, label: str) -> Row:
        return next(r for r in self.rows if r.label == label)

    def improvement(self, row: Row, metric: str = "cf") -> float:
        """(uncalibrated − calibrated) / uncalibrated of a validation metric (the paper's Improvement)."""
        base = self.rows[0].validation[metric]
        return (base - row.validation[metric]) / base

    def to_json(self) -> dict:
        def fitj(f: Fit | None):
            if f is None:
                return None
            return {"method": f.method, "params": dict(zip(PARAM_NAMES, map(float, f.params))),
                    "Minv": f.Minv.tolist(), "cf_cal": f.cf_cal, "nfev": f.nfev, "nit": f.nit}

        return {
            "n_validation": self.n_validation, "train_reps": self.train_reps,
            "nominal_Minv": self.nominal_Minv.tolist(),
            "planted": None if self.planted is None else dict(zip(PARAM_NAMES, map(float, self.planted))),
            "rows": [{"label": r.label, "strategy": r.strategy, "method": r.method, "reps": r.reps,
                      "trajectories": list(r.trajectories), "n_train": r.n_train, "fit": fitj(r.fit),
                      "validation": r.validation, "improvement_cf": self.improvement(r)} for r in self.rows],
        }


def calibrate(runs: Sequence[Run], nominal_Minv: np.ndarray | None = None, *,
              strategies: Sequence[str] = tuple(STRATEGIES), methods: Sequence[str] = ("de", "ls"),
              train_reps: int | None = None, reps: Sequence[int] | None = None, seed: int = 0,
              planted: Sequence[float] | None = None, maxiter: int = 1000, popsize: int = 10) -> Table:
    """Table B-4 (with B-6's metrics) for ``runs``: every strategy × method × repetitions (1 and all training
    ones, the paper's Z = 1 and 5), fitted on the training runs and validated on every held-out run."""
    nominal_Minv = inverse(NOMINAL) if nominal_Minv is None else np.asarray(nominal_Minv, float)
    train, valid, k = split(runs, train_reps)
    reps = sorted({1, k}) if reps is None else sorted(set(reps))
    train_reps_ids = sorted({r.replicate for r in train})
    rows = [Row("None", "None", "", 0, (), 0, None, metrics(valid, nominal_Minv))]
    for st in strategies:
        trajs = STRATEGIES[st]
        for method in methods:
            for z in reps:
                chosen = [r for r in train if r.trajectory in trajs and r.replicate in train_reps_ids[:z]]
                if not chosen:
                    continue
                f = fit(chosen, method, seed=seed, maxiter=maxiter, popsize=popsize)
                rows.append(Row(f"{st}-{method.upper()}{z}", st, method, z, trajs, len(chosen), f,
                                metrics(valid, f.Minv)))
    return Table(nominal_Minv, rows, len(valid), k, None if planted is None else np.asarray(planted, float))


def observability(runs: Sequence[Run], p: Sequence[float] = NOMINAL, step: float = 1e-6) -> dict:
    """Singular values of the Jacobian of the runs' final poses with respect to the nine parameters (each
    scaled by its bound range, so the values compare), and each parameter's share of the least observable
    directions (the singular vectors whose value is below 1e-3 of the largest)."""
    batch = Batch(runs)
    p = np.asarray(p, float)
    scale = np.asarray(UPPER) - np.asarray(LOWER)
    base = batch.finals(inverse(p))[0].ravel()
    J = np.empty((base.size, 9))
    for i in range(9):
        q = p.copy()
        q[i] += step * scale[i]
        J[:, i] = (batch.finals(inverse(q))[0].ravel() - base) / step
    _, sv, vt = np.linalg.svd(J, full_matrices=False)
    weak = vt[sv < 1e-3 * sv[0]]
    share = (weak ** 2).sum(axis=0) if len(weak) else np.zeros(9)
    return {"singular_values": sv.tolist(), "rank": int((sv >= 1e-3 * sv[0]).sum()),
            "unobservable_share": dict(zip(PARAM_NAMES, map(float, share)))}
