"""The teleoperation rig: the weighting laws (Eqs. 4-7), force reflection with the 3.3 N cap (Eq. 3), the
slave's step limit and delay check, the operator's move-and-wait, and the trial scenario -- passing in
virtual time, bit-identical in one process and across processes, its delays on the links."""

from __future__ import annotations

import json
import math

import pytest
from ruamel.yaml import YAML

from hil.systems.force_feedback.operator import Operator
from hil.systems.force_feedback.slave import SlaveController, SlaveState, reflect, weights
from hil.runner import PASSED, run
from hil.scenario import load
from hil.testing import Harness
from tests.conftest import ROOT

FOLDER = ROOT / "scenarios" / "force_feedback"


def test_conventional_is_the_plain_average():
    assert weights("conventional", 0, 600) == (0.5, 0.5)


@pytest.mark.parametrize(("d", "w1"), [((50, 100), 2 / 3), ((0, 300), 1.0), ((50, 600), 0.9231), ((0, 0), 0.5)])
def test_method1_weights_each_user_by_the_other_users_delay(d, w1):
    a, b = weights("method1", *d)
    assert a == pytest.approx(w1, abs=1e-4) and a + b == pytest.approx(1.0)


@pytest.mark.parametrize(("d_hi", "w_lo"), [(0, 0.5), (50, 0.5), (79, 0.5), (80, 0.50045), (100, 0.5274), (600, 0.7986)])
def test_method2_weights_the_lower_delay_user_a_to_1_from_79_68_ms(d_hi, w_lo):
    lo, hi = weights("method2", 0, d_hi)
    assert lo == pytest.approx(w_lo, abs=1e-4)
    assert weights("method2", d_hi, 0) == (hi, lo)  # the labels do not matter
    assert weights("method2", 300, 300) == (0.5, 0.5)  # equal delays: equal weights (Eq. 7 would favour user 1)


def test_reflection_caps_the_magnitude_at_3_3_n_and_keeps_the_direction():
    assert reflect((1.0, 2.0, 2.0), 0.3, 3.3) == pytest.approx((0.3, 0.6, 0.6))
    fx, fy, fz = reflect((30.0, 40.0, 0.0), 0.3, 3.3)
    assert math.hypot(fx, fy, fz) == pytest.approx(3.3) and fx / fy == pytest.approx(0.75)


def test_slave_commands_the_weighted_position_no_faster_than_v_max():
    slave = SlaveController("slave", SlaveController.Params(method="method1", delays=("0ms", "100ms")))
    with Harness(slave) as h:
        h.feed("m1", 0.1, at=0)
        h.feed("m2", -0.5, at=0)
        h.run(until="50ms")
        cmd = h.values("command")
        assert cmd[1] == pytest.approx(5.0 * 0.0035)  # 17.5 mm a cycle at most (V_max = 5 mm/ms)
        assert cmd[-1] == pytest.approx(0.1)  # then w = (1, 0): user 1's position
        assert h.values("w1")[-1] == 1.0


def test_slave_warns_when_the_positions_are_older_than_its_delays_say():
    slave = SlaveController("slave", SlaveController.Params(delays=("0ms", "0ms")))
    with Harness(slave) as h:
        h.feed("m1", 0.0, at=0, latency="200ms")
        h.run(until="300ms")
        logs = [m.text for _, m in h.published("log")]
        assert len(logs) == 1 and "203.0 ms old" in logs[0]  # seen at the first slave step after 200 ms


def _operator_mode(latency: str) -> list[float]:
    op = Operator("op", Operator.Params(noise_std=0.0))
    with Harness(op, periods={"op": "3.5ms"}) as h:
        for k in range(400):
            h.feed("state", SlaveState(y1=0.01, y2=0.0), at=f"{k * 3.5}ms", latency=latency)
        h.run(until="1.5s")
        return h.values("mode"), h.values("position")


def test_operator_moves_and_waits_only_when_the_round_trip_is_long():
    mode, pos = _operator_mode("100ms")  # round trip 0.2 + 0.2 s: continuous correction
    assert mode == [0.0] and pos[-1] > 0.001
    mode, pos = _operator_mode("400ms")  # 1.0 s: move and wait
    assert mode[-1] == 1.0
    # one move of 300 ms removes the 10 mm error seen, then he waits a round trip before the next
    assert pos[-1] == pytest.approx(0.01, rel=0.01)  # (to a step of the 3.5 ms clock)


def _doc(name: str) -> dict:
    return YAML(typ="safe").load((FOLDER / name).read_text())


def test_experiment_runs_the_trials_rig():
    trial, experiment = _doc("trial.yaml"), _doc("experiment.yaml")
    for key in ("rig", "wiring", "signals", "timeline", "checks", "duration", "timeline_period"):
        assert experiment[key] == trial[key], key
    sweep = experiment["sweep"]
    assert sweep["seeds"] == 20 and sweep["mode"] == "zip"
    params = sweep["params"]
    assert len({len(v) for v in params.values()}) == 1 and len(params["rig.nodes.slave.params.method"]) == 75
    d1, d2 = params["wiring.0.latency"], params["wiring.2.latency"]
    assert params["wiring.1.latency"] == d1 and params["wiring.3.latency"] == d2  # both directions delayed
    assert [list(p) for p in params["rig.nodes.slave.params.delays"]] == [[a, b] for a, b in zip(d1, d2)]
    paper = json.loads((ROOT / "hil" / "systems" / "force_feedback" / "data" / "force_feedback_huang2024.json").read_text())
    ms = [[int(a.removesuffix("ms")), int(b.removesuffix("ms"))] for a, b in zip(d1, d2)]
    assert ms == paper["delay_pairs"]["ms"] * 3  # the paper's 25 pairs, once per method


def test_trial_passes_and_is_bit_identical_across_layouts(tmp_path):
    recs = []
    for layout in ("inproc", "procs"):
        res = run(load(str(FOLDER / "trial.yaml"), overrides=["duration=2s"]), layout=layout, out_dir=str(tmp_path / layout))
        assert res.exit_code == PASSED, res.error or [r.message for r in res.results if not r.passed]
        recs.append((tmp_path / layout / "recording.mcap").read_bytes())
    assert len(recs[0]) > 10_000 and recs[0] == recs[1]
