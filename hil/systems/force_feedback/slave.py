"""Node type ``teleop.slave``: the slave terminal of a dual-user remote robot with force feedback.

Huang & Ishibashi 2024 (*Appl. Sci.* 14, 9376; digest ``shared/papers/force_feedback.md`` §2): two users
steer one robot arm (arm 2) holding a stick with another arm (arm 1); every ~3.5 ms the slave combines
the two users' latest positions into the arm's position command and sends the measured force back.

Robot position control, ``S_t = w1 M1_{t-1} + w2 M2_{t-1}`` with the per-cycle step limited to
``v_max`` x period (the paper's V term, read as a clip: digest §2.3 reading B), where the weights are

- ``conventional`` (Eq. 4): 1/2, 1/2;
- ``method1`` (Eq. 5): each user's weight is the *other* user's delay over the total (the zero-delay user
  of a (0, d) pair steers alone); (0, 0) falls back to Eq. 4;
- ``method2`` (Eqs. 6-7): ``a = 0.0057 d_hi + 0.5458`` (d_hi the larger one-way delay in ms); if a <= 1
  the plain average, else the lower-delay user is weighted a : 1. Equal delays get equal weights
  (Eq. 7 as printed would favour whichever user is labelled 1; digest §2.3).

The delays the weights use are ``delays`` (one-way, per user): the configured network delays, as the
paper's NIST Net settings were known. The network itself is the bus: the scenario puts those delays on
the links between the operators and this node (``latency:``), never in a node; the slave checks that
the users' positions arrive about as old as ``delays`` says and logs a warning once if not.

Inputs: ``m1 m2`` [m] (the users' device positions, workspace-mapped), ``fx fy fz`` [N] (arm 2's flange
force, decoded from the CAN force sensor), ``y1 y2`` [m] (the arms' positions: what the slave's camera
shows). Outputs: ``command`` [m] (S_t, to arm 2's servo), ``force`` [N] (|F|, the paper's logged
magnitude), ``state`` (:class:`SlaveState`, force and camera view, one sample per cycle, to both users),
``w1`` (user 1's weight, at the first step).
"""

from __future__ import annotations

import math
from typing import Literal

from hil.bus.schemas import Message
from hil.node import Node, NodeError, Params
from hil.time import Duration
from hil.time.duration import to_ns

METHODS = ("conventional", "method1", "method2")
#: Eq. 6: a = A_SLOPE * d_hi [ms] + A_INTERCEPT.
A_SLOPE, A_INTERCEPT = 0.0057, 0.5458
#: How far a position's age may be from its configured delay before the slave warns (one operator
#: period and one slave cycle fit well within it).
DELAY_TOLERANCE_NS = 20_000_000


class SlaveState(Message):
    """What the slave terminal sends each user every cycle: arm 2's force [N] (sensor frame) and the camera's
    view of the two arms' positions [m] along the motion axis."""

    fx: float = 0.0
    fy: float = 0.0
    fz: float = 0.0
    y1: float = 0.0
    y2: float = 0.0


def weights(method: str, d1_ms: float, d2_ms: float) -> tuple[float, float]:
    """The weights (w1, w2) of users 1 and 2 under Eq. 4, Eq. 5 or Eqs. 6-7, from one-way delays in ms."""
    if method == "conventional":
        return 0.5, 0.5
    if method == "method1":
        total = d1_ms + d2_ms
        if total <= 0:
            return 0.5, 0.5
        return d2_ms / total, d1_ms / total
    if method == "method2":
        if d1_ms == d2_ms:
            return 0.5, 0.5
        a = A_SLOPE * max(d1_ms, d2_ms) + A_INTERCEPT
        w_lo = 0.5 if a <= 1.0 else a / (a + 1.0)
        return (w_lo, 1.0 - w_lo) if d1_ms < d2_ms else (1.0 - w_lo, w_lo)
    raise ValueError(f"unknown method {method!r} (methods: {', '.join(METHODS)})")


def reflect(force: tuple[float, float, float], scale: float, cap: float) -> tuple[float, float, float]:
    """Eq. 3: the force a user's haptic device renders, ``scale * F``, its magnitude capped at ``cap``
    (the 3D Systems Touch's 3.3 N) with its direction kept."""
    fx, fy, fz = (scale * f for f in force)
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if norm > cap:
        k = cap / norm
        return fx * k, fy * k, fz * k
    return fx, fy, fz


class SlaveController(Node):
    """Arm 2's position control from two delayed users (Eqs. 4-7), and the force sent back."""

    class Params(Params):
        method: Literal["conventional", "method1", "method2"] = "conventional"
        #: One-way network delay of user 1 and user 2 (the links' latency in the scenario).
        delays: tuple[Duration, Duration] = (0, 0)
        #: Maximum arm speed [m/s] (the paper's V_max = 5 mm/ms).
        v_max: float = 5.0
        #: Initial position command [m] (what the slave holds before a user's first position arrives).
        initial: float = 0.0

    period = "3.5ms"

    def setup(self) -> None:
        p = self.params
        if not p.v_max > 0:
            raise NodeError(f"v_max must be positive, got {p.v_max}", where=["params", "v_max"])
        if any(to_ns(d) < 0 for d in p.delays):
            raise NodeError(f"delays must not be negative, got {list(p.delays)}", where=["params", "delays"])
        self.m_in = (self.input("m1", unit="m"), self.input("m2", unit="m"))
        self.f_in = (self.input("fx", unit="N"), self.input("fy", unit="N"), self.input("fz", unit="N"))
        self.y1_in = self.input("y1", unit="m")
        self.y2_in = self.input("y2", unit="m")
        self.command_out = self.output("command", unit="m")
        self.force_out = self.output("force", unit="N")
        self.state_out = self.output("state", SlaveState)
        self.w1_out = self.output("w1")

    def start(self, t_ns: int) -> None:
        p = self.params
        self._delays_ns = tuple(to_ns(d) for d in p.delays)
        self.w = weights(p.method, *(d / 1e6 for d in self._delays_ns))
        self.command = p.initial
        self._warned = False
        self._first = True

    def step(self, t_ns: int) -> None:
        p = self.params
        m = []
        for i, port in enumerate(self.m_in):
            if port.msg is None:
                m.append(p.initial)
                continue
            if port.fresh and not self._warned and abs((t_ns - port.t_ns) - self._delays_ns[i]) > DELAY_TOLERANCE_NS:
                self._warned = True
                self.log(f"user {i + 1}'s positions arrive {(t_ns - port.t_ns) / 1e6:.1f} ms old, but delays says "
                         f"{self._delays_ns[i] / 1e6:g} ms: the weights assume the configured delay", "warning")
            m.append(port.msg.value)
        target = self.w[0] * m[0] + self.w[1] * m[1]
        limit = p.v_max * self.ctx.period_ns / 1e9 if self.ctx.period_ns > 0 else math.inf
        self.command += min(max(target - self.command, -limit), limit)
        self.command_out.publish(value=self.command)
        f = tuple(0.0 if port.msg is None else port.msg.value for port in self.f_in)
        self.force_out.publish(value=math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]))
        self.state_out.publish(SlaveState(fx=f[0], fy=f[1], fz=f[2],
                                          y1=self.y1_in.msg.value if self.y1_in.msg is not None else 0.0,
                                          y2=self.y2_in.msg.value if self.y2_in.msg is not None else 0.0))
        if self._first:
            self._first = False
            self.w1_out.publish(value=self.w[0])
