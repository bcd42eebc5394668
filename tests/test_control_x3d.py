"""The X3D controllers (lqr, x3d.pid, x3d.fuzzy, x3d.mrac) through the public harness: equilibrium, the
direction of every command in the driver's NED/FRD frame, the paper's options, and clear errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.checks.metrics import step_metrics
from hil.systems.x3d.cascade import X3DPID
from hil.systems.x3d.fuzzy import PD_RULES, Z_PSI_AS_PRINTED, Mamdani, X3DFuzzy, centroid, full_scale, memberships
from hil.systems.x3d.lqr import LQR
from hil.systems.x3d.mrac import X3DMRAC
from hil.node import NodeError
from hil.testing import Harness

KINDS = {"lqr": LQR, "pid": X3DPID, "fuzzy": X3DFuzzy, "mrac": X3DMRAC}
HOVER_NORM = 0.54 * 9.807 / 10.59
#: hovering 1 m up, facing east (NED yaw π/2), as the scenarios hand over to offboard
HOVER_NED = {"x": 0.0, "y": 0.0, "z": -1.0, "roll": 0.0, "pitch": 0.0, "yaw": math.pi / 2,
             "vx": 0.0, "vy": 0.0, "vz": 0.0}


def _fly(cls, refs, state=HOVER_NED, until="50ms", **params):
    node = cls("ctl", cls.Params(**params))
    with Harness(node, periods={"ctl": "10ms"}) as h:
        for k, v in state.items():
            h.feed(k, v)
        for k, v in refs.items():
            h.feed(f"{k}_ref", v)
        h.run(until=until)
        return {n: h.values(n)[-1] for n in ("p_cmd", "q_cmd", "r_cmd", "thrust_norm")}, h


HOLD = {"x": 0.0, "y": 0.0, "z": -1.0, "yaw": math.pi / 2}


@pytest.mark.parametrize("kind", KINDS)
def test_at_the_reference_it_commands_hover(kind):
    out, _ = _fly(KINDS[kind], HOLD)
    assert out["p_cmd"] == pytest.approx(0, abs=1e-9) and out["q_cmd"] == pytest.approx(0, abs=1e-9)
    assert out["r_cmd"] == pytest.approx(0, abs=1e-9)
    assert out["thrust_norm"] == pytest.approx(HOVER_NORM, rel=1e-9)


@pytest.mark.parametrize("kind", KINDS)
def test_each_step_commands_the_right_direction(kind):
    """Facing east: north (NED x) needs a roll to the left (p < 0 FRD), east (NED y) nose down (q < 0 FRD),
    up (NED z more negative) more thrust."""
    out, _ = _fly(KINDS[kind], {**HOLD, "x": 1.0})
    assert out["p_cmd"] < -1e-3 and abs(out["q_cmd"]) < 1e-9
    out, _ = _fly(KINDS[kind], {**HOLD, "y": 1.0})
    assert out["q_cmd"] < -1e-3 and abs(out["p_cmd"]) < 1e-9
    out, _ = _fly(KINDS[kind], {**HOLD, "z": -2.0})
    assert out["thrust_norm"] > HOVER_NORM + 1e-3


def test_pid_readings_of_table3():
    """The rate reading outputs K_P·e of the attitude error directly; the torque reading integrates τ/I."""
    tilted = {**HOVER_NED, "roll": 0.1}
    rate, _ = _fly(X3DPID, HOLD, state=tilted, attitude_output="rate")
    assert rate["p_cmd"] == pytest.approx(-0.1, rel=1e-6)  # K_P = 1, no derivative on a constant error
    torque, _ = _fly(X3DPID, HOLD, state=tilted, until="30ms")
    # two steps of ω̇ = −0.1 N·m / 0.022 kg·m² at 10 ms (the first step has no dt)
    assert torque["p_cmd"] == pytest.approx(-0.1 / 0.022 * 0.01 * 1, rel=1e-6)


def test_mamdani_surfaces():
    m = Mamdani([PD_RULES, Z_PSI_AS_PRINTED])
    assert m([0.0, 0.0], [0.0, 0.0])[0] == pytest.approx(0.0, abs=1e-12)
    # the as-printed Z/ψ table outputs N at e = de = 0 (digest pitfall 7): the centroid of N
    assert m([0.0, 0.0], [0.0, 0.0])[1] == pytest.approx(-2 / 3, abs=1e-12)
    assert full_scale(m, 0) == pytest.approx(2 / 3, abs=1e-12)  # the centroid of P
    rng = np.random.default_rng(3)
    for e, de in rng.uniform(-1.2, 1.2, (20, 2)):
        a, b = m([e, 0.0], [de, 0.0])[0], m([-e, 0.0], [-de, 0.0])[0]
        assert a == pytest.approx(-b, abs=1e-12)  # the PD table is antisymmetric
    assert m([0.3, 0], [0.2, 0])[0] > m([0.1, 0], [0.2, 0])[0] > 0  # monotone in e


def test_exact_centroid_matches_a_fine_grid():
    u = np.linspace(-1.0, 1.0, 200_001)
    terms = np.array([memberships(v) for v in u[::100]]).T  # N, Z, P on every 100th point, then interpolated
    terms = np.array([np.interp(u, u[::100], t) for t in terms])
    rng = np.random.default_rng(7)
    for s in [*rng.uniform(0, 1, (30, 3)), (0, 1, 0), (1, 0, 0), (0.2, 0.2, 0.2), (0, 0.5, 1)]:
        agg = np.minimum(np.asarray(s, dtype=float)[:, None], terms).max(axis=0)
        grid = float(np.trapezoid(agg * u, u) / np.trapezoid(agg, u))
        assert centroid(*s) == pytest.approx(grid, abs=1e-6)


def test_fuzzy_as_printed_table_pulls_down_at_equilibrium():
    out, _ = _fly(X3DFuzzy, HOLD, z_psi_rules="as_printed")
    assert out["thrust_norm"] < HOVER_NORM - 0.01  # FC(Z)'s N at (Z, Z)
    assert out["r_cmd"] != 0.0  # FC(ψ) likewise turns at zero yaw error


@pytest.mark.parametrize("model, overshoot, settling", [("intended", 4.33, 18.3), ("as_printed", 47.6, 51.6)])
def test_mrac_reference_model(model, overshoot, settling):
    """The model output ym follows Table 5 / Eq. 27 (digest §9); with a plant that lags it, K_P grows."""
    enu = {"x": 0.0, "y": 0.0, "z": 1.0, "roll": 0.0, "pitch": 0.0, "yaw": 0.0, "vx": 0.0, "vy": 0.0, "vz": 0.0}
    node = X3DMRAC("ctl", X3DMRAC.Params(frame="enu", reference_model=model))
    with Harness(node, periods={"ctl": "10ms"}) as h:
        for k, v in enu.items():
            h.feed(k, v)
        for k, v in {"x": 0.0, "y": 0.0, "z": 1.0, "yaw": 0.0}.items():
            h.feed(f"{k}_ref", v)
        h.feed("x_ref", 1.0, at="1s")
        h.run(until="80s")
        t = np.array([t for t, _ in h.published("ym_x")]) / 1e9
        ym = np.array(h.values("ym_x"))
        kp = h.values("kp_x")
    after = t > 1.0
    m = step_metrics(t[after], ym[after], target=1.0, initial=0.0, t0=1.0)
    assert m.overshoot == pytest.approx(overshoot, abs=0.3)
    assert m.settling_time == pytest.approx(settling, rel=0.03)
    assert kp[-1] > kp[0] == 2.0  # the plant (held still) lags the model: the MIT rule raises K_P


@pytest.mark.parametrize("cls, params, match", [
    (X3DPID, {"inertia": [0.0, 0.022, 0.0018]}, "inertia"),
    (X3DFuzzy, {"e_range": [1.0, 1.0]}, "e_range"),
    (X3DMRAC, {"gamma": [0.1, -1.0, 0.1]}, "gamma"),
    (LQR, {"q": [1.0] * 8}, "q needs 9"),
])
def test_bad_parameters_are_clear_errors(cls, params, match):
    with pytest.raises(NodeError, match=match):
        Harness(cls("ctl", cls.Params(**params)))
