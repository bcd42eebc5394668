"""Node type ``ground_truth.pose``: an external pose reference (a LIDAR SLAM, a tracking system) that
samples a plant's true planar pose at its own, irregular times, with noise.

Paper B's reference is LIDAR + SLAM: a new scan only once SLAM is done, so samples come D_p ∈ [200, 300] ms
apart (``interval: [200ms, 300ms]``, drawn uniformly, on this node's period grid); a tracking system
(Paper A's VIVE) is a fixed interval and sub-millimetre noise. Noise is white Gaussian per axis
(``xy_std``) and on the heading (``psi_std``), drawn from the scenario seed: the same in every run and
layout. The first sample is taken at the first step that has the true pose.
"""

from __future__ import annotations

import math

from hil.bus.schemas import Pose2D
from hil.node import Node, NodeError, Params
from hil.time import Duration
from hil.time.duration import to_ns


class GroundTruthPose(Node):
    """x, y, psi (the plant's true pose) -> ``pose`` (Pose2D, noisy, at irregular times)."""

    class Params(Params):
        #: Time between samples, drawn uniformly from [min, max] (equal: a fixed rate).
        interval: tuple[Duration, Duration] = (0.2, 0.3)
        xy_std: float = 0.0  # m, per axis
        psi_std: float = 0.0  # rad

    def setup(self) -> None:
        lo, hi = (to_ns(v) for v in self.params.interval)
        if not 0 < lo <= hi:
            raise NodeError("interval: expected [min, max] with 0 < min <= max", where=["params", "interval"])
        if not (self.params.xy_std >= 0 and self.params.psi_std >= 0):
            raise NodeError("xy_std and psi_std must be zero or more", where=["params"])
        self._lo, self._hi = lo, hi
        self.x, self.y, self.psi = (self.input(n, unit=u) for n, u in (("x", "m"), ("y", "m"), ("psi", "rad")))
        self.out = self.output("pose", Pose2D)

    def start(self, t_ns: int) -> None:
        self._rng = self.ctx.rng
        self._next: int | None = None

    def step(self, t_ns: int) -> None:
        if self.x.msg is None or self.y.msg is None or self.psi.msg is None:
            return
        if self._next is not None and t_ns < self._next:
            return
        p = self.params
        noise = self._rng.standard_normal(3)
        self.out.publish(x=self.x.value + p.xy_std * float(noise[0]), y=self.y.value + p.xy_std * float(noise[1]),
                         psi=math.remainder(self.psi.value + p.psi_std * float(noise[2]), 2.0 * math.pi))
        self._next = t_ns + int(self._rng.integers(self._lo, self._hi, endpoint=True))
