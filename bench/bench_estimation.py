"""Kalman filter nodes: time per step of each node against raw filterpy on the same model.

    python bench/bench_estimation.py [--steps 5000] [--repeats 5]

Cases (one step = one prediction, plus the updates due at that step):

- ``kf`` on ``constant_velocity`` with encoder counts, a 1-D update every step (the motor at 1 kHz);
- ``kf`` on ``x3d_translational``, the IMU every step and a 3-D position update every 5th (LQG at 100 Hz);
- ``ekf`` and ``ukf`` on ``planar_odometry`` (unicycle), a gyro update every step and a 3-D pose update
  every 10th.

*raw filterpy*: a loop over filterpy's own filter with the model's matrices and functions (what a
hand-written filter costs); *node*: the hil node stepped by the engine in a ``Harness`` (``keep=False``;
inputs fed beforehand), i.e. the filter plus reading the ports, publishing one Scalar per state, the
``hil.Estimate`` and the ``hil.Innovation`` messages, and the engine's own per-step work (inputs are fed
20 steps ahead, outside the timing). Each figure is
the median of ``--repeats`` runs [min-max], in µs per step; the ratio node / raw is taken per repeat.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from _common import console, machine, median, spread, table  # noqa: F401  (sys.path set up there)

from hil.estimation import models
from hil.estimation.kalman import ExtendedKalmanFilterNode, KalmanFilterNode, UnscentedKalmanFilterNode
from hil.testing import Harness

DT_NS = 10_000_000


def _data(n: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, 8))


# --- raw filterpy ---------------------------------------------------------------------------------------


def raw_cv(n: int, dt: float) -> float:
    from filterpy.kalman import KalmanFilter

    m = models.constant_velocity(counts_per_rev=16384)
    kf = KalmanFilter(2, 1)
    F, Q = m.linear_F(dt), m.Q(None, None, dt, np.array([50.0]))
    H, R = m.measurements["count"].H(None), np.array([[9.0]])
    zs = (np.arange(n) * 0.4 * 16384 / (2 * math.pi)) % 16384
    t0 = time.perf_counter()
    for k in range(n):
        kf.predict(F=F, Q=Q)
        hx = (H @ kf.x)[0, 0]
        z = hx + ((zs[k] - hx + 8192) % 16384 - 8192)
        kf.update(np.array([[z]]), R=R, H=H)
    return (time.perf_counter() - t0) / n


def raw_x3d(n: int, dt: float) -> float:
    from filterpy.kalman import KalmanFilter

    m = models.x3d_translational()
    kf = KalmanFilter(6, 3, 3)
    F, B, Q = m.linear_F(dt), m.linear_B(dt), m.Q(None, None, dt, np.array(m.q_default))
    H, R = m.measurements["position"].H(None), np.eye(3) * 0.0025
    d = _data(n)
    t0 = time.perf_counter()
    for k in range(n):
        u = m.control(np.array([0.01 * d[k, 0], 0.01 * d[k, 1], -9.807, 0.01, 0.02, 1.5]))
        kf.predict(u=u.reshape(-1, 1), B=B, F=F, Q=Q)
        if k % 5 == 0:
            kf.update(d[k, :3].reshape(-1, 1) * 0.05, R=R, H=H)
    return (time.perf_counter() - t0) / n


def _planar_inputs(n: int):
    d = _data(n)
    return d[:, 0] * 0.1 + 1.0, d[:, 1] * 0.1, d[:, 2:5] * 0.03


def raw_ekf(n: int, dt: float) -> float:
    from filterpy.kalman import ExtendedKalmanFilter

    m = models.planar_odometry()
    q = np.array(m.q_default)

    class EKF(ExtendedKalmanFilter):
        def predict_x(self, u=0):
            self.x = m.f(self.x.ravel(), u, dt).reshape(-1, 1)

    ekf = EKF(4, 1)
    g, p = m.measurements["gyro"], m.measurements["pose"]
    Rg, Rp = np.array([[0.1]]), np.eye(3) * 0.001
    v, w, pose = _planar_inputs(n)
    t0 = time.perf_counter()
    for k in range(n):
        u = np.array([v[k]])
        x = ekf.x.ravel()
        ekf.F, ekf.Q = m.F(x, u, dt), m.Q(x, u, dt, q)
        ekf.predict(u=u)
        ekf.update(np.array([[w[k]]]), HJacobian=lambda x: g.H(x.ravel()), Hx=lambda x: g.h(x.ravel()).reshape(-1, 1), R=Rg)
        if k % 10 == 0:
            ekf.update(pose[k].reshape(-1, 1), HJacobian=lambda x: p.H(x.ravel()),
                       Hx=lambda x: p.h(x.ravel()).reshape(-1, 1), R=Rp)
    return (time.perf_counter() - t0) / n


def raw_ukf(n: int, dt: float) -> float:
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    m = models.planar_odometry()
    q = np.array(m.q_default)
    ukf = UnscentedKalmanFilter(4, 1, dt, hx=None, fx=lambda x, dt, u: m.f(x, u, dt),
                                points=MerweScaledSigmaPoints(4, alpha=0.1, beta=2.0, kappa=0.0))
    g, p = m.measurements["gyro"], m.measurements["pose"]
    Rg, Rp = np.array([[0.1]]), np.eye(3) * 0.001
    v, w, pose = _planar_inputs(n)
    t0 = time.perf_counter()
    for k in range(n):
        u = np.array([v[k]])
        ukf.Q = m.Q(ukf.x, u, dt, q)
        ukf.predict(dt=dt, u=u)
        ukf.update(np.array([w[k]]), R=Rg, hx=g.h)
        if k % 10 == 0:
            ukf.sigmas_f = ukf.points_fn.sigma_points(ukf.x, ukf.P)
            ukf.update(pose[k], R=Rp, hx=p.h)
    return (time.perf_counter() - t0) / n


# --- the nodes ----------------------------------------------------------------------------------------


def _node_time(node, feeds, n: int, chunk: int = 20) -> float:
    """Feeds are given a few steps ahead (an input scans what is pending for it at every step: feeding the
    whole run up front would time that scan), and only the engine's running is timed."""
    by_step: dict[int, list] = {}
    for port, k, v in feeds:
        by_step.setdefault(k, []).append((port, v))
    with Harness(node, periods={node.name: DT_NS}, keep=False) as h:
        spent = 0.0
        for start in range(0, n + 1, chunk):
            for k in range(start, min(start + chunk, n + 1)):
                for port, v in by_step.get(k, ()):
                    h.feed(port, v, at=k * DT_NS - 1 if k else 0)
            t0 = time.perf_counter()
            h.run(until=min(start + chunk, n + 1) * DT_NS)
            if start:  # start-up and the first chunk out of the timing
                spent += time.perf_counter() - t0
        return spent / (n + 1 - chunk)


def node_cv(n: int) -> float:
    node = KalmanFilterNode("kf", KalmanFilterNode.Params(model="constant_velocity", model_params={"counts_per_rev": 16384},
                                                          q=50.0, R={"count": 9.0}))
    zs = (np.arange(n + 2) * 0.4 * 16384 / (2 * math.pi)) % 16384
    return _node_time(node, [("count", k, float(zs[k])) for k in range(n + 2)], n)


def node_x3d(n: int) -> float:
    node = KalmanFilterNode("kf", KalmanFilterNode.Params(model="x3d_translational", R={"position": 0.0025}))
    d = _data(n + 2)
    feeds = []
    for k in range(n + 2):
        feeds += [("ax", k, 0.01 * d[k, 0]), ("ay", k, 0.01 * d[k, 1]), ("az", k, -9.807), ("roll", k, 0.01),
                  ("pitch", k, 0.02), ("yaw", k, 1.5)]
        if k % 5 == 0:
            feeds += [(f"pos_{a}", k, 0.05 * d[k, i]) for i, a in enumerate("xyz")]
    return _node_time(node, feeds, n)


def _planar_node(cls, n: int) -> float:
    node = cls("f", cls.Params(model="planar_odometry", R={"gyro": 0.1, "pose": 0.001}))
    v, w, pose = _planar_inputs(n + 2)
    feeds = []
    for k in range(n + 2):
        feeds += [("v", k, float(v[k])), ("gyro", k, float(w[k]))]
        if k % 10 == 0:
            feeds += [(name, k, float(pose[k, i])) for i, name in enumerate(("pose_x", "pose_y", "pose_psi"))]
    return _node_time(node, feeds, n)


CASES = [
    ("kf  constant_velocity (count, 1-D update every step)", raw_cv, node_cv),
    ("kf  x3d_translational (IMU every step, 3-D position every 5th)", raw_x3d, node_x3d),
    ("ekf planar_odometry (gyro every step, 3-D pose every 10th)", raw_ekf, lambda n: _planar_node(ExtendedKalmanFilterNode, n)),
    ("ukf planar_odometry (gyro every step, 3-D pose every 10th)", raw_ukf, lambda n: _planar_node(UnscentedKalmanFilterNode, n)),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    console.print(f"[bold]bench_estimation[/]: {machine()}")
    rows = []
    for label, raw, node in CASES:
        raws, nodes, ratios = [], [], []
        for _ in range(args.repeats):
            r = raw(args.steps, DT_NS / 1e9) * 1e6
            s = node(args.steps) * 1e6
            raws.append(r)
            nodes.append(s)
            ratios.append(s / r)
        rows.append([label, spread(raws), spread(nodes), spread(ratios, "{:.2f}"),
                     "yes" if median(nodes) <= 100 else "NO"])
    console.print(table(f"µs per step, median of {args.repeats} [min-max], {args.steps} steps",
                        ["case", "raw filterpy", "hil node", "node / raw", "<= 100 µs"], rows))


if __name__ == "__main__":
    main()
