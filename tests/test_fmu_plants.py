"""Physics and FMI-conformance tests of the C plant FMUs in fmus/ (built on demand into build/fmus/).

Each test drives the FMU through fmpy (FMU2Slave or simulate_fmu) and checks against closed forms.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from scipy.linalg import expm

from hil.drivers.plant.build import FMUS_DIR, discover, fmu_path

PLANTS = ["dc_motor", "omni_base", "odometer_deck", "dual_arms"]

_unzipped: dict[str, tuple] = {}


def _unzip(name: str):
    if name not in _unzipped:
        path = fmu_path(name)
        _unzipped[name] = (path, read_model_description(str(path)), extract(str(path)))
    return _unzipped[name]


class Plant:
    """A thin FMU2Slave wrapper: set parameters, step, read by name."""

    def __init__(self, name: str, **params: float):
        path, md, unz = _unzip(name)
        self.md = md
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unz,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        if params:
            self.set(**params)
        self.fmu.exitInitializationMode()
        self.t = 0.0

    def set(self, **values: float) -> None:
        self.fmu.setReal([self.vr[k] for k in values], [float(v) for v in values.values()])

    def get(self, *names: str):
        vals = self.fmu.getReal([self.vr[n] for n in names])
        return vals[0] if len(names) == 1 else vals

    def run(self, duration: float, h: float = 1e-3) -> None:
        n = round(duration / h)
        for _ in range(n):
            self.fmu.doStep(self.t, h)
            self.t += h

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture
def plant():
    made: list[Plant] = []

    def make(name: str, **params: float) -> Plant:
        p = Plant(name, **params)
        made.append(p)
        return p

    yield make
    for p in made:
        p.close()


# --------------------------------------------------------------------------- conformance, every FMU


@pytest.mark.parametrize("name", sorted(discover()))
def test_every_fmu_passes_fmpy_validation(name):
    assert validate_fmu(str(fmu_path(name))) == []


@pytest.mark.parametrize("name", PLANTS)
def test_model_description_follows_convention(name):
    path, md, _ = _unzip(name)
    assert path == FMUS_DIR.parent / "build" / "fmus" / f"{name}.fmu"
    assert md.fmiVersion == "2.0" and md.coSimulation.modelIdentifier == name
    assert md.coSimulation.canGetAndSetFMUstate
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.type == "Real"
        assert v.description, f"{v.name} undocumented"
        if v.name not in ("contact", "wave_seed") and not v.name.startswith("s_"):  # dimensionless
            assert v.unit in units, f"{v.name} has no SI unit"
        if v.causality == "parameter":
            assert v.variability in ("fixed", "tunable") and v.start is not None


def test_shared_fmi2_slave_header_travels_inside_each_fmu():
    """One shared header in fmus/common/, copied into every built FMU so its sources are self-contained."""
    import zipfile

    header = (FMUS_DIR / "common" / "fmi2_cs.h").read_bytes()
    for name in PLANTS:
        with zipfile.ZipFile(fmu_path(name)) as zf:
            assert zf.read("sources/fmi2_cs.h") == header


@pytest.mark.parametrize("name", PLANTS)
def test_c_start_values_match_model_description(name):
    """The C variable table and the XML are kept in sync: value reference, start value."""
    _, md, unz = _unzip(name)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unz, modelIdentifier=name, instanceName="s")
    fmu.instantiate()
    try:
        non_out = [v for v in md.modelVariables if v.causality != "output"]
        got = fmu.getReal([v.valueReference for v in non_out])
        assert got == [float(v.start) for v in non_out]
    finally:
        fmu.freeInstance()


ROLLBACK_INPUTS = {
    "dc_motor": {"V": 12.0, "tau_load": 0.3},
    "omni_base": {"omega_a": 1.0, "omega_b": -0.5, "omega_c": 2.0},
    "odometer_deck": {"vx": 0.3, "vy": -0.1, "wz": 0.4, "roll": 0.05, "pitch": 0.02, "deck_yaw_rate": 0.1},
    "dual_arms": {"y1_cmd": 0.01, "y2_cmd": -0.005, "F1_cmd": 1.0},
}


@pytest.mark.parametrize("name", PLANTS)
def test_fmu_state_rollback_reproduces_outputs(plant, name):
    p = plant(name)
    outs = [v.name for v in p.md.modelVariables if v.causality == "output"]
    p.set(**ROLLBACK_INPUTS[name])
    p.run(0.05)
    t0 = p.t
    state = p.fmu.getFMUstate()
    ser = p.fmu.serializeFMUstate(state)
    p.run(0.1)
    ref = p.get(*outs)
    p.set(**{k: 2 * v + 1 for k, v in ROLLBACK_INPUTS[name].items()})  # diverge on purpose
    p.run(0.05)
    assert p.get(*outs) != ref
    p.fmu.setFMUstate(state)
    p.t = t0
    p.set(**ROLLBACK_INPUTS[name])
    p.run(0.1)
    assert p.get(*outs) == ref  # bit-identical
    p.fmu.freeFMUstate(state)
    # and through serialization
    st2 = p.fmu.deSerializeFMUstate(ser)
    p.fmu.setFMUstate(st2)
    p.t = t0
    p.run(0.1)
    assert p.get(*outs) == ref
    p.fmu.freeFMUstate(st2)


@pytest.mark.parametrize("name,param,value", [
    ("dc_motor", "J", -1e-3), ("dc_motor", "R", 0.0), ("omni_base", "r_b", -0.1),
    ("odometer_deck", "s_2", 0.5), ("dual_arms", "m_o", -0.2), ("dual_arms", "k1", -5.0),
])
def test_invalid_parameter_is_an_error_with_a_logged_message(capsys, name, param, value):
    _, md, unz = _unzip(name)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unz, modelIdentifier=name, instanceName="bad")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr[param]], [value])
    with pytest.raises(FMICallException) as e:
        fmu.exitInitializationMode()
    assert e.value.status == 3  # fmi2Error
    out = capsys.readouterr().out
    assert "[ERROR]" in out and param in out and "invalid" in out
    with pytest.raises(FMICallException):  # no stepping after a failed initialization
        fmu.doStep(0.0, 1e-3)
    fmu.freeInstance()


def test_outputs_and_fixed_parameters_are_read_only_tunables_are_not(plant, capsys):
    p = plant("dc_motor")
    with pytest.raises(FMICallException):
        p.set(omega=3.0)
    with pytest.raises(FMICallException):
        p.set(J=1.0)  # fixed after initialization
    with pytest.raises(FMICallException):
        p.set(b=-1.0)  # tunable, but invalid: rejected, old value kept
    assert p.get("b") == 1e-3
    p.set(b=2e-3)  # tunable: fine
    assert p.get("b") == 2e-3
    out = capsys.readouterr().out
    assert "omega is an output" in out and "J is a fixed parameter" in out


# --------------------------------------------------------------------------- dc_motor

def _motor_defaults():
    _, md, _ = _unzip("dc_motor")
    return {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}


def test_dc_motor_steady_state_speed_matches_closed_form(plant):
    d = _motor_defaults()
    V = 12.0
    p = plant("dc_motor")
    p.set(V=V)
    p.run(2.0)
    omega, i = p.get("omega", "i")
    w_ss = d["Kt"] * V / (d["R"] * d["b"] + d["Kt"] * d["Ke"])
    assert 20.0 < w_ss < 40.0  # "small 12 V geared motor": no-load speed 20-40 rad/s
    assert omega == pytest.approx(w_ss, rel=1e-6)
    assert i == pytest.approx((V - d["Ke"] * w_ss) / d["R"], rel=1e-5)
    # with a load torque
    tau = 0.5
    p.set(tau_load=tau)
    p.run(2.0)
    assert p.get("omega") == pytest.approx((d["Kt"] * V - d["R"] * tau) / (d["R"] * d["b"] + d["Kt"] * d["Ke"]),
                                           rel=1e-6)
    assert p.get("tau_m") == pytest.approx(tau + d["b"] * p.get("omega"), rel=1e-6)


@pytest.mark.parametrize("h_max,rel", [(None, 1e-5), (1e-5, 1e-9)])
def test_dc_motor_step_response_matches_exact_linear_solution(plant, h_max, rel):
    """Default internal step (0.1 ms) is good to 1e-5 on the 0.5 ms electrical transient; RK4 converges."""
    d = _motor_defaults()
    V = 12.0
    A = np.array([[-d["R"] / d["L"], -d["Ke"] / d["L"], 0], [d["Kt"] / d["J"], -d["b"] / d["J"], 0], [0, 1, 0]])
    B = np.array([1 / d["L"], 0, 0])
    p = plant("dc_motor", **({"h_max": h_max} if h_max else {}))
    p.set(V=V)
    for t_end in (0.002, 0.02, 0.1):
        p.run(t_end - p.t)
        # x(t) = A^-1 (e^{At} - I) B V, via the augmented-matrix exponential
        Maug = np.zeros((4, 4))
        Maug[:3, :3] = A
        Maug[:3, 3] = B * V
        x = expm(Maug * t_end)[:3, 3]
        assert p.get("i", "omega", "theta") == pytest.approx(list(x), rel=rel, abs=1e-12)


def test_dc_motor_small_inductance_gives_first_order_response(plant):
    d = _motor_defaults()
    V, L = 12.0, 1e-6  # electrical time constant L/R = 0.5 us
    p = plant("dc_motor", L=L, h_max=2e-7)
    p.set(V=V)
    tau_m = d["J"] * d["R"] / (d["R"] * d["b"] + d["Kt"] * d["Ke"])
    w_ss = d["Kt"] * V / (d["R"] * d["b"] + d["Kt"] * d["Ke"])
    p.run(tau_m, h=tau_m / 50)
    # first-order closed form omega(t) = w_ss (1 - e^{-t/tau_m}); deviation O(L/R / tau_m) ~ 1e-5
    assert p.get("omega") == pytest.approx(w_ss * (1 - math.exp(-1)), rel=1e-4)


def test_dc_motor_energy_balance(plant):
    d = _motor_defaults()
    V, tau = 12.0, 0.4
    h = 1e-4
    p = plant("dc_motor")
    p.set(V=V, tau_load=tau)
    i_prev, w_prev = p.get("i", "omega")
    e_in = e_res = e_fric = 0.0
    for _ in range(3000):  # 0.3 s
        p.run(h, h=h)
        i, w = p.get("i", "omega")
        e_in += V * 0.5 * (i + i_prev) * h
        e_res += d["R"] * 0.5 * (i * i + i_prev * i_prev) * h
        e_fric += d["b"] * 0.5 * (w * w + w_prev * w_prev) * h
        i_prev, w_prev = i, w
    e_load = tau * p.get("theta")
    e_stored = 0.5 * d["J"] * w_prev ** 2 + 0.5 * d["L"] * i_prev ** 2
    assert e_in == pytest.approx(e_res + e_fric + e_load + e_stored, rel=1e-4)
    assert e_load > 0.1 * e_in  # a real load, not a vacuous balance


def test_dc_motor_simulate_fmu_with_input_table():
    sig = np.array([(0.0, 0.0), (0.1, 6.0), (1.0, 6.0)], dtype=[("time", float), ("V", float)])
    r = simulate_fmu(str(fmu_path("dc_motor")), stop_time=1.0, step_size=1e-3, input=sig,
                     output=["omega", "i"])
    d = _motor_defaults()
    assert r["omega"][0] == 0.0
    assert r["omega"][-1] == pytest.approx(d["Kt"] * 6.0 / (d["R"] * d["b"] + d["Kt"] * d["Ke"]), rel=1e-3)


# --------------------------------------------------------------------------- omni_base

NOM = dict(L=0.195, r=0.148, delta=np.radians([60.0, 180.0, 300.0]))


def _M(L=(0.195,) * 3, r=(0.148,) * 3, delta=NOM["delta"]):
    return np.array([[-math.sin(delta[k]) / r[k], math.cos(delta[k]) / r[k], L[k] / r[k]] for k in range(3)])


def _arc(tw, T, pose=(0.0, 0.0, 0.0)):
    vx, vy, w = tw
    x, y, psi = pose
    if abs(w) < 1e-12:
        dxb, dyb = vx * T, vy * T
    else:
        dxb = (math.sin(w * T) * vx - (1 - math.cos(w * T)) * vy) / w
        dyb = ((1 - math.cos(w * T)) * vx + math.sin(w * T) * vy) / w
    return (x + math.cos(psi) * dxb - math.sin(psi) * dyb, y + math.sin(psi) * dxb + math.cos(psi) * dyb,
            psi + w * T)


def _wheels(p: Plant, w):
    p.set(omega_a=w[0], omega_b=w[1], omega_c=w[2])


def test_omni_base_nominal_forward_kinematics_is_paper_eq7(plant):
    p = plant("omni_base")
    cols = []
    for k in range(3):
        w = [0.0, 0.0, 0.0]
        w[k] = 1.0
        _wheels(p, w)
        cols.append(p.get("vx_b", "vy_b", "yaw_rate"))
    eq7 = np.array([[-0.0854478398400646, 0.0, 0.0854478398400646],
                    [0.0493333333333333, -0.0986666666666667, 0.0493333333333333],
                    [0.2529914529914529, 0.2529914529914529, 0.2529914529914529]])
    np.testing.assert_allclose(np.array(cols).T, eq7, atol=1e-15)


def test_omni_base_equal_wheel_speeds_rotate_in_place(plant):
    p = plant("omni_base")
    w0 = 2.0
    _wheels(p, [w0] * 3)
    p.run(3.0)
    x, y, psi = p.get("x", "y", "psi")
    assert abs(x) < 1e-12 and abs(y) < 1e-12
    assert psi == pytest.approx(NOM["r"] * w0 / NOM["L"] * 3.0, rel=1e-12)  # r w / L, rad
    assert p.get("yaw_rate") == pytest.approx(0.148 * 2.0 / 0.195, rel=1e-12)


@pytest.mark.parametrize("alpha_deg", [0.0, 30.0, 90.0, 225.0])
def test_omni_base_inverse_kinematics_gives_straight_line(plant, alpha_deg):
    v, a = 0.35, math.radians(alpha_deg)
    w = _M() @ [v * math.cos(a), v * math.sin(a), 0.0]
    p = plant("omni_base")
    _wheels(p, w)
    p.run(2.0)
    x, y, psi = p.get("x", "y", "psi")
    assert (x, y) == pytest.approx((2.0 * v * math.cos(a), 2.0 * v * math.sin(a)), abs=1e-12)
    assert abs(psi) < 1e-13


def test_omni_base_translation_with_rotation_follows_exact_arc(plant):
    tw = (0.3, -0.1, 0.5)
    p = plant("omni_base", psi_start=0.2, x_start=1.0)
    _wheels(p, _M() @ tw)
    p.run(4.0, h=0.01)
    assert p.get("x", "y", "psi") == pytest.approx(_arc(tw, 4.0, (1.0, 0.0, 0.2)), abs=1e-12)


def test_omni_base_off_nominal_radius_changes_pose_as_predicted(plant):
    tw_cmd = (0.35, 0.0, 0.0)
    w = _M() @ tw_cmd  # wheel speeds the nominal controller would command for a straight line
    r_true = (0.150, 0.148, 0.148)
    L_true = (0.195, 0.200, 0.195)
    p = plant("omni_base", r_a=r_true[0], L_b=L_true[1])
    _wheels(p, w)
    p.run(2.86, h=0.01)  # one Table A1 move (286 x 10 ms)
    tw_true = np.linalg.solve(_M(L=L_true, r=r_true), w)
    expected = _arc(tw_true, 2.86)
    got = p.get("x", "y", "psi")
    assert got == pytest.approx(expected, abs=1e-12)
    # and it is a real deviation from the commanded straight line
    assert abs(got[1]) > 1e-3 or abs(got[2]) > 1e-3
    assert abs(got[0] - 0.35 * 2.86) > 1e-4


# --------------------------------------------------------------------------- odometer_deck

R_W, L_W = 0.0254, 0.15


def test_odometer_pure_translation_wheel_rates(plant):
    p = plant("odometer_deck")
    p.set(vx=0.5)
    p.run(2.0)
    phi = p.get("phi_1", "phi_2", "phi_3", "phi_4")
    assert phi == pytest.approx((0.0, 1.0 / R_W, 0.0, -1.0 / R_W), abs=1e-12)  # dl2 = dx, dl4 = -dx
    p.set(vx=0.0, vy=-0.25)
    p.run(2.0)
    phi = p.get("phi_1", "phi_2", "phi_3", "phi_4")
    assert phi == pytest.approx((-0.5 / R_W, 1.0 / R_W, 0.5 / R_W, -1.0 / R_W), abs=1e-12)
    assert p.get("x_rel", "y_rel", "psi_rel") == pytest.approx((1.0, -0.5, 0.0), abs=1e-12)


def test_odometer_5m_straight_gives_paper_count(plant):
    p = plant("odometer_deck")
    p.set(vx=1.0)
    p.run(5.0, h=0.01)
    counts = math.floor(p.get("phi_2") * 16384 / (2 * math.pi))
    assert abs(counts - 513306) <= 1  # digest A6: 5 m at R = 25.4 mm, 16384 CPR


def test_odometer_pure_rotation_and_centre_offset(plant):
    p = plant("odometer_deck", cx=0.01)
    p.set(wz=0.5)
    p.run(2.0)
    psi = 1.0
    phi = p.get("phi_1", "phi_2", "phi_3", "phi_4")
    # convention A: every wheel reads L psi / r; the offset adds cx cos(beta_n) psi / r
    assert phi == pytest.approx(((L_W + 0.01) * psi / R_W, L_W * psi / R_W, (L_W - 0.01) * psi / R_W,
                                 L_W * psi / R_W), rel=1e-12)


def test_odometer_translation_while_rotating_closed_form(plant):
    vx, w, T = 0.4, 0.7, 3.0
    p = plant("odometer_deck", s_3=-1.0, s_4=-1.0)  # convention B
    p.set(vx=vx, wz=w)
    p.run(T, h=0.02)
    phi = np.array(p.get("phi_1", "phi_2", "phi_3", "phi_4"))
    # body velocity R(-w t) (vx, 0): dl2/dt = vx cos(wt) + L w, dl1/dt = -vx sin(wt) + L w
    l2 = vx * math.sin(w * T) / w + L_W * w * T
    l4 = vx * math.sin(w * T) / w - L_W * w * T  # convention B: s_4 = -1
    l1 = -vx * (1 - math.cos(w * T)) / w + L_W * w * T
    l3 = -vx * (1 - math.cos(w * T)) / w - L_W * w * T
    np.testing.assert_allclose(phi * R_W, [l1, l2, l3, l4], atol=1e-12)
    # convention B heading, paper eq. (12): (l1 + l2 - l3 - l4) / (4 L)
    assert (phi[0] + phi[1] - phi[2] - phi[3]) * R_W / (4 * L_W) == pytest.approx(w * T, rel=1e-12)


def test_odometer_deck_tilt_wheels_measure_along_surface(plant):
    a = math.radians(10.0)
    p = plant("odometer_deck")
    p.set(pitch=a, heave=0.05, vx=0.5)
    p.run(2.0)
    assert p.get("contact") == 1.0 and p.get("slope") == pytest.approx(a, rel=1e-12)
    assert p.get("phi_2") == pytest.approx(1.0 / R_W, rel=1e-12)  # same as on a level deck
    # the world tracker sees the horizontal projection: cos(a) x the rolled distance
    assert p.get("x_w", "y_w", "z_w") == pytest.approx((math.cos(a), 0.0, 0.05 - math.sin(a)), abs=1e-12)


def test_odometer_deck_slope_limit_wheels_stop_counting(plant):
    p = plant("odometer_deck")
    p.set(roll=math.radians(12.0), pitch=math.radians(12.0), vy=0.5)  # slope ~16.9 deg > 15 deg
    p.run(1.0)
    assert p.get("slope") == pytest.approx(math.acos(math.cos(math.radians(12.0)) ** 2), rel=1e-12)
    assert p.get("contact") == 0.0
    assert p.get("phi_1", "phi_3") == [0.0, 0.0]
    assert p.get("y_rel") == pytest.approx(0.5)  # the chassis moved, the odometer did not see it


def test_odometer_deck_yaw_is_invisible_to_wheels_but_not_to_gyro(plant):
    p = plant("odometer_deck", deck_x_start=2.0)
    p.set(deck_yaw_rate=0.3, wz=0.2, deck_vx=0.1)
    p.run(2.0)
    assert p.get("phi_1") == pytest.approx(L_W * 0.4 / R_W, rel=1e-12)  # only the relative yaw
    assert p.get("gyro_z") == pytest.approx(0.5, rel=1e-12)
    assert p.get("psi_w") == pytest.approx(1.0, rel=1e-12)
    assert p.get("x_w", "y_w") == pytest.approx((2.2, 0.0), abs=1e-12)
    # a rolling deck adds -sin(pitch) * droll/dt to the vertical rate
    p.set(pitch=0.1, roll=0.0)
    p.run(0.01, h=0.01)
    p.set(roll=0.01)
    p.run(0.01, h=0.01)
    exp = 0.3 - math.sin(0.1) * 1.0 + math.cos(0.1) * math.cos(0.01) * 0.2
    assert p.get("gyro_z") == pytest.approx(exp, rel=1e-12)


# --------------------------------------------------------------------------- dual_arms


def test_dual_arms_equal_opposing_forces_static_equilibrium(plant):
    S = 5.0
    p = plant("dual_arms", Kp1=0.0, Kp2=0.0)
    p.set(F1_cmd=S, F2_cmd=-S)
    p.run(5.0)
    y_o, v_o, F1, F2, Fsq, Fs = p.get("y_o", "v_o", "F_1", "F_2", "F_squeeze", "F_sensor")
    assert abs(y_o) < 1e-12 and abs(v_o) < 1e-12  # object at rest
    assert Fsq == pytest.approx(S, rel=1e-6) and F1 == pytest.approx(S, rel=1e-6)
    assert F2 == pytest.approx(-S, rel=1e-6) and Fs == pytest.approx(S, rel=1e-6)
    y1, y2 = p.get("y1", "y2")
    assert (y1, y2) == pytest.approx((S / 1000.0, -S / 1000.0), rel=1e-6)  # grip deflection S / k


def test_dual_arms_position_squeeze_and_carry(plant):
    p = plant("dual_arms")
    d, carry = 0.002, 0.04
    p.set(y1_cmd=d, y2_cmd=-d)
    p.run(2.0)
    S = 2 * d / (1 / 5000 + 1 / 1000 + 1 / 1000 + 1 / 5000)  # springs in series
    assert p.get("F_squeeze") == pytest.approx(S, rel=1e-6)
    assert abs(p.get("y_o")) < 1e-12
    p.set(y1_cmd=carry + d, y2_cmd=carry - d)  # move both: the object is carried along
    p.run(0.02)
    assert 0.0 < p.get("y_o") < carry and p.get("v_o") > 0
    p.run(2.0)
    assert p.get("y_o") == pytest.approx(carry, rel=1e-6)
    assert p.get("F_squeeze") == pytest.approx(S, rel=1e-6)


def test_dual_arms_unequal_forces_accelerate_the_whole_group(plant):
    p = plant("dual_arms", Kp1=0.0, Kp2=0.0, Kd1=0.0, Kd2=0.0)
    p.set(F1_cmd=3.0, F2_cmd=-1.0)
    T = 0.5
    p.run(T)
    m_tot = 2.0 + 2.0 + 0.2
    # centre of mass: a = net force / total mass, exactly (internal forces cancel)
    y1, y2, yo = p.get("y1", "y2", "y_o")
    ycm = (2.0 * y1 + 2.0 * y2 + 0.2 * yo) / m_tot
    assert ycm == pytest.approx(0.5 * 2.0 / m_tot * T ** 2, rel=1e-9)


# --------------------------------------------------------------------------- the build step


def test_build_is_incremental():
    path = fmu_path("omni_base")
    m = path.stat().st_mtime_ns
    assert discover()["omni_base"].up_to_date()
    assert fmu_path("omni_base").stat().st_mtime_ns == m  # not rebuilt


def test_build_reports_gcc_errors(tmp_path):
    from hil.drivers.plant.build import BuildError, FmuTarget, build_one

    src = FMUS_DIR / "dc_motor"
    d = tmp_path / "broken_fmu"
    (d / "sources").mkdir(parents=True)
    orig = (src / "modelDescription.xml").read_text()
    xml = orig.replace('"dc_motor', '"broken_fmu')
    (d / "modelDescription.xml").write_text(xml.replace('File name="dc_motor.c"', 'File name="broken_fmu.c"'))
    (d / "sources" / "broken_fmu.c").write_text("int f(void) { return undeclared_symbol; }\n")
    t = FmuTarget("broken_fmu", d, 2)
    with pytest.raises(BuildError) as e:
        build_one(t)
    msg = str(e.value)
    assert "broken_fmu: gcc failed" in msg and "undeclared_symbol" in msg
    assert not t.output.exists()
    (d / "modelDescription.xml").write_text(orig)  # modelIdentifier != folder name
    with pytest.raises(BuildError, match="modelIdentifier is 'dc_motor'.*expected 'broken_fmu'"):
        build_one(t)


@pytest.mark.parametrize("name", sorted(p.stem for p in (Path(__file__).resolve().parents[1] / "scenarios" / "plants").glob("*.yaml")))
def test_every_shipped_plant_scenario_passes_out_of_the_box(name, tmp_path):
    """A shipped scenario must pass as shipped (its checks are derived by hand in its comments)."""
    from hil.runner import PASSED, run
    from hil.scenario import load

    res = run(load(Path(__file__).resolve().parents[1] / "scenarios" / "plants" / f"{name}.yaml"), out_dir=str(tmp_path))
    assert res.exit_code == PASSED, [r.message for r in res.results if not r.passed] or res.error
