"""encoder.speed: unwrapping through several wraps, exact constant speed, the low-pass filter."""

import math

import pytest

from hil.estimation.encoder import EncoderSpeed
from hil.testing import Harness

CPR = 16384


def run(counts, period_ns=1_000_000, **params):
    """Count k is published at k periods and seen by the step one period later (sampled data)."""
    with Harness(EncoderSpeed("speed", EncoderSpeed.Params(**params)), periods={"speed": period_ns}) as h:
        for k, c in enumerate(counts):
            h.feed("count", float(c), at=k * period_ns)
        h.run(until=len(counts) * period_ns + 1)  # the steps at 0 (nothing yet), 1 .. len(counts) periods
        return {"angle": h.values("angle"), "speed": h.values("speed")}


@pytest.mark.parametrize("per_step", [700, -700, 8191, -8191, 1])
def test_constant_speed_through_wraps_is_exact(per_step):
    n = 200  # 700 counts/ms: 8.5 revolutions
    start = 16000
    out = run([(start + k * per_step) % CPR for k in range(n)])
    expected = per_step * 2 * math.pi / CPR / 1e-3
    assert len(out["speed"]) == n
    assert out["speed"][0] == 0.0
    assert out["speed"][1:] == pytest.approx([expected] * (n - 1), rel=1e-12)
    assert out["angle"][-1] == pytest.approx((start + (n - 1) * per_step) * 2 * math.pi / CPR, rel=1e-12)
    if abs(per_step) > 1:
        assert abs(out["angle"][-1] - out["angle"][0]) > 4 * 2 * math.pi  # several wraps


def test_filter_is_first_order():
    per_step, tau = 100, 0.01
    out = run([(k * per_step) % CPR for k in range(100)], filter_tau=tau)
    target = per_step * 2 * math.pi / CPR / 1e-3
    # the first difference is at the second step; after it: 1 - exp(-k dt / tau)
    for k in (1, 10, 50):
        assert out["speed"][k] == pytest.approx(target * (1 - math.exp(-k * 1e-3 / tau)), rel=1e-9)


def test_nothing_published_before_a_count():
    with Harness(EncoderSpeed("speed"), periods={"speed": "1ms"}) as h:
        h.run(until="2ms")  # steps at 0 and 1 ms, no count
        assert h.published("speed") == [] and h.published("angle") == []


def test_frame_stamps_give_the_speed_when_counts_arrive_in_bursts():
    """Counts published irregularly (two in one step, then none) still give the true speed from their stamps."""
    counts_per_ms = 100  # 100 counts/ms at 16384 counts/rev
    true_speed = counts_per_ms * 1000 * 2 * 3.141592653589793 / 16384
    # (encoder.speed step in ms, measurement times in ms of the counts it sees first at that step)
    bursts = [(1, [0]), (2, [1]), (3, []), (4, [2, 3]), (5, [4]), (6, []), (7, [5, 6])]
    with Harness(EncoderSpeed("speed", EncoderSpeed.Params(stamped=True)), periods={"speed": "1ms"}) as h:
        for step, meas in bursts:
            t = step * 1_000_000
            for m in meas:  # published (like a bridge's count and stamp) 1 ns before the step: visible at it
                h.feed("count", (m * counts_per_ms) % 16384, at=t - 1)
                h.feed("stamp", m / 1000, at=t - 1)
        h.run(until="8ms")
        out = h.values("speed")
    assert len(out) == 7  # one a step from the first count on (steps 1 .. 7 ms)
    assert out[-1] == pytest.approx(true_speed, rel=1e-9)
    assert all(v == pytest.approx(true_speed, rel=1e-9) for v in out[1:])
