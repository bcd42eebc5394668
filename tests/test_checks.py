"""Checks: metrics with known answers, and evaluate()'s verdicts and messages."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from hil.checks import ArrayStore, Check, evaluate, step_metrics, zoh
from hil.checks.spec import Latency, SettlingTime

MS = 1_000_000
DT = 1e-3  # 1 kHz: metric times are exact to one sample


def _t(n: int) -> np.ndarray:
    return np.arange(n, dtype=np.int64) * MS


def _checks(*entries: dict) -> list[Check]:
    return msgspec.convert(list(entries), list[Check])


def _one(entry: dict, signals: dict, end_ns: int | None = None):
    return evaluate(_checks(entry), ArrayStore(signals, end_ns))[0]


def _first_order(tau: float, n: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    t = _t(n)
    return t, 1.0 - np.exp(-(t / 1e9) / tau)


def _second_order(zeta: float, wn: float, n: int = 10000) -> tuple[np.ndarray, np.ndarray]:
    t = _t(n)
    s = t / 1e9
    wd = wn * math.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * s) / math.sqrt(1 - zeta**2) * np.sin(wd * s + math.acos(zeta))
    return t, y


# --- metrics with closed-form answers ----------------------------------------------------------------


def test_first_order_settling_and_rise_time():
    tau = 0.2
    t, y = _first_order(tau)
    m = step_metrics(t / 1e9, y, target=1.0)
    assert m.settling_time == pytest.approx(tau * math.log(50), abs=DT)
    assert m.rise_time == pytest.approx(tau * math.log(9), abs=DT)
    assert m.overshoot == 0.0


def test_second_order_overshoot_matches_closed_form():
    zeta, wn = 0.3, 10.0
    t, y = _second_order(zeta, wn)
    m = step_metrics(t / 1e9, y, target=1.0)
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert m.overshoot == pytest.approx(expected, abs=0.01)
    assert m.peak_time == pytest.approx(math.pi / (wn * math.sqrt(1 - zeta**2)), abs=DT)


def test_step_from_baseline_equals_step_from_zero():
    t, y = _first_order(0.1)
    base = step_metrics(t / 1e9, 50 * y, target=50.0)
    shifted = step_metrics(t / 1e9, 100 + 50 * y, target=150.0)
    assert (shifted.rise_time, shifted.settling_time, shifted.overshoot) == (
        base.rise_time, base.settling_time, base.overshoot)


def test_negative_step_equals_positive_step():
    t, y = _second_order(0.5, 8.0, n=3000)
    up = step_metrics(t / 1e9, 2 * y, target=2.0)
    down = step_metrics(t / 1e9, -2 * y, target=-2.0)
    assert up.overshoot > 0
    assert (down.rise_time, down.settling_time, down.overshoot) == (up.rise_time, up.settling_time, up.overshoot)
    assert down.peak == pytest.approx(-up.peak)


def test_zoh_holds_previous_value():
    vals, ok = zoh(np.array([10, 20]), np.array([1.0, 2.0]), np.array([5, 10, 15, 20, 25]))
    assert ok.tolist() == [False, True, True, True, True]
    assert vals[1:].tolist() == [1.0, 1.0, 2.0, 2.0]


# --- evaluate: step checks through a store -----------------------------------------------------------


def _shifted_step(baseline: float, step: float, t_step_ms: int = 1000, n: int = 4000, tau: float = 0.1):
    """A first-order step at t_step, from a baseline, and a setpoint signal sampled at 100 Hz."""
    t = _t(n)
    s = (t - t_step_ms * MS) / 1e9
    y = np.where(s >= 0, baseline + step * (1 - np.exp(-np.clip(s, 0, None) / tau)), baseline)
    ref = np.where(s >= 0, baseline + step, baseline)
    return {"plant/speed": (t, y), "timeline/speed_ref": (t[::10], ref[::10])}


def test_evaluate_step_checks_on_a_shifted_step():
    tau = 0.1
    sig = _shifted_step(100.0, 50.0, tau=tau)
    common = {"signal": "plant/speed", "window": ["1s", "4s"], "ref": "timeline/speed_ref"}
    res = evaluate(_checks(
        {"kind": "settling_time", **common, "max": "500ms"},
        {"kind": "rise_time", **common, "max": 0.3},
        {"kind": "overshoot", **common, "max": "1%"},
        {"kind": "steady_state_error", **common, "max": "0.1%"},
    ), ArrayStore(sig))
    assert [r.passed for r in res] == [True, True, True, True]
    assert res[0].value == pytest.approx(tau * math.log(50), abs=DT)
    assert res[1].value == pytest.approx(tau * math.log(9), abs=DT)
    assert res[0].name == "settling_time(plant/speed)"
    assert res[0].unit == "s" and res[0].limit == "<= 0.500 s"

    # The same response as a 0 -> 50 step gives the same figures.
    zero = evaluate(_checks(
        {"kind": "settling_time", **common}, {"kind": "rise_time", **common}), ArrayStore(_shifted_step(0.0, 50.0, tau=tau)))
    assert [r.value for r in zero] == [res[0].value, res[1].value]


def test_negative_step_through_evaluate():
    sig = _shifted_step(10.0, -30.0)
    r = _one({"kind": "settling_time", "signal": "plant/speed", "target": -20, "window": [1, 4]}, sig)
    assert r.passed and r.value == pytest.approx(0.1 * math.log(50), abs=DT)


def test_failing_check_reports_value_and_limit():
    r = _one({"kind": "settling_time", "signal": "plant/speed", "target": 150, "window": [1, 4], "max": "200ms"},
             _shifted_step(100.0, 50.0))
    assert r.passed is False
    assert r.message == "settling time (2 % band, 20ms centred median) 0.392 s > max 0.200 s"


def test_step_that_never_settles_fails_with_inf():
    sig = _shifted_step(0.0, 1.0)
    r = _one({"kind": "settling_time", "signal": "plant/speed", "target": 2.0, "window": [1, 4]}, sig)
    assert r.passed is False and r.value == math.inf
    assert "never settled" in r.message
    rise = _one({"kind": "rise_time", "signal": "plant/speed", "target": 2.0, "window": [1, 4]}, sig)
    assert rise.passed is False and "never reached 90 %" in rise.message


def test_steady_state_error_absolute_and_relative():
    t = _t(1000)
    y = np.where(t >= 100 * MS, 9.8, 0.0)  # a step 0 -> 9.8 against a target of 10
    sig = {"p/y": (t, y)}
    ab = _one({"kind": "steady_state_error", "signal": "p/y", "target": 10, "max": 0.1}, sig)
    rel = _one({"kind": "steady_state_error", "signal": "p/y", "target": 10, "max": "5%"}, sig)
    assert ab.passed is False and ab.value == pytest.approx(0.2)
    assert rel.passed is True and rel.value == pytest.approx(2.0) and rel.unit == "%"


# --- rmse, bounds, within, latency -------------------------------------------------------------------


def test_rmse_uses_zero_order_hold_reference():
    t = _t(10)  # signal 0 at 0..9 ms
    ref_t = np.array([0, int(4.5 * MS)])  # ref 0, then 2 from 4.5 ms: ZOH gives 0 x5, 2 x5
    r = _one({"kind": "rmse", "signal": "p/y", "ref": "p/ref", "max": 1.5},
             {"p/y": (t, np.zeros(10)), "p/ref": (ref_t, np.array([0.0, 2.0]))})
    assert r.value == pytest.approx(math.sqrt(2.0))  # interpolation would give a different answer
    assert r.passed is True


def test_rmse_against_target_in_window():
    t = _t(100)
    y = np.where(t < 50 * MS, 1.0, 3.0)
    r = _one({"kind": "rmse", "signal": "p/y", "target": 2.0, "window": ["50ms", "99ms"], "max": 0.5}, {"p/y": (t, y)})
    assert r.value == pytest.approx(1.0) and r.passed is False


def test_rmse_against_truth_in_another_frame_and_behind_a_pipeline():
    """An estimate in NED, 20 ms behind the ENU truth it tracks: zero error once mapped and delayed."""
    t = _t(200)
    truth = np.sin(t / 1e8)
    est_t = t[20:]
    est = -truth[:-20]  # the truth of 20 ms earlier, z up -> z down
    plain = _one({"kind": "rmse", "signal": "kf/z", "ref": "x3d/z_enu"}, {"kf/z": (est_t, est), "x3d/z_enu": (t, truth)})
    mapped = _one({"kind": "rmse", "signal": "kf/z", "ref": "x3d/z_enu", "ref_scale": -1, "delay": "20ms", "max": 1e-12},
                  {"kf/z": (est_t, est), "x3d/z_enu": (t, truth)})
    assert plain.value > 0.5 and mapped.value == 0.0 and mapped.passed


# --- nees, nis -------------------------------------------------------------------------------------------


def _estimates(n: int, scale: float, seed: int = 1, rho: float = 0.0):
    """A 2-state estimate with covariance diag(1, 4) whose errors have covariance scale * diag(1, 4) (AR(1)
    in time with correlation rho), and the truth it estimates."""
    rng = np.random.default_rng(seed)
    t = _t(n)
    e = np.zeros((n, 2))
    for k in range(n):
        w = rng.standard_normal(2) * np.sqrt([1.0, 4.0]) * math.sqrt(scale)
        e[k] = w if k == 0 else rho * e[k - 1] + math.sqrt(1 - rho * rho) * w
    truth = np.column_stack([np.sin(t / 1e8), np.cos(t / 1e8)])
    est = truth + e
    sig = {"f/estimate.x.a": (t, est[:, 0]), "f/estimate.x.b": (t, est[:, 1]),
           "f/estimate.P.a.a": (t, np.ones(n)), "f/estimate.P.b.b": (t, np.full(n, 4.0)),
           "f/estimate.P.a.b": (t, np.zeros(n)), "f/estimate.P.b.a": (t, np.zeros(n)),
           "sim/a": (t, truth[:, 0]), "sim/b": (t, truth[:, 1])}
    return sig


NEES = {"kind": "nees", "signal": "f/estimate", "truth": {"a": "sim/a", "b": "sim/b"}}


def test_nees_accepts_a_consistent_estimate_and_rejects_over_and_under_confident_ones():
    ok = _one(NEES, _estimates(2000, 1.0))
    assert ok.passed and ok.value == pytest.approx(2.0, abs=0.2) and "expected 2" in ok.message
    lo, hi = (float(x) for x in ok.limit.strip("[]").split(","))
    assert lo < 2.0 < hi and hi - lo < 0.4  # 2000 independent estimates: a sharp test
    over = _one(NEES, _estimates(2000, 2.0))
    under = _one(NEES, _estimates(2000, 0.5))
    assert not over.passed and "above the 95 % interval" in over.message
    assert not under.passed and "below the 95 % interval" in under.message


def test_nees_interval_widens_for_correlated_errors():
    """Errors correlated over ~100 samples are worth ~20 independent ones of 2000: the interval says so."""
    r = _one(NEES, _estimates(2000, 1.0, rho=0.98))
    assert "worth" in r.message
    worth = float(r.message.split("worth ")[1].split()[0])
    assert 5 < worth < 100
    lo, hi = (float(x) for x in r.limit.strip("[]").split(","))
    assert hi - lo > 1.0


def test_nees_maps_truth_and_wraps_angles():
    t = _t(500)
    rng = np.random.default_rng(2)
    truth = np.remainder(t / 1e8 + math.pi, 2 * math.pi) - math.pi  # wraps
    est = np.remainder(truth + 0.1 * rng.standard_normal(500) + math.pi, 2 * math.pi) - math.pi
    sig = {"f/estimate.x.psi": (t, -est), "f/estimate.P.psi.psi": (t, np.full(500, 0.01)), "sim/yaw": (t, truth)}
    spec = {"kind": "nees", "signal": "f/estimate",
            "truth": {"psi": {"signal": "sim/yaw", "scale": -1, "wrap": 2 * math.pi}}}
    r = _one(spec, sig)
    assert r.passed and r.value == pytest.approx(1.0, abs=0.2)
    unwrapped = _one(spec | {"truth": {"psi": {"signal": "sim/yaw", "scale": -1}}}, sig)
    assert not unwrapped.passed


def test_nis_sums_degrees_of_freedom_over_updates_of_any_dimension():
    rng = np.random.default_rng(4)
    dims = np.where(np.arange(1000) % 3 == 0, 3, 1)  # a 3-D update every third time, 1-D otherwise
    nis = np.array([rng.chisquare(d) for d in dims])
    t = _t(1000)
    sig = {"f/innovation_pose.nis": (t, nis), "f/innovation_pose.dim": (t, dims.astype(float))}
    r = _one({"kind": "nis", "signal": "f/innovation_pose"}, sig)
    assert r.passed and "(1668 degrees of freedom)" in r.message
    bad = _one({"kind": "nis", "signal": "f/innovation_pose"}, {**sig, "f/innovation_pose.nis": (t, nis / 100)})
    assert not bad.passed and "below" in bad.message


def test_consistency_checks_say_why_they_cannot_be_evaluated():
    r = _one(NEES | {"window": ["10s", "20s"]}, _estimates(100, 1.0))
    assert not r.passed and "no estimates of f/estimate in the window" in r.message
    r = _one({"kind": "nis", "signal": "f/nothing"}, _estimates(10, 1.0))
    assert not r.passed and "cannot evaluate" in r.message


@pytest.mark.parametrize("entry,message", [
    ({"kind": "nees", "signal": "f/estimate", "truth": {}}, "truth: name at least one state"),
    (NEES | {"confidence": "120%"}, "confidence: expected a fraction between 0 and 1"),
    ({"kind": "nis", "signal": "f/innovation", "confidence": 1.0}, "confidence: expected a fraction between 0 and 1"),
    (NEES | {"truth": {"a": "nonsense"}}, "truth: expected a signal such as 'node/port'"),
])
def test_consistency_check_specs_are_validated(entry, message):
    with pytest.raises(msgspec.ValidationError, match=message):
        _checks(entry)


def test_bounds_fails_at_first_violating_sample():
    t = _t(20)
    y = np.arange(20, dtype=float)
    r = _one({"kind": "bounds", "signal": "p/y", "min": 0, "max": 5.5}, {"p/y": (t, y)})
    assert r.passed is False
    assert r.at_s == pytest.approx(0.006)
    assert r.value == 19.0
    assert "at t=6.000 ms" in r.message and "max 5.5" in r.message
    ok = _one({"kind": "bounds", "signal": "p/y", "min": 0, "max": 5.5, "window": [0, "5ms"]}, {"p/y": (t, y)})
    assert ok.passed is True and ok.value == 5.0


def test_within_with_and_without_hold():
    t = _t(3000)
    s = t / 1e9
    y = np.where((s >= 0.5) & (s < 1.5), 1.0, 0.0) + np.where(s >= 2.0, 1.0, 0.0)  # in, out, in again
    sig = {"p/y": (t, y)}
    base = {"kind": "within", "signal": "p/y", "target": 1.0, "tolerance": 0.1}
    held = _one({**base, "by": 1.0}, sig)
    assert held.passed is False and held.value == pytest.approx(2.0)  # it only stays from 2.0 s
    assert "last outside at t=1.999 s" in held.message
    assert _one({**base, "by": 1.0, "hold": False}, sig).value == pytest.approx(0.5)
    assert _one({**base, "by": 1.0, "hold": False}, sig).passed is True
    assert _one({**base, "by": "2.5s"}, sig).passed is True
    # hold until the window end only: leaving after it does not count
    assert _one({**base, "by": 1.0, "window": [0, 1.4]}, sig).passed is True
    rel = _one({**base, "tolerance": "5%", "by": 2.5}, sig)
    assert rel.passed is True


def test_latency_of_delayed_copy_equals_delay():
    t = _t(2000)
    cause = np.where(t >= 1000 * MS, 5.0, 0.0)
    delay = 37 * MS
    resp_t = t + delay
    r = _one({"kind": "latency", "from": "tl/sp", "signal": "p/y", "threshold": "50%", "max": "40ms"},
             {"tl/sp": (t, cause), "p/y": (resp_t, cause)})
    assert r.value == pytest.approx(0.037, abs=1e-12)
    assert r.passed is True
    assert r.name == "latency(tl/sp -> p/y)"


def test_latency_never_responds():
    t = _t(100)
    r = _one({"kind": "latency", "from": "tl/sp", "signal": "p/y", "threshold": 0.5},
             {"tl/sp": (t, np.where(t >= 10 * MS, 1.0, 0.0)), "p/y": (t, np.zeros(100))})
    assert r.passed is False and r.value == math.inf and "never moved" in r.message


# --- unevaluable checks fail, they don't raise -------------------------------------------------------


def test_missing_signal_fails_with_message_naming_it():
    t = _t(10)
    res = evaluate(_checks({"kind": "bounds", "signal": "plant/sped", "max": 1},
                           {"kind": "bounds", "signal": "plant/speed", "max": 100}),
                   ArrayStore({"plant/speed": (t, np.zeros(10))}))
    assert res[0].passed is False and res[0].value is None
    assert "plant/sped.value" in res[0].message and "plant/speed.value" in res[0].message  # near match
    assert res[1].passed is True  # one bad check doesn't stop the others


def test_empty_window_fails():
    t = _t(10)
    r = _one({"kind": "rmse", "signal": "p/y", "target": 0, "window": [5, 6]}, {"p/y": (t, np.zeros(10))})
    assert r.passed is False and "no samples of p/y in the window" in r.message


def test_no_step_fails():
    t = _t(10)
    r = _one({"kind": "overshoot", "signal": "p/y", "target": 0}, {"p/y": (t, np.zeros(10))})
    assert r.passed is False and "no step" in r.message


# --- the spec ----------------------------------------------------------------------------------------


class _Scenario(msgspec.Struct):
    checks: list[Check]


@pytest.mark.parametrize(
    ("entry", "fragment"),
    [
        ({"kind": "settling_time", "signal": "a/b", "target": 1, "max": [1]}, "$.checks[2].max"),
        ({"kind": "bounds", "signal": "a/b", "min": 0, "mxa": 1}, "mxa"),
        ({"kind": "bounds", "signal": "a/b"}, "give 'min', 'max' or both"),
        ({"kind": "rmse", "signal": "a/b"}, "exactly one of 'ref'"),
        ({"kind": "settling_time", "signal": "a/b", "target": 1, "max": "3 parsecs"}, "max:"),
        ({"kind": "within", "signal": "ab", "target": 1, "tolerance": 1, "by": 1}, "signal:"),
        ({"kind": "overshoot", "signal": "a/b", "target": 1, "max": "five"}, "'5%'"),
        ({"kind": "median", "signal": "a/b"}, "$.checks[2].kind"),
    ],
)
def test_spec_errors_name_the_place(entry, fragment):
    ok = {"kind": "bounds", "signal": "a/b", "max": 1}
    with pytest.raises(msgspec.ValidationError) as exc:
        msgspec.convert({"checks": [ok, ok, entry]}, _Scenario)
    assert fragment in str(exc.value)
    assert "$.checks[2]" in str(exc.value)


def test_spec_fields_and_defaults():
    lat, st = _checks({"kind": "latency", "from": "timeline/speed_ref", "signal": "bridge/speed", "threshold": 0.5},
                      {"kind": "settling_time", "signal": "bridge/speed", "target": 1, "tolerance": "5%"})
    assert isinstance(lat, Latency) and lat.source == "timeline/speed_ref"
    assert isinstance(st, SettlingTime) and st.label() == "settling_time(bridge/speed)"
    assert msgspec.to_builtins(lat)["from"] == "timeline/speed_ref"  # round-trips under the YAML name
    sig = _shifted_step(0.0, 1.0)
    five = _one({"kind": "settling_time", "signal": "plant/speed", "target": 1, "window": [1, 4], "tolerance": "5%"}, sig)
    frac = _one({"kind": "settling_time", "signal": "plant/speed", "target": 1, "window": [1, 4], "tolerance": 0.05}, sig)
    assert five.value == frac.value == pytest.approx(0.1 * math.log(20), abs=DT)


def test_every_check_value_is_a_plain_float_even_on_nan_data():
    """A sweep writes each point's results as JSON: a value that is numpy's float64 (NaN data, an RMSE, a
    mean) crashed it ("Encoding objects of type numpy.float64 is unsupported")."""
    t = _t(1000)
    y = np.where(t > 500 * MS, np.nan, 1.0 - np.exp(-(t / 1e9) / 0.05))
    signals = {"a/y": (t, y), "a/r": (t, np.ones_like(y))}
    common = {"signal": "a/y", "ref": "a/r"}
    checks = _checks({"kind": "rmse", "max": 1.0, **common}, {"kind": "steady_state_error", "max": 1.0, **common},
                     {"kind": "overshoot", "max": "5%", **common}, {"kind": "settling_time", "max": 0.4, **common},
                     {"kind": "rise_time", "max": 0.4, **common}, {"kind": "bounds", "signal": "a/y", "min": 0, "max": 2},
                     {"kind": "within", "signal": "a/y", "target": 1.0, "tolerance": 0.01, "by": 0.9},
                     {"kind": "within", "signal": "a/r", "target": 1.0, "tolerance": 0.01, "by": 0.9},
                     {"kind": "bounds", "signal": "a/r", "min": 0, "max": 0.5})
    results = evaluate(checks, ArrayStore(signals))
    assert all(r.value is None or type(r.value) is float for r in results), [(r.kind, type(r.value)) for r in results]
    assert all(r.at_s is None or type(r.at_s) is float for r in results)
    msgspec.json.encode(msgspec.to_builtins(results))  # what the sweep's manifest does
