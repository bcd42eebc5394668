"""The Kalman filter nodes (kf, ekf, ukf) through the public harness, on truth simulated here: consistent
(NEES and NIS inside their 95 % intervals) with the noise they are configured for, inconsistent with R x 100;
multi-rate updates, wrapping encoder counts and headings, and configuration errors."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from hil.checks import evaluate
from hil.checks.spec import Check
from hil.estimation.kalman import ExtendedKalmanFilterNode, KalmanFilterNode, UnscentedKalmanFilterNode
from hil.node import NodeError
from hil.record import RecordingSignals
from hil.testing import Harness

DT_NS = 10_000_000
DT = DT_NS / 1e9
FILTERS = {"kf": KalmanFilterNode, "ekf": ExtendedKalmanFilterNode, "ukf": UnscentedKalmanFilterNode}


def signals(h: Harness, node: str, truth: dict[str, tuple[list[int], list[float]]]) -> RecordingSignals:
    """What a run would record: the filter's outputs (as JSON, like the recording) and the truth."""
    samples = {f"{node}/{port}": [(t, k, msgspec.json.encode(m)) for k, (t, m) in enumerate(h.published(port))]
               for port in h.by_name[node].outputs}
    for ref, (ts, vs) in truth.items():
        samples[ref] = [(t, k, msgspec.json.encode({"value": float(v)})) for k, (t, v) in enumerate(zip(ts, vs))]
    return RecordingSignals(samples, h.now_ns)


def check(store, **spec):
    [res] = evaluate(msgspec.convert([spec], list[Check]), store)
    return res


# --- linear: constant velocity ---------------------------------------------------------------------


def simulate_cv(n: int, q: float, r: float, every: int, seed: int = 7):
    """A white-acceleration (spectral density q) trajectory at DT and its position measured every ``every``
    steps with variance r: (truth positions, velocities, [(step, z)])."""
    rng = np.random.default_rng(seed)
    Q = q * np.array([[DT ** 3 / 3, DT ** 2 / 2], [DT ** 2 / 2, DT]])
    L = np.linalg.cholesky(Q)
    x = np.array([0.0, 1.0])
    pos, vel, meas = [], [], []
    for k in range(n):
        if k:
            x = np.array([[1.0, DT], [0.0, 1.0]]) @ x + L @ rng.standard_normal(2)
        pos.append(x[0])
        vel.append(x[1])
        if k % every == 0:
            meas.append((k, x[0] + math.sqrt(r) * rng.standard_normal()))
    return pos, vel, meas


def run_cv(R: float, n: int = 3000, q: float = 0.5, r: float = 0.01, every: int = 5):
    pos, vel, meas = simulate_cv(n, q, r, every)
    e = np.random.default_rng(3).standard_normal(2)  # x0 ~ N(truth, P0), as the filter assumes
    node = KalmanFilterNode("kf", KalmanFilterNode.Params(model="constant_velocity", q=q, R={"position": R},
                                                          x0={"pos": pos[0] + e[0], "vel": vel[0] + e[1]}, P0=1.0))
    with Harness(node, periods={"kf": DT_NS}) as h:
        for k, z in meas:  # the measurement of step k is visible at step k (published just before it)
            h.feed("position", z, at=k * DT_NS - 1 if k else 0)
        h.run(until=n * DT_NS)
        ts = [k * DT_NS for k in range(n)]
        return h, signals(h, "kf", {"sim/pos": (ts, pos), "sim/vel": (ts, vel)}), meas


def test_kf_is_consistent_with_its_noise_and_fails_with_r_times_100():
    _, store, _ = run_cv(R=0.01)
    nees = check(store, kind="nees", signal="kf/estimate", truth={"pos": "sim/pos", "vel": "sim/vel"},
                 spacing="300ms", window=["1s", "30s"])
    nis = check(store, kind="nis", signal="kf/innovation_position")
    assert nees.passed and nis.passed, (nees.message, nis.message)
    assert abs(nees.value - 2) < 0.5 and abs(nis.value - 1) < 0.15
    _, bad, _ = run_cv(R=1.0)
    nees = check(bad, kind="nees", signal="kf/estimate", truth={"pos": "sim/pos", "vel": "sim/vel"},
                 spacing="300ms", window=["1s", "30s"])
    nis = check(bad, kind="nis", signal="kf/innovation_position")
    assert not nees.passed and not nis.passed
    assert "below the 95 % interval" in nees.message and "below the 95 % interval" in nis.message


def test_kf_constant_acceleration_is_consistent():
    """White jerk of spectral density q, its exact discretisation, position measured every other step."""
    n, q, r = 2000, 20.0, 1e-4
    rng = np.random.default_rng(9)
    F = np.array([[1, DT, DT * DT / 2], [0, 1, DT], [0, 0, 1]])
    Q = q * np.array([[DT ** 5 / 20, DT ** 4 / 8, DT ** 3 / 6], [DT ** 4 / 8, DT ** 3 / 3, DT ** 2 / 2],
                      [DT ** 3 / 6, DT ** 2 / 2, DT]])
    L = np.linalg.cholesky(Q)
    x, truth = np.array([0.0, 0.5, -0.2]), []
    for k in range(n):
        if k:
            x = F @ x + L @ rng.standard_normal(3)
        truth.append(x)
    truth = np.array(truth)
    x0 = truth[0] + np.sqrt([1e-4, 1e-2, 1e-2]) * rng.standard_normal(3)
    node = KalmanFilterNode("kf", KalmanFilterNode.Params(
        model="constant_acceleration", model_params={"unit": "m"}, q=q, R={"position": r},
        x0=dict(zip(("pos", "vel", "acc"), x0)), P0={"pos": 1e-4, "vel": 1e-2, "acc": 1e-2}))
    with Harness(node, periods={"kf": DT_NS}) as h:
        for k in range(2, n, 2):
            h.feed("position", truth[k, 0] + math.sqrt(r) * rng.standard_normal(), at=k * DT_NS - 1)
        h.run(until=n * DT_NS)
        ts = [k * DT_NS for k in range(n)]
        store = signals(h, "kf", {f"sim/{a}": (ts, truth[:, i]) for i, a in enumerate(("pos", "vel", "acc"))})
    assert [node.outputs[a].unit for a in ("pos", "vel", "acc")] == ["m", "m/s", "m/s^2"]
    nees = check(store, kind="nees", signal="kf/estimate", truth={a: f"sim/{a}" for a in ("pos", "vel", "acc")})
    nis = check(store, kind="nis", signal="kf/innovation_position")
    assert nees.passed and nis.passed, (nees.message, nis.message)


def test_kf_predicts_every_step_and_updates_when_a_measurement_arrives():
    h, _, meas = run_cv(R=0.01, n=200, every=5)
    innov = h.published("innovation_position")
    # the first measurement (published at 0) is seen at the step after it; the others at their own step
    assert [t for t, _ in innov] == [DT_NS] + [k * DT_NS for k, _ in meas[1:]]
    assert all(i.dim == 1 for _, i in innov)
    est = h.published("estimate")
    assert len(est) == 200  # one estimate per step
    # between two updates the position variance grows every step; at an update it drops
    updates = {t for t, _ in innov}
    for (t0, e0), (t1, e1) in zip(est[-10:], est[-9:]):
        grew = e1.P["pos"]["pos"] > e0.P["pos"]["pos"]
        assert grew == (t1 not in updates), t1
    assert h.values("pos")[-1] == est[-1][1].x["pos"]


def test_encoder_counts_through_wraps_give_the_unwrapped_angle_and_speed():
    cpr, speed = 16384, 40.0  # rad/s: 0.4 rad a step, a wrap every 16 steps
    node = KalmanFilterNode("kf", KalmanFilterNode.Params(
        model="constant_velocity", model_params={"counts_per_rev": cpr, "states": ["angle", "speed"]},
        q=1.0, R={"count": 1.0 / 12}, P0={"angle": 1.0, "speed": 100.0}))
    with Harness(node, periods={"kf": DT_NS}) as h:
        for k in range(300):
            h.feed("count", float(math.floor(speed * k * DT * cpr / (2 * math.pi)) % cpr), at=k * DT_NS)
        h.run(until=301 * DT_NS)
    assert h.values("speed")[-1] == pytest.approx(speed, rel=1e-4)
    assert h.values("angle")[-1] == pytest.approx(speed * 299 * DT, abs=2 * math.pi / cpr * 2)  # ~19 turns


# --- nonlinear: planar odometry, EKF and UKF ------------------------------------------------------------


def simulate_planar(n: int, drive: str, sv: float, qw: float, r_gyro: float, r_pose: tuple, seed: int = 11):
    """A base with noisy wheel-odometry velocity and a yaw rate that is a random walk: truth, inputs,
    a gyro every step and a pose every 10 steps."""
    rng = np.random.default_rng(seed)
    Qw = qw * np.array([[DT ** 3 / 3, DT ** 2 / 2], [DT ** 2 / 2, DT]])
    Lw = np.linalg.cholesky(Qw)
    x, y, psi, w = 0.0, 0.0, 3.0, 0.8  # starts near +pi: the heading wraps early
    truth = {k: [] for k in ("x", "y", "psi", "omega")}
    inputs, gyro, pose = [], [], []
    for k in range(n):
        v_body = (1.0 + 0.5 * math.sin(0.3 * k * DT), 0.3 * math.cos(0.2 * k * DT) if drive == "omni" else 0.0)
        if k:
            vx, vy = prev_v
            pm = psi + 0.5 * w * DT
            x += DT * (math.cos(pm) * vx - math.sin(pm) * vy)
            y += DT * (math.sin(pm) * vx + math.cos(pm) * vy)
            d = Lw @ rng.standard_normal(2)
            psi = math.remainder(psi + w * DT + d[0], 2 * math.pi)
            w += d[1]
        for key, val in zip(truth, (x, y, psi, w)):
            truth[key].append(val)
        # odometry of the motion from k to k+1, measured with noise
        inputs.append([v + sv * rng.standard_normal() for v in (v_body if drive == "omni" else v_body[:1])])
        prev_v = v_body
        gyro.append(w + math.sqrt(r_gyro) * rng.standard_normal())
        if k % 10 == 0:
            pose.append((k, [x + math.sqrt(r_pose[0]) * rng.standard_normal(), y + math.sqrt(r_pose[1]) * rng.standard_normal(),
                             math.remainder(psi + math.sqrt(r_pose[2]) * rng.standard_normal(), 2 * math.pi)]))
    return truth, inputs, gyro, pose


def run_planar(kind: str, drive: str, R_scale: float = 1.0, n: int = 2000, sv: float = 0.2, qw: float = 0.2,
               r_gyro: float = 0.1, r_pose: tuple = (0.001, 0.001, 0.001)):
    """The filter on a simulated run. (The noise makes the errors decorrelate within a second or so: with a
    gyro much better than the heading's random walk they wander for many seconds, and one 20 s run holds
    too few independent errors for a sharp NEES test.)"""
    truth, inputs, gyro, pose = simulate_planar(n, drive, sv, qw, r_gyro, r_pose)
    cls = FILTERS[kind]
    p0 = 0.01  # the initial state is drawn from N(truth, P0), as the filter assumes
    x0 = {k: v[0] + math.sqrt(p0) * e for (k, v), e in zip(truth.items(), np.random.default_rng(5).standard_normal(4))}
    node = cls("f", cls.Params(model="planar_odometry", model_params={"drive": drive},
                               q=[sv ** 2, qw], R={"gyro": r_gyro * R_scale, "pose": [r * R_scale for r in r_pose]},
                               x0=x0, P0=p0))
    names = ("vx", "vy") if drive == "omni" else ("v",)
    with Harness(node, periods={"f": DT_NS}) as h:
        for k in range(n):
            for name, v in zip(names, inputs[k]):
                h.feed(name, v, at=k * DT_NS)  # the motion from k to k+1, seen at step k+1
            if k:
                h.feed("gyro", gyro[k], at=k * DT_NS - 1)
        for k, z in pose:
            if k:
                for name, v in zip(("pose_x", "pose_y", "pose_psi"), z):
                    h.feed(name, v, at=k * DT_NS - 1)
        h.run(until=n * DT_NS)
        ts = [k * DT_NS for k in range(n)]
        return h, signals(h, "f", {f"sim/{k}": (ts, v) for k, v in truth.items()})


NEES_PLANAR = dict(kind="nees", signal="f/estimate", window=["1s", "20s"],
                   truth={"x": "sim/x", "y": "sim/y", "psi": {"signal": "sim/psi", "wrap": 2 * math.pi}, "omega": "sim/omega"})


@pytest.mark.parametrize("kind,drive", [("ekf", "unicycle"), ("ukf", "omni")])
def test_nonlinear_filters_are_consistent_on_planar_odometry(kind, drive):
    h, store = run_planar(kind, drive)
    results = [check(store, **NEES_PLANAR), check(store, kind="nis", signal="f/innovation_pose"),
               check(store, kind="nis", signal="f/innovation_gyro")]
    assert all(r.passed for r in results), [r.message for r in results]
    psi = h.values("psi")
    assert max(psi) <= math.pi and min(psi) >= -math.pi and max(psi) - min(psi) > 5  # wrapped through +-pi


@pytest.mark.parametrize("kind", ["ekf", "ukf"])
def test_nonlinear_filters_with_r_times_100_fail_the_checks(kind):
    _, store = run_planar(kind, "unicycle", R_scale=100.0, n=1000)
    nees = check(store, **NEES_PLANAR | {"window": ["1s", "10s"]})
    nis = check(store, kind="nis", signal="f/innovation_pose")
    assert not nees.passed and not nis.passed and "below" in nis.message


# --- the X3D model ------------------------------------------------------------------------------------


def test_x3d_model_integrates_the_rotated_accelerometer():
    """Pitched 0.1 rad nose down (NED/FRD) at hover thrust: the specific force along -z body accelerates the
    vehicle north by g tan(0.1) with no vertical acceleration."""
    g, pitch = 9.807, -0.1
    node = KalmanFilterNode("kf", KalmanFilterNode.Params(model="x3d_translational", R={"position": 0.01}))
    with Harness(node, periods={"kf": DT_NS}) as h:
        f = -g / math.cos(pitch)  # thrust / m along body -z (FRD)
        for port, v in (("ax", 0.0), ("ay", 0.0), ("az", f), ("roll", 0.0), ("pitch", pitch), ("yaw", 0.0)):
            h.feed(port, v)
        h.run(until=101 * DT_NS)  # steps 0..100: 1 s of prediction (the inputs fed at 0 describe 0 to 1)
    a = -g * math.tan(pitch)  # the nose-down pitch (negative in FRD) accelerates north
    assert h.values("vx")[-1] == pytest.approx(a * 1.0, rel=1e-9)
    assert h.values("x")[-1] == pytest.approx(0.5 * a, rel=1e-9)
    assert h.values("vz")[-1] == pytest.approx(0.0, abs=1e-9) and h.values("vy")[-1] == pytest.approx(0.0, abs=1e-12)


def test_x3d_filter_waits_for_its_control_inputs():
    node = KalmanFilterNode("kf", KalmanFilterNode.Params(model="x3d_translational", R={"position": 0.01}))
    with Harness(node, periods={"kf": DT_NS}) as h:
        h.feed("pos_x", 1.0)
        h.run(until=5 * DT_NS)
        assert h.published("estimate") == []


# --- configuration --------------------------------------------------------------------------------------


@pytest.mark.parametrize("params,message", [
    ({"model": "constant_velocity", "R": {"pose": 1.0}}, "no measurement group 'pose'; model 'constant_velocity' has: position"),
    ({"model": "planar_odometry", "R": {"pose": 1.0}}, "nonlinear: use an ekf or ukf node"),
    ({"model": "constant_velocity", "R": {"position": [1.0, 2.0]}}, "R.position: expected a variance, 1 variances or a 1x1 matrix"),
    ({"model": "constant_velocity", "R": {"position": -1.0}}, "must be symmetric positive definite"),
    ({"model": "constant_velocity", "R": {"position": 1.0}, "q": [1.0, 2.0]}, "takes 1 intensities"),
    ({"model": "constant_velocity", "R": {"position": 1.0}, "x0": {"speed": 1.0}}, "no state 'speed'"),
    ({"model": "constant_velocity", "R": {"position": 1.0}, "P0": {"pos": 1.0}}, "P0: no variance for vel"),
    ({"model": "kalman_nonsense", "R": {"position": 1.0}}, "unknown model 'kalman_nonsense'; known models: constant_velocity"),
    ({"model": "constant_velocity", "model_params": {"wheels": 3}, "R": {"position": 1.0}}, "bad model_params"),
])
def test_configuration_errors_name_what_is_wrong(params, message):
    with pytest.raises(NodeError, match=message.replace("(", r"\(").replace(")", r"\)")):
        KalmanFilterNode("kf", KalmanFilterNode.Params(**params)).setup()


def test_a_model_of_ones_own_beside_the_scenario(tmp_path):
    (tmp_path / "mymodels.py").write_text(
        "from hil.estimation.models import constant_velocity\n"
        "def shaft(q=2.0):\n    return constant_velocity(states=['theta', 'omega'], q=q)\n")
    node = UnscentedKalmanFilterNode("f", UnscentedKalmanFilterNode.Params(model="mymodels:shaft", R={"position": 0.01}))
    node.ctx.base_dir = str(tmp_path)
    with Harness(node, periods={"f": DT_NS}) as h:
        for k in range(50):
            h.feed("position", 0.5 * k * DT, at=k * DT_NS)
        h.run(until=51 * DT_NS)
    assert h.values("omega")[-1] == pytest.approx(0.5, rel=0.05)
