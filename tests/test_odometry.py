"""Wheel odometry (hil.systems.odometry.odometer, hil.systems.odometry.vive) and the odometer_deck FMU's deck motion:
the errata's kinematics, the nodes on the harness with counts from the generic wheel model, the VIVE
platform-frame transform, the pose error, and the FMU's seeded deck motion."""

import math

import numpy as np
import pytest

from hil.bus.schemas import Pose2D
from hil.drivers.fmu.node import FmuNode
from hil.systems.odometry.odometer import GyroBaseline, PoseError, WheelOdometer, arc, orthogonal_layout, wheel_jacobian
from hil.systems.odometry.vive import ViveTrackers
from hil.node import Node, NodeError
from hil.testing import Harness

L, R, CPR = 0.15, 0.0254, 16384
BETA = [0.0, -90.0, 180.0, 90.0]


def jacobian(signs=(1, 1, 1, 1), offset=(0.0, 0.0)):
    pos, u = orthogonal_layout(np.full(4, L), np.array(BETA), offset)
    return wheel_jacobian(pos, u, np.array(signs, float))


def test_convention_a_least_squares_is_the_papers_averaging_with_the_corrected_heading():
    J = jacobian()
    np.testing.assert_allclose(J, [[0, 1, L], [1, 0, L], [0, -1, L], [-1, 0, L]], atol=1e-15)
    dl = np.array([0.3, -0.2, 0.1, 0.7])
    dx, dy, dpsi = np.linalg.pinv(J) @ dl
    # digest A2.2, convention A: dx_b = (dl2 - dl4)/2, dy_b = (dl1 - dl3)/2, psi = sum / (4L) (not Eq. 12)
    assert (dx, dy, dpsi) == pytest.approx(((dl[1] - dl[3]) / 2, (dl[0] - dl[2]) / 2, dl.sum() / (4 * L)))


def test_convention_b_heading_is_eq_12():
    J = jacobian(signs=(1, 1, -1, -1))
    l1, l2, l3, l4 = dl = np.array([0.3, -0.2, 0.1, 0.7])
    dx, dy, dpsi = np.linalg.pinv(J) @ dl
    assert dpsi == pytest.approx((l1 + l2 - l3 - l4) / (4 * L))  # the paper's Eq. (12)
    assert (dx, dy) == pytest.approx(((l2 + l4) / 2, (l1 + l3) / 2))  # so (13)/(14) cannot hold as printed


def test_world_increment_is_a_rotation_not_the_printed_eq_14():
    # heading 90 deg (CCW): a step along the body x axis goes to world +Y
    assert arc(math.pi / 2, 1.0, 0.0, 0.0) == pytest.approx((0.0, 1.0), abs=1e-15)
    # Eq. (14) as printed, dY = dy_b cos(th) - dx_b sin(th), would send it to -Y (erratum D1)
    assert 0.0 * math.cos(math.pi / 2) - 1.0 * math.sin(math.pi / 2) == -1.0
    # a constant twist is an exact arc: a quarter circle of radius 1
    assert arc(0.0, math.pi / 2, 0.0, math.pi / 2) == pytest.approx((1.0, 1.0), abs=1e-12)


class Counts(Node):
    """Wheel counts (wrapping at 16384) of a chassis following a constant body twist from t = 0."""

    def __init__(self, name, twist, signs=(1, 1, 1, 1), wheels=(1, 2, 3, 4), gyro=None):
        super().__init__(name)
        self.twist, self.signs, self.wheels, self.gyro = twist, signs, wheels, gyro

    def setup(self):
        self.outs = {n: self.output(f"count_{n}") for n in self.wheels}
        self.gyro_out = self.output("gyro") if self.gyro is not None else None
        self.J = jacobian(self.signs)

    def rolled(self, t):
        """Each wheel's rolling distance at t: the body twist integrated (the wheel's arm turns with it)."""
        vx, vy, w = self.twist
        return self.J @ np.array([vx * t, vy * t, w * t])

    def step(self, t):
        s = t / 1e9
        for n, port in self.outs.items():
            port.publish(value=math.floor(self.rolled(s)[n - 1] / R * CPR / (2 * math.pi)) % CPR)
        if self.gyro_out is not None:
            self.gyro_out.publish(value=self.gyro)


def run_odometer(node, twist, until="2001ms", **counts):
    src = Counts("src", twist, **counts)
    wires = [f"src/count_{n} -> {node.name}/count_{n}" for n in src.wheels]
    if src.gyro is not None:
        wires.append(f"src/gyro -> {node.name}/gyro")
    h = Harness([src, node], wires=wires, periods={"src": "5ms", node.name: "5ms"}, offsets={node.name: "1ms"})
    with h:
        h.run(until=until)
    return h


@pytest.mark.parametrize("signs", [(1, 1, 1, 1), (1, 1, -1, -1)], ids=["convention A", "convention B"])
def test_odometer_follows_an_arc_through_wrapping_counts(signs):
    # body velocity (0.6, 0.2) m/s while turning at 0.8 rad/s: 3.8 wheel turns a second, counts wrap
    vx, vy, w = 0.6, 0.2, 0.8
    node = WheelOdometer("odo", WheelOdometer.Params(signs=list(signs)))
    h = run_odometer(node, (vx, vy, w), signs=signs)
    pose = h.last("odo/pose")
    t = h.published("odo/pose")[-1][0] - 1_000_000  # the counts of the step before
    s = t / 1e9
    # exact arc of the body twist from the origin
    x, y = arc(0.0, vx * s, vy * s, w * s)
    q = 2 * math.pi * R / CPR  # one count of rolling
    assert pose.psi == pytest.approx(w * s, abs=2 * q / L)
    assert (pose.x, pose.y) == pytest.approx((x, y), abs=5 * q)
    twist = h.last("odo/twist")
    assert (twist.vx, twist.vy, twist.omega) == pytest.approx((vx, vy, w), abs=0.01)
    assert h.values("odo/x")[-1] == pose.x and h.values("odo/omega")[-1] == twist.omega


def test_gyro_baseline_takes_its_heading_from_the_gyro():
    # the wheels see a straight run along x; the gyro says the chassis turns at 0.1 rad/s (as on a
    # turning deck): the baseline bends its path, the four-wheel odometer does not
    gyro = GyroBaseline("gyro_odo")
    h = run_odometer(gyro, (0.5, 0.0, 0.0), wheels=(1, 2), gyro=0.1)
    pose = h.last("gyro_odo/pose")
    assert pose.psi == pytest.approx(0.1 * 2.0, abs=0.002)
    assert pose.y > 0.04  # 1 m along a heading that grew to 0.2 rad
    odo = run_odometer(WheelOdometer("odo"), (0.5, 0.0, 0.0))
    assert abs(odo.last("odo/pose").y) < 1e-4 and odo.last("odo/pose").psi == pytest.approx(0.0, abs=1e-4)


def test_layouts_that_cannot_observe_the_pose_are_refused():
    with pytest.raises(NodeError, match="rank 2 of 3"):
        WheelOdometer("odo", WheelOdometer.Params(beta_deg=[0.0, 180.0], signs=[1.0, 1.0])).setup()
    with pytest.raises(NodeError, match="roll in parallel"):
        GyroBaseline("g", GyroBaseline.Params(wheels=[1, 3])).setup()
    with pytest.raises(ValueError, match="signs"):
        WheelOdometer("odo", WheelOdometer.Params(signs=[1.0, 2.0, 1.0, 1.0])).setup()


class Poses(Node):
    """Publishes x, y, psi (and the reference's) from functions of t."""

    def __init__(self, name, est, ref):
        super().__init__(name)
        self.est, self.ref = est, ref

    def setup(self):
        self.o = {k: self.output(k) for k in ("x", "y", "psi", "x_ref", "y_ref", "psi_ref")}

    def step(self, t):
        for (k, v) in zip(("x", "y", "psi"), self.est(t)):
            self.o[k].publish(value=v)
        for (k, v) in zip(("x_ref", "y_ref", "psi_ref"), self.ref(t)):
            self.o[k].publish(value=v)


def test_pose_error_distance_heading_rms_max_and_delay():
    # the estimate is the reference of 10 ms before, 3 cm off in y, heading across +-pi
    ref = lambda t: (t / 1e9, 0.0, math.pi - 0.01)  # noqa: E731
    est = lambda t: ((t - 10_000_000) / 1e9, 0.03, -math.pi + 0.01)  # noqa: E731
    src = Poses("src", est, ref)
    err = PoseError("err", PoseError.Params(delay="10ms"))
    wires = [f"src/{k} -> err/{k}" for k in ("x", "y", "psi", "x_ref", "y_ref", "psi_ref")]
    h = Harness([src, err], wires=wires, periods={"src": "1ms", "err": "1ms"})
    with h:
        h.run(until="100ms")
    assert h.values("err/distance")[-1] == pytest.approx(0.03, abs=1e-12)
    assert h.values("err/heading")[-1] == pytest.approx(0.02, abs=1e-12)  # wrapped, not 2 pi - 0.02
    assert h.values("err/rms")[-1] == pytest.approx(0.03) and h.values("err/max")[-1] == pytest.approx(0.03)
    # the first estimates have no reference 10 ms before them: nothing is published for them
    assert h.published("err/distance")[0][0] == 11_000_000


class Trackers(Node):
    def __init__(self, name, chassis, platform):
        super().__init__(name)
        self.chassis, self.platform = chassis, platform

    def setup(self):
        self.o = {k: self.output(k) for k in ("x_w", "y_w", "psi_w", "deck_x", "deck_y", "deck_psi")}

    def step(self, t):
        for k, v in zip(("x_w", "y_w", "psi_w"), self.chassis(t / 1e9)):
            self.o[k].publish(value=v)
        for k, v in zip(("deck_x", "deck_y", "deck_psi"), self.platform(t / 1e9)):
            self.o[k].publish(value=v)


def vive_run(chassis, platform, **params):
    v = ViveTrackers("vive", ViveTrackers.Params(platform=True, **params))
    h = Harness([Trackers("src", chassis, platform), v],
                wires=[f"src/{k} -> vive/{k}" for k in ("x_w", "y_w", "psi_w", "deck_x", "deck_y", "deck_psi")],
                periods={"src": "5ms", "vive": "5ms"}, offsets={"vive": "1ms"})
    with h:
        h.run(until="1s")
    return h


def test_vive_platform_frame_is_blind_to_the_platforms_own_motion():
    # the chassis sits still on the platform 1 m from its tracker while the platform turns about its
    # tracker and slides: the truth stays at the start pose
    def platform(t):
        return 2.0 + 0.3 * t, -1.0 + 0.1 * t, 0.5 * t

    def chassis(t):
        px, py, yaw = platform(t)
        return px + math.cos(yaw), py + math.sin(yaw), yaw + 0.2

    h = vive_run(chassis, platform, noise_std=0.0, yaw_noise_std=0.0)
    assert max(abs(v) for v in h.values("vive/x") + h.values("vive/y") + h.values("vive/psi")) < 1e-12
    # the chassis driving 1 m along its heading on a turning platform reads 1 m ahead in the start frame
    h = vive_run(lambda t: (math.cos(0.5 * t) * (1 + t), math.sin(0.5 * t) * (1 + t), 0.5 * t),
                 lambda t: (0.0, 0.0, 0.5 * t), noise_std=0.0, yaw_noise_std=0.0)
    last = h.last("vive/pose")
    t = h.published("vive/pose")[-1][0] / 1e9 - 0.001
    assert (last.x, last.y, last.psi) == pytest.approx((t, 0.0, 0.0), abs=1e-12)


def test_vive_noise_is_sub_millimetre_and_seeded():
    def still(t):
        return 1.0, 2.0, 0.3

    a = vive_run(still, lambda t: (0.0, 0.0, 0.0)).values("vive/x")
    b = vive_run(still, lambda t: (0.0, 0.0, 0.0)).values("vive/x")
    assert a == b and 1e-4 < float(np.std(a)) < 2e-3


def plant_run(params, until="20s", **inputs):
    deck = FmuNode("deck", FmuNode.Params(fmu="odometer_deck", parameters=params))

    class Const(Node):
        def setup(self):
            self.o = {k: self.output(k) for k in inputs}

        def step(self, t):
            for k, v in inputs.items():
                self.o[k].publish(value=v)

    nodes = [deck] + ([Const("in")] if inputs else [])
    h = Harness(nodes, wires=[f"in/{k} -> deck/{k}" for k in inputs], periods={"deck": "5ms", "in": "5ms"})
    with h:
        h.run(until=until)
    return h


def test_deck_motion_is_bounded_starts_level_and_is_seeded():
    waves = {"wave_tilt": 0.0873, "wave_heave": 0.02, "wave_shift": 0.4, "wave_yaw": 0.5, "wave_freq": 0.2,
             "wave_seed": 7}
    h = plant_run(waves)
    roll, pitch = np.array(h.values("deck/deck_roll")), np.array(h.values("deck/deck_pitch"))
    assert roll[0] == 0.0 and pitch[0] == 0.0 and h.values("deck/deck_psi")[0] == 0.0
    assert 0.05 < np.abs(roll).max() <= 0.0873 and 0.05 < np.abs(pitch).max() <= 0.0873
    assert 0.2 < np.abs(h.values("deck/deck_psi")).max() <= 1.0 and np.abs(h.values("deck/deck_x")).max() <= 0.8
    again = plant_run(waves)
    other = plant_run({**waves, "wave_seed": 8})
    assert again.values("deck/deck_roll") == h.values("deck/deck_roll")
    assert other.values("deck/deck_roll") != h.values("deck/deck_roll")
    # the wheels still see only the chassis on the deck: none moves, none turns
    assert all(v == 0.0 for n in (1, 2, 3, 4) for v in h.values(f"deck/phi_{n}"))


def test_deck_yaw_motion_reaches_the_gyro():
    h = plant_run({"wave_yaw": 0.5, "wave_freq": 0.2, "wave_seed": 3}, until="5s")
    psi = np.array(h.values("deck/deck_psi"))
    rate = np.array(h.values("deck/gyro_z"))
    # the gyro reads the analytic yaw rate: its integral (trapezoid, 5 ms) is the deck's yaw
    integral = np.concatenate([[0.0], np.cumsum((rate[1:] + rate[:-1]) / 2 * 0.005)])
    np.testing.assert_allclose(integral, psi, atol=2e-5)
    assert np.abs(psi).max() > 0.2
