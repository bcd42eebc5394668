"""Three-wheel omnidirectional base (Palacín, Rubies, Clotet 2022, APR-02; digest ``papers/odometry.md``
Part B): its kinematics, the 36 flower-shaped calibration trajectories, and two node types.

Kinematic parameters, in the paper's order and units (Eq. 15): ``p = (R_a, R_b, R_c, r_a, r_b, r_c, δ_a,
δ_b, δ_c)`` — centre→wheel distances R [m], wheel radii r [m], wheel angular positions δ [deg] in the robot
frame (X_R to the front, wheel a front-left). Wheel i rolls along (−sin δ_i, cos δ_i) at radius R_i::

    M row i = [−sin δ_i / r_i,  cos δ_i / r_i,  R_i / r_i]         wheel speeds  ω = M · (vx_b, vy_b, yaw rate)

Odometry (Eq. 4, forward Euler on the previous heading, T = 10 ms in the paper)::

    pose(k) = pose(k−1) + R(θ(k−1))⁻¹ · M⁻¹ · Δφ(k)              (T·ω(k) = Δφ(k), the encoders' increments)

Node types: ``omni.flower`` (the path planner: a Table A1 trajectory name or (v, α, ω) → the target wheel
speeds M_nominal · (v cos α, v sin α, ω) for t_r = d / v, then stop) and ``omni.odometry`` (encoder
angles or counts of the three wheels → pose, body twist and the wheel speeds E(k) it integrated).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hil.bus.schemas import Pose2D, Twist2D, Vector
from hil.node import Node, NodeError, Params
from hil.time import Duration
from hil.time.duration import to_ns

#: The paper's nominal parameters (Eq. 15) and calibration bounds (Eq. 16): R, r in metres, δ in degrees.
NOMINAL = (0.195, 0.195, 0.195, 0.148, 0.148, 0.148, 60.0, 180.0, 300.0)
LOWER = (0.170, 0.170, 0.170, 0.138, 0.138, 0.138, 58.0, 178.0, 298.0)
UPPER = (0.220, 0.220, 0.220, 0.158, 0.158, 0.158, 62.0, 182.0, 302.0)
PARAM_NAMES = ("R_a", "R_b", "R_c", "r_a", "r_b", "r_c", "delta_a", "delta_b", "delta_c")
WHEELS = ("a", "b", "c")


def matrix(p: Sequence[float]) -> np.ndarray:
    """M (Eq. 3): body twist (vx_b, vy_b, yaw rate) -> wheel angular speeds [rad/s]."""
    p = np.asarray(p, float)  # (9,) or (..., 9): then (..., 3, 3)
    R, r, d = p[..., 0:3], p[..., 3:6], np.radians(p[..., 6:9])
    return np.stack([-np.sin(d) / r, np.cos(d) / r, R / r], axis=-1)


def inverse(p: Sequence[float]) -> np.ndarray:
    """M⁻¹ in the paper's closed form (Eq. 6): wheel speeds -> body twist."""
    Ra, Rb, Rc, ra, rb, rc = (float(v) for v in p[0:6])
    da, db, dc = (math.radians(float(v)) for v in p[6:9])
    D = Ra * math.sin(db - dc) - Rb * math.sin(da - dc) + Rc * math.sin(da - db)
    if abs(D) < 1e-12:
        raise ValueError(f"singular wheel geometry (D = {D:g}): {tuple(p)}")
    return np.array([
        [ra * (Rb * math.cos(dc) - Rc * math.cos(db)), -rb * (Ra * math.cos(dc) - Rc * math.cos(da)),
         rc * (Ra * math.cos(db) - Rb * math.cos(da))],
        [ra * (Rb * math.sin(dc) - Rc * math.sin(db)), -rb * (Ra * math.sin(dc) - Rc * math.sin(da)),
         rc * (Ra * math.sin(db) - Rb * math.sin(da))],
        [ra * math.sin(db - dc), -rb * math.sin(da - dc), rc * math.sin(da - db)],
    ]) / D


def inverses(P: np.ndarray) -> np.ndarray:
    """M⁻¹ of every row of ``P`` (k, 9) at once: (k, 3, 3). Used by the vectorised calibration."""
    return np.linalg.inv(matrix(np.atleast_2d(P)))


# --- the 36 flower-shaped trajectories (Table A1) ---------------------------------------------------------

SPEED = 0.35  # m/s, every trajectory
DISTANCE = 1.0  # m, every trajectory: t_r = d / v = 2.857 s
TURN_RATE = 0.35  # rad/s, G (counter-clockwise) and B (clockwise) arcs


def _flower() -> dict[str, tuple[float, float, float]]:
    table = {}
    for family, omega in (("R", 0.0), ("G", TURN_RATE), ("B", -TURN_RATE)):
        for i in range(12):
            table[f"{family}{i + 1}"] = (SPEED, 30.0 * i, omega)
    return table


#: Trajectory name -> (v [m/s], α [deg] from X_R, ω [rad/s]); every one 1 m long (Table A1).
FLOWER: dict[str, tuple[float, float, float]] = _flower()

#: The paper's training subsets (Section 4): STA straight forward and ±120°, STB curved forward and ±120°,
#: STC every straight move, STD every curve, STE all 36.
STRATEGIES: dict[str, tuple[str, ...]] = {
    "STA": ("R1", "R5", "R9"),
    "STB": ("B2", "B6", "B10", "G12", "G4", "G8"),
    "STC": tuple(f"R{i}" for i in range(1, 13)),
    "STD": tuple(f"B{i}" for i in range(1, 13)) + tuple(f"G{i}" for i in range(1, 13)),
    "STE": tuple(FLOWER),
}


def wheel_targets(v: float, alpha_deg: float, omega: float, p: Sequence[float] = NOMINAL) -> np.ndarray:
    """Target wheel speeds [rad/s] of a robot-frame motion command (v, α, ω): M(p) · (v cos α, v sin α, ω)."""
    a = math.radians(alpha_deg)
    return matrix(p) @ np.array([v * math.cos(a), v * math.sin(a), omega])


# --- odometry (Eq. 4) ---------------------------------------------------------------------------------------


def integrate(increments: np.ndarray, Minv: np.ndarray, start: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Eq. 4 over wheel-angle increments Δφ (..., n, 3) [rad] with one M⁻¹ (3, 3) or one per leading index
    (..., 3, 3): poses (..., n + 1, 3), the start first. Forward Euler on the previous heading, vectorised
    (a cumulative sum), so a calibration evaluates a whole population of candidates at once."""
    d = np.asarray(increments, float)
    tw = np.einsum("...ij,...nj->...ni", Minv, d)  # body displacements per step
    th = start[2] + np.cumsum(tw[..., 2], axis=-1)
    prev = np.concatenate([np.full(th.shape[:-1] + (1,), float(start[2])), th[..., :-1]], axis=-1)
    c, s = np.cos(prev), np.sin(prev)
    x = start[0] + np.cumsum(c * tw[..., 0] - s * tw[..., 1], axis=-1)
    y = start[1] + np.cumsum(s * tw[..., 0] + c * tw[..., 1], axis=-1)
    poses = np.stack([x, y, th], axis=-1)
    first = np.broadcast_to(np.asarray(start, float), poses.shape[:-2] + (1, 3))
    return np.concatenate([first, poses], axis=-2)


class OmniParams(Params, kw_only=True):
    """The nine kinematic parameters (R, r in metres, δ in degrees), or M⁻¹ itself (row-major 3×3)."""

    R: tuple[float, float, float] = NOMINAL[0:3]
    r: tuple[float, float, float] = NOMINAL[3:6]
    delta_deg: tuple[float, float, float] = NOMINAL[6:9]
    #: M⁻¹ as rows (e.g. the paper's Eq. 17); when given, R, r and delta_deg are not used.
    inverse: list[list[float]] | None = None

    def vector(self) -> tuple[float, ...]:
        return (*self.R, *self.r, *self.delta_deg)

    def inverse_matrix(self) -> np.ndarray:
        if self.inverse is not None:
            m = np.asarray(self.inverse, float)
            if m.shape != (3, 3) or not np.all(np.isfinite(m)):
                raise NodeError(f"inverse: expected 3 rows of 3 finite numbers, got {self.inverse!r}",
                                where=["params", "inverse"])
            return m
        try:
            return inverse(self.vector())
        except ValueError as exc:
            raise NodeError(str(exc), where=["params"]) from None


class FlowerPlanner(Node):
    """Path planner: publishes the target wheel speeds ``omega_a``, ``omega_b``, ``omega_c`` [rad/s] of one
    motion (v, α, ω) from ``start`` for ``distance / v`` seconds (Table A1), zero before and after.

    The targets use the nominal kinematics (the robot's own belief); the plant moves by its true ones."""

    class Params(OmniParams):
        #: A Table A1 name (``R1``…``R12``, ``G1``…, ``B1``…); or give ``v``, ``alpha_deg`` and ``omega``.
        trajectory: str | None = None
        v: float = SPEED
        alpha_deg: float = 0.0
        omega: float = 0.0
        distance: float = DISTANCE
        start: Duration = 0.1

    def setup(self) -> None:
        p = self.params
        if p.trajectory is not None:
            if p.trajectory not in FLOWER:
                raise NodeError(f"trajectory: unknown {p.trajectory!r}; Table A1 has R1..R12, G1..G12, B1..B12",
                                where=["params", "trajectory"])
            v, alpha, omega = FLOWER[p.trajectory]
        else:
            v, alpha, omega = p.v, p.alpha_deg, p.omega
        if not v > 0 or not p.distance > 0:
            raise NodeError("v and distance must be positive", where=["params"])
        self.targets = np.linalg.solve(p.inverse_matrix(), [v * math.cos(math.radians(alpha)),
                                                            v * math.sin(math.radians(alpha)), omega])
        self._t0 = to_ns(p.start)
        self._t1 = self._t0 + round(p.distance / v * 1e9)
        self.outs = [self.output(f"omega_{w}", unit="rad/s") for w in WHEELS]

    def step(self, t_ns: int) -> None:
        moving = self._t0 <= t_ns < self._t1
        for out, target in zip(self.outs, self.targets):
            out.publish(value=float(target) if moving else 0.0)


class OmniOdometry(Node):
    """Wheel encoders -> pose (Eq. 4).

    Inputs ``a``, ``b``, ``c``: each wheel's encoder count, wrapping modulo ``counts_per_rev`` (unwrapped by
    the shortest difference, so a wheel turns less than half a revolution between samples), or its angle
    in radians when ``counts_per_rev`` is 0. A step integrates once all three wheels have a new sample
    (they are sampled together: on SYNC, or a frame with all wheels). Outputs: ``pose`` (world, Pose2D),
    ``twist`` (body frame) and ``wheels`` (ω(k) = Δφ(k) / T, the paper's E(k) series). ``pose`` goes out every
    step from the first sample on (the start pose first); ``twist`` and ``wheels`` only at a step that
    integrated, so E(k) holds every increment once: Δφ(k) = ω(k) · (t(k) − t(k−1)), t(0) the first pose's time."""

    WHEEL_NAMES = [f"omega_{w}" for w in WHEELS]

    class Params(OmniParams):
        counts_per_rev: int = 16384
        x0: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def setup(self) -> None:
        n = self.params.counts_per_rev
        if n == 1 or n < 0:
            raise NodeError("counts_per_rev: expected 0 (angles in rad) or at least 2",
                            where=["params", "counts_per_rev"])
        self.Minv = self.params.inverse_matrix()
        unit = "counts" if n else "rad"
        self.ins = [self.input(w, unit=unit) for w in WHEELS]
        self.pose_out = self.output("pose", Pose2D)
        self.twist_out = self.output("twist", Twist2D)
        self.wheels_out = self.output("wheels", Vector)

    def start(self, t_ns: int) -> None:
        self.pose = np.array(self.params.x0, float)
        self._raw: list[float] | None = None
        self._t_prev: int | None = None

    def _read(self) -> list[float] | None:
        if not all(p.fresh for p in self.ins):
            return None
        return [p.value for p in self.ins]

    def step(self, t_ns: int) -> None:
        raw = self._read()
        if raw is not None:
            if self._raw is not None:
                n = self.params.counts_per_rev
                if n:
                    half = n // 2
                    scale = 2.0 * math.pi / n
                    d = np.array([((round(b) - round(a) + half) % n - half) * scale for a, b in zip(self._raw, raw)])
                else:
                    d = np.array(raw) - np.array(self._raw)
                dt = (t_ns - self._t_prev) / 1e9  # step times: E(k) and the pose times agree exactly
                body = self.Minv @ d
                c, s = math.cos(self.pose[2]), math.sin(self.pose[2])
                self.pose = self.pose + np.array([c * body[0] - s * body[1], s * body[0] + c * body[1], body[2]])
                twist, speeds = body / dt, d / dt
                self.twist_out.publish(vx=float(twist[0]), vy=float(twist[1]), omega=float(twist[2]))
                self.wheels_out.publish(values=[float(v) for v in speeds], names=self.WHEEL_NAMES)
            self._raw, self._t_prev = raw, t_ns
        if self._raw is not None:
            self.pose_out.publish(x=float(self.pose[0]), y=float(self.pose[1]), psi=float(self.pose[2]))
