"""encoder.speed: unwrapping through several wraps, exact constant speed, the low-pass filter."""

import math

import pytest

from hil.bus import codec
from hil.bus.header import Header
from hil.bus.schemas import Scalar
from hil.estimation.encoder import EncoderSpeed

CPR = 16384


def run(counts, period_ns=1_000_000, **params):
    node = EncoderSpeed("speed", EncoderSpeed.Params(**params))
    node.setup()
    out = {"angle": [], "speed": []}
    for name in out:
        node.outputs[name]._sink = lambda port, header, payload, name=name: out[name].append(codec.decode(Scalar, payload).value)
    node.start(0)
    for k, c in enumerate(counts):
        t = (k + 1) * period_ns
        node.inputs["count"]._deliver(t - period_ns + 1, k, Header(t - period_ns, k, "enc"), codec.encode(Scalar(value=float(c))))
        node.now_ns = t
        node.inputs["count"]._advance(t)
        node.step(t)
    return out


@pytest.mark.parametrize("per_step", [700, -700, 8191, -8191, 1])
def test_constant_speed_through_wraps_is_exact(per_step):
    n = 200  # 700 counts/ms: 8.5 revolutions
    start = 16000
    out = run([(start + k * per_step) % CPR for k in range(n)])
    expected = per_step * 2 * math.pi / CPR / 1e-3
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
    node = EncoderSpeed("speed")
    node.setup()
    published = []
    node.outputs["speed"]._sink = lambda *a: published.append(a)
    node.start(0)
    node.now_ns = 1_000_000
    node.inputs["count"]._advance(1_000_000)
    node.step(1_000_000)
    assert published == []


def test_frame_stamps_give_the_speed_when_counts_arrive_in_bursts():
    """Counts published irregularly (two in one step, then none) still give the true speed from their stamps."""
    from hil.bus.header import Header
    from hil.bus.schemas import Scalar  # noqa: F401
    from hil.estimation.encoder import EncoderSpeed

    node = EncoderSpeed("speed", EncoderSpeed.Params(stamped=True))
    node.setup()
    node.start(0)
    out = []
    node.speed_out._sink = lambda p, h, d: out.append(float(d.split(b":")[1].rstrip(b"}")))
    counts_per_ms = 100  # 100 counts/ms at 16384 counts/rev
    true_speed = counts_per_ms * 1000 * 2 * 3.141592653589793 / 16384
    seq = 0
    # (bridge step, measurement times in ms delivered at that step)
    bursts = [(1, [0]), (2, [1]), (3, []), (4, [2, 3]), (5, [4]), (6, []), (7, [5, 6])]
    for step, meas in bursts:
        t = step * 1_000_000
        for m in meas:
            seq += 1
            h = Header(t - 1, seq, "bridge")
            node.count._deliver(t, seq, h, b'{"value":%d}' % ((m * counts_per_ms) % 16384))
            node.stamp._deliver(t, seq, h, b'{"value":%r}' % (m / 1000))
        node.count._advance(t)
        node.stamp._advance(t)
        node.now_ns = t
        node.step(t)
    assert out[-1] == pytest.approx(true_speed, rel=1e-9)
    assert all(v == pytest.approx(true_speed, rel=1e-9) for v in out[1:])
