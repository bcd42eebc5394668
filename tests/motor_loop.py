"""What a real-time run of the motor speed loop over a real OS device path must show, whatever the machine's
load: frames conserved end to end and in order, clean decoding, and a loop that is closed (the motor's true
speed follows the reference down from 20 to 5 rad/s on average). Timing (settling, overshoot) is the scenario's own
checks: on a loaded machine they fail, through an SLCAN adapter most of the time (docs/guide.md)."""

from __future__ import annotations

import json
from pathlib import Path

from hil.devices import read_counters
from hil.record import read_samples


def _series(samples, topic):
    return [(t / 1e9, json.loads(p)["value"]) for t, _, p in samples[topic]]


def _mean(series, a, b):
    vals = [v for t, v in series if a <= t < b]
    return sum(vals) / len(vals)


def check_motor_loop(out: Path, bridge: str, motor: str, in_flight: int = 20) -> tuple[float, float]:
    """Assert that the frames of the run in ``out`` (a finished run folder) were conserved, in order and clean;
    ``bridge``/``motor`` are its counter files' names (``can0.bridge``). Returns the motor's mean true speed in
    the 10, 20 and 5 rad/s holds (for :func:`loop_closed`)."""
    counters = read_counters(str(out))
    b, m = counters[bridge]["counters"], counters[motor]["counters"]
    assert b["bad_packets"] == 0 and b["send_errors"] == 0, b
    assert m["sent"] > 200, m  # a 1 kHz ECU over 4 s: most steps may be skipped on a loaded machine
    assert m["sent"] - in_flight <= b["received"] <= m["sent"], (m, b)  # (frames in flight at the end)
    assert b["sent"] - in_flight <= m["received"] <= b["sent"], (m, b)
    samples = read_samples(str(out / "recording.mcap"))
    counter = [v for _, v in _series(samples, "bridge/EncoderFeedback.Counter")]
    assert len(counter) == b["received"]
    assert all((y - x) % 16 == 1 for x, y in zip(counter, counter[1:])), "a feedback frame was lost or reordered"
    stats = json.loads(samples["bridge/stats"][-1][2])["fields"]
    assert stats["decode_error"] == stats["wrong_length"] == stats["unknown_id"] == 0, stats
    omega = _series(samples, "motor/omega")
    return _mean(omega, 0.7, 1.2), _mean(omega, 1.7, 2.2), _mean(omega, 3.2, 4.0)


def loop_closed(at10: float, at20: float, at5: float) -> bool:
    """The motor runs, stays below the speed of an open loop (12 V: 29 rad/s on every step), and follows the
    reference from 20 down to 5 rad/s (a fixed command could not hold 5 rad/s after 20). The first step's
    hold is the part a burst of load at the start spoils most: only required to be reached at all."""
    return at10 > 0 and at5 + 5 < at20 < 26 and abs(at5 - 5) < 2.5