"""The X3D quadrotor C source FMU (fmus/x3d): closed-form checks of both profiles, ground contact, IMU,
determinism, FMU-state rollback and parameter validation.

Frames: world ENU (z up, ground at z = 0), body FLU.  See fmus/x3d/README.md.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from hil.drivers.plant.build import fmu_path  # noqa: E402

M, G, L = 0.54, 9.807, 0.225  # Table 2
B, D = 3.13e-5, 7.5e-7  # OS4 thrust / drag-torque coefficients
IXX, IYY, IZZ = 6.228e-3, 6.228e-3, 1.121e-2  # OS4 inertias
T_HOVER = M * G  # 5.29578 N
W_HOVER = math.sqrt(M * G / (4 * B))  # 205.666 rad/s

OUTPUTS = ["x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "qw", "qx", "qy", "qz", "p", "q", "r",
           "ax", "ay", "az", "gx", "gy", "gz", "thrust", "w1", "w2", "w3", "w4"]


@pytest.fixture(scope="module")
def fmu():
    path = fmu_path("x3d")
    md = read_model_description(str(path))
    unzipdir = extract(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return path, md, unzipdir, vr


class Sim:
    """A thin FMU2Slave wrapper: start values, integer parameters, inputs, then fixed communication steps."""

    def __init__(self, fmu, start=None, inputs=None, profile=0, seed=None, h=0.01):
        self.path, md, unzipdir, self.vr = fmu
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="x3d", instanceName="x3d")
        self.s.instantiate()
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        self.s.setInteger([self.vr["profile"]], [profile])
        if seed is not None:
            self.s.setInteger([self.vr["seed"]], [seed])
        self.set({**(start or {}), **(inputs or {})})
        self.s.exitInitializationMode()
        self.t, self.h = 0.0, h
        self._out_vrs = [self.vr[n] for n in OUTPUTS]

    def set(self, values: dict):
        if values:
            self.s.setReal([self.vr[k] for k in values], list(values.values()))

    def out(self) -> dict:
        o = dict(zip(OUTPUTS, self.s.getReal(self._out_vrs)))
        o["on_ground"] = bool(self.s.getBoolean([self.vr["on_ground"]])[0])
        return o

    def step(self, n=1):
        for _ in range(n):
            self.s.doStep(self.t, self.h)
            self.t += self.h
        return self.out()

    def run(self, duration, names=OUTPUTS):
        """Steps for `duration`; returns time and an array (steps x names) of the outputs after each step."""
        n = round(duration / self.h)
        ts, rows = [], []
        vrs = [self.vr[k] for k in names]
        for _ in range(n):
            self.s.doStep(self.t, self.h)
            self.t += self.h
            ts.append(self.t)
            rows.append(self.s.getReal(vrs))
        return np.array(ts), np.array(rows)

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


@pytest.fixture
def sim(fmu):
    made = []

    def make(**kw):
        s = Sim(fmu, **kw)
        made.append(s)
        return s

    yield make
    for s in made:
        s.close()


def test_validate_fmu(fmu):
    assert validate_fmu(str(fmu[0])) == []


def test_variables_and_units(fmu):
    md = fmu[1]
    by = {v.name: v for v in md.modelVariables}
    assert {n for n, v in by.items() if v.causality == "input"} == {
        "thrust_cmd", "p_cmd", "q_cmd", "r_cmd", "w1_cmd", "w2_cmd", "w3_cmd", "w4_cmd"}
    assert {n for n, v in by.items() if v.causality == "output"} == set(OUTPUTS) | {"on_ground"}
    units = {"thrust_cmd": "N", "p_cmd": "rad/s", "z": "m", "vz": "m/s", "yaw": "rad", "r": "rad/s",
             "az": "m/s2", "gz": "rad/s", "mass": "kg", "Izz": "kg.m2", "k_thrust": "N.s2", "tau_motor": "s"}
    for name, unit in units.items():
        assert by[name].unit == unit, name
    assert float(by["mass"].start) == M and float(by["g"].start) == G and float(by["arm_length"].start) == L


@pytest.mark.parametrize("profile", [0, 1])
def test_hover_holds_position_and_attitude(sim, profile):
    start = {"x0": 1.0, "y0": -2.0, "z0": 3.0, "yaw0": 0.3}
    if profile == 0:
        inputs = {"thrust_cmd": T_HOVER}
    else:
        inputs = {f"w{i}_cmd": W_HOVER for i in range(1, 5)}
    s = sim(start=start, inputs=inputs, profile=profile)
    _, y = s.run(5.0)
    col = {n: y[:, i] for i, n in enumerate(OUTPUTS)}
    for n, ref in [("x", 1.0), ("y", -2.0), ("z", 3.0), ("yaw", 0.3), ("roll", 0.0), ("pitch", 0.0)]:
        assert np.max(np.abs(col[n] - ref)) < 1e-9, n
    for n in ["vx", "vy", "vz", "p", "q", "r"]:
        assert np.max(np.abs(col[n])) < 1e-9, n
    assert np.allclose(col["thrust"], T_HOVER, rtol=1e-12)
    # the accelerometer reads +g along z_B (thrust / m) while hovering
    assert np.allclose(col["az"], G, atol=1e-9) and np.max(np.abs(col["ax"])) < 1e-9
    if profile == 1:
        assert np.allclose(col["w1"], W_HOVER, rtol=1e-12)
    assert not s.out()["on_ground"]


def test_free_fall_then_rest_on_ground(sim):
    z0 = 10.0
    s = sim(start={"z0": z0}, inputs={"thrust_cmd": 0.0}, h=0.001)
    t, y = s.run(2.5, names=["z", "vz", "az"])
    t_hit = math.sqrt(2 * z0 / G)  # 1.428 s
    before = t < t_hit - 1e-3
    assert np.max(np.abs(y[before, 0] - (z0 - 0.5 * G * t[before] ** 2))) < 1e-9
    assert np.max(np.abs(y[before, 1] + G * t[before])) < 1e-9
    assert np.max(np.abs(y[before, 2])) < 1e-12  # free fall: zero specific force
    assert np.min(y[:, 0]) >= 0.0  # never below the ground
    after = t > t_hit + 2e-3
    assert np.all(y[after, 0] == 0.0) and np.all(y[after, 1] == 0.0)
    assert np.allclose(y[after, 2], G, atol=1e-12)  # resting: specific force +g up
    assert s.out()["on_ground"]


def test_takeoff_from_ground(sim):
    s = sim(inputs={"thrust_cmd": 0.99 * T_HOVER})
    o = s.step(100)
    assert o["on_ground"] and o["z"] == 0.0 and o["vz"] == 0.0
    s.set({"thrust_cmd": T_HOVER + 0.54})  # 1 m/s^2 net upwards
    t0 = s.t
    o = s.step(100)
    assert not o["on_ground"]
    assert o["z"] == pytest.approx(0.5 * 1.0 * (s.t - t0) ** 2, rel=1e-9)


def test_constant_yaw_rate_closed_form(sim):
    s = sim(start={"z0": 1.0, "yaw0": 0.2}, inputs={"thrust_cmd": T_HOVER, "r_cmd": 1.5})
    t, y = s.run(3.0, names=["yaw", "roll", "pitch", "r", "gz", "z"])
    expected = np.angle(np.exp(1j * (0.2 + 1.5 * t)))  # wrapped to (-pi, pi]
    assert np.max(np.abs(y[:, 0] - expected)) < 1e-9
    assert np.max(np.abs(y[:, 1:3])) < 1e-12
    assert np.all(y[:, 3] == 1.5) and np.all(y[:, 4] == 1.5)
    assert np.max(np.abs(y[:, 5] - 1.0)) < 1e-9
    # saturation of the yaw-rate command (rate_max_r = 1.75 rad/s)
    s.set({"r_cmd": 5.0})
    assert s.step()["r"] == 1.75


def test_thrust_excess_closed_form_acceleration(sim):
    dT = 0.1
    s = sim(start={"z0": 2.0}, inputs={"thrust_cmd": T_HOVER + dT})
    t, y = s.run(2.0, names=["z", "vz", "az"])
    a = dT / M
    assert np.max(np.abs(y[:, 0] - (2.0 + 0.5 * a * t**2))) < 1e-9
    assert np.max(np.abs(y[:, 1] - a * t)) < 1e-9
    assert np.allclose(y[:, 2], (T_HOVER + dT) / M, atol=1e-9)


def test_pitch_rate_tilts_thrust_towards_plus_x(sim):
    """ENU/FLU: positive pitch (about +y_B, nose down) accelerates towards +x; closed form for theta = q t at
    thrust T: x(t) = (T/m) (t - sin(q t)/q) / q."""
    qc = 0.2
    s = sim(start={"z0": 5.0}, inputs={"thrust_cmd": T_HOVER, "q_cmd": qc})
    t, y = s.run(1.0, names=["x", "y", "z", "pitch"])
    a = T_HOVER / M
    assert np.max(np.abs(y[:, 0] - a * (t - np.sin(qc * t) / qc) / qc)) < 1e-9
    assert np.max(np.abs(y[:, 2] - (5.0 + a * (1 - np.cos(qc * t)) / qc**2 - 0.5 * G * t**2))) < 1e-9
    assert np.max(np.abs(y[:, 1])) < 1e-12 and y[-1, 0] > 0
    assert np.max(np.abs(y[:, 3] - qc * t)) < 1e-9
    # positive roll rate: the left side rises, the vehicle accelerates towards -y
    s2 = sim(start={"z0": 5.0}, inputs={"thrust_cmd": T_HOVER, "p_cmd": qc})
    o = s2.step(100)
    assert o["y"] < -0.01 and abs(o["x"]) < 1e-12 and o["roll"] == pytest.approx(qc, abs=1e-9)


def test_profile1_equal_rotor_speeds_no_angular_acceleration(sim):
    w = 1.1 * W_HOVER
    s = sim(start={"z0": 1.0, "roll0": 0.1, "yaw0": -0.4},
            inputs={f"w{i}_cmd": w for i in range(1, 5)}, profile=1)
    t, y = s.run(1.0)
    col = {n: y[:, i] for i, n in enumerate(OUTPUTS)}
    for n in ["p", "q", "r"]:
        assert np.max(np.abs(col[n])) < 1e-12, n
    assert np.max(np.abs(col["roll"] - 0.1)) < 1e-12 and np.max(np.abs(col["yaw"] + 0.4)) < 1e-12
    # the tilted thrust: z'' = 4 b w^2 cos(roll) / m - g, y'' = -4 b w^2 sin(roll) / m
    T = 4 * B * w * w
    az = T * math.cos(0.1) / M - G
    assert np.max(np.abs(col["z"] - (1.0 + 0.5 * az * t**2))) < 1e-9
    ay = -T * math.sin(0.1) * math.cos(-0.4) / M
    assert np.max(np.abs(col["y"] - 0.5 * ay * t**2)) < 1e-9


@pytest.mark.parametrize("axis", ["roll", "pitch", "yaw"])
def test_profile1_differential_torque_signs(sim, axis):
    """'+' layout in FLU: rotor 1 at +x, 2 at +y, 3 at -x, 4 at -y; rotors 1/3 spin about +z_B, 2/4 about -z_B.
    The total thrust is kept at hover (sum of w^2 constant); rotors start at their commands (tau_motor = 0)."""
    dw2 = 0.05 * W_HOVER**2
    w2 = [W_HOVER**2] * 4
    if axis == "roll":  # w2 > w4: +x_B torque l b (w2^2 - w4^2)
        w2[1] += dw2; w2[3] -= dw2
        rate, acc = "p", L * B * 2 * dw2 / IXX
    elif axis == "pitch":  # w3 > w1: +y_B torque l b (w3^2 - w1^2)
        w2[2] += dw2; w2[0] -= dw2
        rate, acc = "q", L * B * 2 * dw2 / IYY
    else:  # w2, w4 > w1, w3: +z_B torque d (-w1^2 + w2^2 - w3^2 + w4^2)
        w2 = [W_HOVER**2 - dw2, W_HOVER**2 + dw2, W_HOVER**2 - dw2, W_HOVER**2 + dw2]
        rate, acc = "r", D * 4 * dw2 / IZZ
    s = sim(start={"z0": 10.0, "tau_motor": 0.0},
            inputs={f"w{i + 1}_cmd": math.sqrt(w2[i]) for i in range(4)}, profile=1, h=0.001)
    t, y = s.run(0.05, names=["p", "q", "r", "roll", "pitch", "yaw", "vx", "vy"])
    col = dict(zip(["p", "q", "r", "roll", "pitch", "yaw", "vx", "vy"], y.T))
    assert acc > 0
    # omega(t) = acc t at first (gyroscopic coupling is second order here)
    np.testing.assert_allclose(col[rate], acc * t, rtol=2e-3)
    angle = {"p": "roll", "q": "pitch", "r": "yaw"}[rate]
    assert col[angle][-1] > 0
    others = [n for n in "pqr" if n != rate]
    assert np.max(np.abs(np.stack([col[n] for n in others]))) < 2e-3 * np.max(np.abs(col[rate]))
    if axis == "yaw":
        assert np.max(np.abs(col["vx"])) < 1e-12 and np.max(np.abs(col["vy"])) < 1e-12
    else:
        s.step(300)  # positive roll -> -y; positive pitch (nose down) -> +x
        o = s.out()
        assert (o["vy"] < 0) if axis == "roll" else (o["vx"] > 0)


def test_profile1_rotor_time_constant(sim):
    tau = 0.02
    s = sim(start={"z0": 10.0, "tau_motor": tau}, inputs={f"w{i}_cmd": W_HOVER for i in range(1, 5)},
            profile=1, h=0.001)
    s.set({f"w{i}_cmd": W_HOVER + 20.0 for i in range(1, 5)})
    t, y = s.run(0.1, names=["w1", "w3"])
    np.testing.assert_allclose(y[:, 0], W_HOVER + 20.0 * (1 - np.exp(-t / tau)), rtol=0, atol=1e-6)  # RK4, dt/tau = 0.05
    np.testing.assert_array_equal(y[:, 0], y[:, 1])


def test_imu_at_rest_on_ground(sim):
    s = sim(start={"roll0": 0.0, "accel_bias_x": 0.05, "gyro_bias_z": -0.01})
    o = s.step(50)
    assert o["on_ground"] and o["z"] == 0.0
    assert o["az"] == pytest.approx(G, abs=1e-12)
    assert o["ax"] == pytest.approx(0.05, abs=1e-12) and o["ay"] == pytest.approx(0.0, abs=1e-12)
    assert o["gx"] == 0.0 and o["gy"] == 0.0 and o["gz"] == pytest.approx(-0.01, abs=1e-15)
    # on a 0.2 rad roll tilt at rest, gravity projects onto +y_B and +z_B
    s2 = sim(start={"roll0": 0.2})
    o2 = s2.step(10)
    assert o2["ay"] == pytest.approx(G * math.sin(0.2), abs=1e-12)
    assert o2["az"] == pytest.approx(G * math.cos(0.2), abs=1e-12)


def _noisy_run(fmu, seed):
    s = Sim(fmu, start={"z0": 1.0, "accel_noise_std": 0.1, "gyro_noise_std": 0.01},
            inputs={"thrust_cmd": T_HOVER}, seed=seed, h=0.005)
    try:
        return s.run(10.0, names=["ax", "ay", "az", "gx", "gy", "gz", "z"])[1]
    finally:
        s.close()


def test_imu_noise_seeded_and_reproducible(fmu):
    a, b, c = _noisy_run(fmu, 7), _noisy_run(fmu, 7), _noisy_run(fmu, 8)
    assert a.tobytes() == b.tobytes()  # bit-identical
    assert not np.array_equal(a[:, :6], c[:, :6])
    assert np.array_equal(a[:, 6], c[:, 6])  # the noise does not disturb the dynamics
    assert np.std(a[:, :3], axis=0) == pytest.approx([0.1] * 3, rel=0.05)
    assert np.std(a[:, 3:6], axis=0) == pytest.approx([0.01] * 3, rel=0.05)
    assert np.mean(a[:, 2]) == pytest.approx(G, abs=0.01)
    assert abs(np.corrcoef(a[:, 0], a[:, 1])[0, 1]) < 0.05


@pytest.mark.parametrize("profile", [0, 1])
def test_fmu_state_rollback_is_exact(fmu, sim, profile):
    inputs = {"thrust_cmd": T_HOVER + 0.3, "p_cmd": 0.1, "r_cmd": 0.2} if profile == 0 else \
        {"w1_cmd": W_HOVER, "w2_cmd": W_HOVER + 3, "w3_cmd": W_HOVER + 1, "w4_cmd": W_HOVER}
    s = sim(start={"z0": 2.0, "accel_noise_std": 0.2, "gyro_noise_std": 0.02, "tau_rate": 0.03},
            inputs=inputs, profile=profile, seed=3)
    s.step(50)
    state = s.s.getFMUstate()
    t_saved = s.t
    _, first = s.run(0.5)
    s.s.setFMUstate(state)
    s.t = t_saved
    _, second = s.run(0.5)
    assert first.tobytes() == second.tobytes()
    # serialised state round trip
    blob = s.s.serializeFMUstate(state)
    s.s.freeFMUstate(state)
    restored = s.s.deSerializeFMUstate(blob)
    s.s.setFMUstate(restored)
    s.t = t_saved
    _, third = s.run(0.5)
    s.s.freeFMUstate(restored)
    assert first.tobytes() == third.tobytes()


def test_communication_step_does_not_change_result(sim):
    """h = 0.1 s is integrated as 100 RK4 substeps of 1 ms: the same as 100 steps of h = 1 ms."""
    inputs = {"thrust_cmd": T_HOVER + 0.2, "p_cmd": 0.3, "q_cmd": -0.2, "r_cmd": 0.5}
    a = sim(start={"z0": 1.0}, inputs=inputs, h=0.1).step(20)
    b = sim(start={"z0": 1.0}, inputs=inputs, h=0.001).step(2000)
    for n in OUTPUTS:
        assert a[n] == pytest.approx(b[n], abs=1e-9), n


@pytest.mark.parametrize("name,value,message", [
    ("mass", -1.0, "mass"), ("Izz", 0.0, "Izz"), ("z0", -0.5, "z0"), ("max_substep", 0.0, "max_substep"),
    ("accel_noise_std", -0.1, "accel_noise_std")])
def test_invalid_parameters_fail_initialization(fmu, capsys, name, value, message):
    path, md, unzipdir, vr = fmu
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="x3d", instanceName="bad")
    s.instantiate()
    try:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal([vr[name]], [value])
        with pytest.raises(FMICallException) as e:
            s.exitInitializationMode()
        assert e.value.status == 3  # fmi2Error
        out = capsys.readouterr().out
        assert "[ERROR]" in out and message in out and "invalid parameters" in out
        with pytest.raises(FMICallException):
            s.doStep(0.0, 0.01)
    finally:
        s.freeInstance()


def test_invalid_profile_and_late_fixed_parameter(fmu, capsys):
    path, md, unzipdir, vr = fmu
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="x3d", instanceName="bad")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setInteger([vr["profile"]], [2])
    with pytest.raises(FMICallException):
        s.exitInitializationMode()
    assert "profile = 2" in capsys.readouterr().out
    s.freeInstance()

    s = Sim(fmu)
    try:
        with pytest.raises(FMICallException):
            s.s.setReal([vr["mass"]], [1.0])  # fixed: only before initialization ends
        assert "fixed parameter" in capsys.readouterr().out
        s.s.setReal([vr["gyro_bias_x"]], [0.5])  # tunable: allowed during simulation
        assert s.step()["gx"] == 0.5
        with pytest.raises(FMICallException):
            s.s.setReal([vr["z"]], [1.0])  # outputs cannot be set
    finally:
        s.close()


def test_profile0_rate_loop_lag(sim):
    tau = 0.05
    s = sim(start={"z0": 5.0, "tau_rate": tau}, inputs={"thrust_cmd": T_HOVER, "p_cmd": 0.2}, h=0.001)
    s.set({"p_cmd": 0.5})
    t, y = s.run(0.2, names=["p", "gx"])
    np.testing.assert_allclose(y[:, 0], 0.2 + 0.3 * (1 - np.exp(-t / tau)), rtol=0, atol=1e-8)
    np.testing.assert_array_equal(y[:, 0], y[:, 1])


# The linearised hover model of profile 0 given in fmus/x3d/README.md, at yaw 0:
# x = [x y z roll pitch yaw vx vy vz], u = [p_cmd q_cmd r_cmd thrust_cmd - m g].
def readme_linear_model(m=M, g=G, drag=(0.0, 0.0, 0.0), k_omega=1.0):
    A = np.zeros((9, 9))
    A[0, 6] = A[1, 7] = A[2, 8] = 1.0
    A[6, 4] = g    # vx' = +g pitch (ENU/FLU: positive pitch = nose down)
    A[7, 3] = -g   # vy' = -g roll
    A[6, 6], A[7, 7], A[8, 8] = -drag[0] / m, -drag[1] / m, -drag[2] / m
    Bm = np.zeros((9, 4))
    Bm[3, 0] = Bm[4, 1] = Bm[5, 2] = k_omega
    Bm[8, 3] = 1.0 / m
    return A, Bm


def test_linearised_hover_model_matches_fmu(fmu):
    """Finite-difference Jacobian of the FMU's one-step map at hover equals I + h (A, B) of the README."""
    states = ["x0", "y0", "z0", "roll0", "pitch0", "yaw0", "vx0", "vy0", "vz0"]
    outs = ["x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz"]
    inputs = ["p_cmd", "q_cmd", "r_cmd", "thrust_cmd"]
    drag = (0.1, 0.2, 0.25)
    base_start = {"z0": 5.0, "drag_x": drag[0], "drag_y": drag[1], "drag_z": drag[2]}
    base_in = {"p_cmd": 0.0, "q_cmd": 0.0, "r_cmd": 0.0, "thrust_cmd": T_HOVER}
    h, eps = 1e-4, 1e-4

    def phi(start, inp):
        s = Sim(fmu, start={**base_start, **start}, inputs={**base_in, **inp}, h=h)
        try:
            o = s.step()
        finally:
            s.close()
        return np.array([o[n] for n in outs])

    x0 = np.array([0, 0, 5.0, 0, 0, 0, 0, 0, 0])
    f0 = phi({}, {})
    assert np.allclose(f0, x0, atol=1e-12)  # hover is an equilibrium
    A_fd = np.column_stack([(phi({k: x0[j] + eps}, {}) - f0) / eps for j, k in enumerate(states)])
    B_fd = np.column_stack([(phi({}, {k: base_in[k] + eps}) - f0) / eps for k in inputs])
    A, Bm = readme_linear_model(drag=drag)
    np.testing.assert_allclose((A_fd - np.eye(9)) / h, A, atol=2e-3)
    np.testing.assert_allclose(B_fd / h, Bm, atol=2e-3)
    # and it is the controllable 9-state / 4-input model the LQR node designs on
    ctrb = np.hstack([np.linalg.matrix_power(A, k) @ Bm for k in range(9)])
    assert np.linalg.matrix_rank(ctrb) == 9
