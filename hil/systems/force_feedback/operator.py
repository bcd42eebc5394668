"""Node type ``teleop.operator``: a master terminal with its human user, as a model.

The user of Huang & Ishibashi 2024 watches the slave's video and holds a haptic stylus that renders the
slave's force (Eq. 3, capped at 3.3 N). The model is the digest's visuomotor tracker (§5.4) along the
motion axis, plus the one mechanism its §5.8 prototype lacks::

    seen       = the slave's state as it arrived (network delay d, on the link) plus the reaction time tau_h
    v_ff       = low-pass(tau_ff) of the seen velocity of arm 1             # follow the moving arm
    dx/dt      = v_ff + correction + n(t)                                    # n: Ornstein-Uhlenbeck motor noise
    F_m        = Eq. 3 of the force as it arrived (scale K_F, cap 3.3 N)     # felt at once, no reaction time
    M          = x + F_m,y / k_h                                             # the hand yields to the felt force

**The added mechanism: move-and-wait.** With a round trip ``2 d + tau_h`` above ``wait_above``, the user
stops correcting continuously and corrects in moves: he measures the error he sees, removes it over
``move_time``, then waits a full round trip until the result of that move can be seen before the next
correction. This is what people do under a transmission delay (Ferrell 1965, *Remote manipulation with
transmission delay*; Sheridan & Ferrell 1963), and it is the candidate of §5.8 that changes *how a user's
error grows with his delay*: the prototype's users keep correcting an error their own earlier
corrections have already removed but they cannot see yet, so a user's error grows at least linearly with
delay and no weighting of two users can both favour full authority at 250-300 ms (method 1 beating the
conventional method) and 0.8 authority at 600 ms (method 2 beating method 1) -- the contradiction §5.8
shows. A waiting user does not over-correct, so his contribution should grow more slowly at large
delays; the other two candidates (the low-weight user's effort dropping, force-dependent noise) leave the
linear growth in place. Measured on the rig (3 trials, (0, 600) ms): with move-and-wait the conventional
method's mean |F| was 1.36 N and method 2's 0.93 N, without it 1.27 and 0.91 N (95 % CIs +-0.06-0.13 N) --
no significant change, and method 1 (the zero-delay user alone, ~0.6 N) stays below method 2: in this
model the mechanism does not resolve the contradiction (see the guide). Below the threshold the user corrects continuously (``kp``). The user knows his
round trip as a user would: from how old the video is (the state's time stamp), not from a setting.

Inputs: ``state`` (:class:`hil.systems.force_feedback.slave.SlaveState`, from the slave through the delayed link).
Outputs: ``position`` [m] (M, to the slave through the delayed link), ``force`` [N] (Eq. 3, the force the
device renders, along the motion axis), ``mode`` (1 while moving-and-waiting, else 0).
The noise comes from ``ctx.rng`` (the scenario seed and the node's name), so two users' noises differ
and every layout draws the same.
"""

from __future__ import annotations

import math
from collections import deque

from hil.systems.force_feedback.slave import SlaveState, reflect
from hil.node import Node, NodeError, Params
from hil.time import Duration
from hil.time.duration import to_ns


class Operator(Node):
    """A delayed human user at a master terminal (see the module docstring)."""

    class Params(Params):
        reaction_time: Duration = "200ms"  # tau_h: visuomotor reaction time
        feedforward_tau: Duration = "100ms"  # smoothing of the seen velocity of arm 1
        kp: float = 0.8  # [1/s] continuous visual correction gain
        noise_std: float = 0.003  # [m/s] stationary std of the motor-noise velocity (OU)
        noise_tau: Duration = "300ms"  # its correlation time
        hand_stiffness: float = 400.0  # [N/m] k_h: how far the hand yields to the felt force
        force_scale: float = 0.3  # K_scale^(F) of Eq. 3 (not given in the paper)
        force_cap: float = 3.3  # [N] the haptic device's maximum force (paper)
        #: Move-and-wait when the round trip 2 d + tau_h exceeds this (a very large value: never).
        wait_above: Duration = "800ms"
        move_time: Duration = "300ms"  # one corrective move
        move_gain: float = 1.0  # the fraction of the seen error one move removes

    period = "1ms"

    def setup(self) -> None:
        p = self.params
        for name in ("kp", "noise_std", "move_gain"):
            if not getattr(p, name) >= 0:
                raise NodeError(f"{name} must be >= 0, got {getattr(p, name)}", where=["params", name])
        for name in ("hand_stiffness", "force_cap"):
            if not getattr(p, name) > 0:
                raise NodeError(f"{name} must be positive, got {getattr(p, name)}", where=["params", name])
        for name in ("feedforward_tau", "noise_tau", "move_time"):
            if not to_ns(getattr(p, name)) > 0:
                raise NodeError(f"{name} must be positive", where=["params", name])
        self.state_in = self.input("state", SlaveState)
        self.position_out = self.output("position", unit="m")
        self.force_out = self.output("force", unit="N")
        self.mode_out = self.output("mode")

    def start(self, t_ns: int) -> None:
        p = self.params
        self._tau_h = to_ns(p.reaction_time)
        self._tau_ff_s = to_ns(p.feedforward_tau) / 1e9
        self._tau_n_s = to_ns(p.noise_tau) / 1e9
        self._wait_above = to_ns(p.wait_above)
        self._move_ns = to_ns(p.move_time)
        self._rng = self.ctx.rng
        self._t = t_ns
        self._seen: deque[tuple[int, SlaveState]] = deque()  # (arrived at, state), waiting out tau_h
        self._view: SlaveState | None = None  # what the user acts on now
        self._view_prev: tuple[int, float] | None = None  # (arrival, y1) of the view before
        self._v_ff = 0.0
        self._x = 0.0
        self._noise = 0.0
        self._age_ns = 0  # how old the latest state was on arrival: the user's sense of his delay
        self._move_end = t_ns  # the current move's end (moving while t < it)
        self._move_rate = 0.0
        self._next_move = t_ns  # no new move before (waiting for the last one's result)
        self._mode = -1.0
        self._v_seen = 0.0

    def step(self, t_ns: int) -> None:
        p = self.params
        dt = (t_ns - self._t) / 1e9
        self._t = t_ns
        if self.state_in.fresh:
            for header, state in self.state_in.samples:
                self._seen.append((t_ns, state))
                self._age_ns = t_ns - header.t_ns
        tau_h = self._tau_h
        while self._seen and self._seen[0][0] + tau_h <= t_ns:
            arrived, self._view = self._seen.popleft()
            if self._view_prev is not None and arrived > self._view_prev[0]:
                v_seen = (self._view.y1 - self._view_prev[1]) / ((arrived - self._view_prev[0]) / 1e9)
            else:
                v_seen = 0.0
            self._view_prev = (arrived, self._view.y1)
            self._v_seen = v_seen
        if dt > 0:
            if self._view_prev is not None:
                self._v_ff += (self._v_seen - self._v_ff) * min(dt / self._tau_ff_s, 1.0)
            a = math.exp(-dt / self._tau_n_s)
            self._noise = a * self._noise + p.noise_std * math.sqrt(1.0 - a * a) * float(self._rng.standard_normal())
            self._x += (self._v_ff + self._correction(t_ns) + self._noise) * dt
        force = (0.0, 0.0, 0.0)
        if self.state_in.msg is not None:
            s = self.state_in.msg
            force = reflect((s.fx, s.fy, s.fz), p.force_scale, p.force_cap)
        self.position_out.publish(value=self._x + force[1] / p.hand_stiffness)
        self.force_out.publish(value=force[1])

    def _correction(self, t_ns: int) -> float:
        """The visual correction velocity: continuous below the threshold, moves and waits above it."""
        p = self.params
        if self._view is None:
            return 0.0
        error = self._view.y1 - self._view.y2
        round_trip = 2 * self._age_ns + self._tau_h
        waiting = round_trip > self._wait_above
        if self._mode != float(waiting):  # published when it changes (and first)
            self._mode = float(waiting)
            self.mode_out.publish(value=self._mode)
        if not waiting:
            return p.kp * error
        if t_ns < self._move_end:
            return self._move_rate
        if t_ns >= self._next_move:
            move = self._move_ns
            self._move_rate = p.move_gain * error / (move / 1e9)
            self._move_end = t_ns + move
            self._next_move = self._move_end + round_trip  # until this move's result is in view
            return self._move_rate
        return 0.0
