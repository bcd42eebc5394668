"""Wheel odometry from encoder counts: the orthogonal-wheel odometer of Lu et al. 2021 and its gyro baseline.

Node types (digest ``shared/papers/odometry.md`` part A, with the errata of part D):

- ``odometry.wheels``: the four-orthogonal-wheel odometer (any N >= 3 passive wheels). Every wheel is
  modelled generically (digest A2.2): wheel n at ``p_n`` in the chassis frame rolls along ``u_n`` and its
  encoder, of sign ``s_n``, reads ``dl_n = s_n u_n . (v_b + dpsi z x p_n)``; the N x 3 system is solved
  by least squares, ``[dx_b, dy_b, dpsi] = J+ dl``, and integrated as an exact arc (a constant body twist
  over the step). For the paper's layout (wheel 1 front, 2-4 clockwise, all encoders positive in the same
  rotational sense: convention A) J+ is ``dx_b = (dl2 - dl4)/2``, ``dy_b = (dl1 - dl3)/2``,
  ``dpsi = (dl1 + dl2 + dl3 + dl4)/(4L)``; with ``signs: [1, 1, -1, -1]`` (convention B) the heading is
  the paper's Eq. (12). The world increment is a proper rotation, ``dX = dx_b cos psi - dy_b sin psi``,
  ``dY = dx_b sin psi + dy_b cos psi`` (Eq. (14) as printed has the wrong sign: erratum D1).
- ``odometry.gyro_baseline``: the system the paper compares against (§A2.1): heading from the integrated
  gyro, translation from two orthogonal wheels (``wheels: [1, 2]`` of the same layout), no filter.
- ``odometry.error``: the distance and heading between an estimate and a reference (ground truth), for
  checks and plots.

Counts wrap modulo ``counts_per_rev`` and are unwrapped by the shortest difference (a wheel must turn less
than half a revolution between two samples: 8 m/s at 25.4 mm and 200 Hz). A step integrates the counts
that became visible since the last one, so every wheel's samples should be simultaneous: the SYNC clock of
``can.wheel_encoders``. The pose starts at 0 (the paper's relative frame: the start pose is the origin);
the heading is not wrapped (720 degrees of turning read 12.566 rad). Outputs: ``pose`` (``hil.Pose2D``),
``twist`` (``hil.Twist2D``, body frame, over the time between two sets of counts) and the Scalars ``x y psi
vx vy omega`` (to wire into a filter: ``ekf`` with ``planar_odometry``, ``drive: omni``, fuses a gyro).
"""

from __future__ import annotations

import math

import msgspec
import numpy as np

from hil.bus.schemas import Pose2D, Twist2D
from hil.node import Node, NodeError, Params
from hil.time import Duration
from hil.time.duration import to_ns

TWO_PI = 2.0 * math.pi


def per_wheel(value: float | list[float], n: int, what: str) -> np.ndarray:
    """One number for every wheel, or one per wheel."""
    if isinstance(value, (int, float)):
        return np.full(n, float(value))
    if len(value) != n:
        raise ValueError(f"{what}: expected one number or {n} (one per wheel), got {len(value)}")
    return np.asarray(value, dtype=float)


def wheel_jacobian(positions: np.ndarray, directions: np.ndarray, signs: np.ndarray) -> np.ndarray:
    """Rows ``s_n [u_x, u_y, (z x p_n) . u_n]``: wheel n's rolling increment per body increment (dx, dy, dpsi)."""
    p, u = np.asarray(positions, float), np.asarray(directions, float)
    arm = -p[:, 1] * u[:, 0] + p[:, 0] * u[:, 1]
    return np.asarray(signs, float)[:, None] * np.column_stack([u[:, 0], u[:, 1], arm])


def orthogonal_layout(L: np.ndarray, beta_deg: np.ndarray, offset: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Wheel positions and rolling directions: wheel n at ``offset + L_n (cos b_n, sin b_n)``, rolling along the
    CCW tangent ``(-sin b_n, cos b_n)`` (the odometer_deck plant's geometry)."""
    b = np.radians(beta_deg)
    pos = np.column_stack([offset[0] + L * np.cos(b), offset[1] + L * np.sin(b)])
    return pos, np.column_stack([-np.sin(b), np.cos(b)])


def arc(psi: float, dx: float, dy: float, dpsi: float) -> tuple[float, float]:
    """World displacement of a constant body twist that moves (dx, dy) in the body and turns dpsi, from psi."""
    if abs(dpsi) < 1e-4:
        s, c = 1.0 - dpsi * dpsi / 6.0, dpsi / 2.0 - dpsi ** 3 / 24.0  # sin(a)/a, (1 - cos a)/a
    else:
        s, c = math.sin(dpsi) / dpsi, (1.0 - math.cos(dpsi)) / dpsi
    bx, by = s * dx - c * dy, c * dx + s * dy
    cp, sp = math.cos(psi), math.sin(psi)
    return cp * bx - sp * by, sp * bx + cp * by


class WheelOdometer(Node):
    """Pose and twist from N wheel encoder counts (see the module docstring)."""

    class Params(Params):
        counts_per_rev: int = 16384
        #: Wheel radius [m] (paper: 25.4 mm), one or per wheel.
        radius: float | list[float] = 0.0254
        #: Distance of each wheel from the wheel-system centre [m] (the paper's L; it gives no value).
        L: float | list[float] = 0.15
        #: Angular position of each wheel in the chassis frame [deg]: wheel 1 front, 2-4 clockwise.
        beta_deg: list[float] = msgspec.field(default_factory=lambda: [0.0, -90.0, 180.0, 90.0])
        #: Encoder sign per wheel: +1 positive when rolling CCW-tangentially (convention A).
        signs: list[float] = msgspec.field(default_factory=lambda: [1.0, 1.0, 1.0, 1.0])
        #: Position of the wheel-system centre in the chassis frame [m]: the pose is the chassis centre's.
        offset: list[float] = msgspec.field(default_factory=lambda: [0.0, 0.0])

    period = "1ms"

    def setup(self) -> None:
        p = self.params
        n = len(p.beta_deg)
        if p.counts_per_rev < 2:
            raise ValueError(f"{self.name}: counts_per_rev must be at least 2")
        if len(p.signs) != n or any(s not in (1.0, -1.0) for s in p.signs):
            raise ValueError(f"{self.name}: signs: expected {n} values of +1 or -1 (one per wheel of beta_deg)")
        if len(p.offset) != 2:
            raise ValueError(f"{self.name}: offset: expected [x, y]")
        radius = per_wheel(p.radius, n, f"{self.name}: radius")
        if np.any(radius <= 0):
            raise ValueError(f"{self.name}: radius must be positive")
        pos, u = orthogonal_layout(per_wheel(p.L, n, f"{self.name}: L"), np.asarray(p.beta_deg, float),
                                   (p.offset[0], p.offset[1]))
        self.J = wheel_jacobian(pos, u, np.asarray(p.signs, float))
        self.metres_per_count = radius * TWO_PI / p.counts_per_rev
        self.wheels = self._wheels_used(n)
        self._solver()
        self.counts = [self.input(f"count_{i + 1}", unit="counts") for i in self.wheels]
        self.pose_out = self.output("pose", Pose2D)
        self.twist_out = self.output("twist", Twist2D)
        self.scalar_out = {k: self.output(k, unit=u) for k, u in
                           (("x", "m"), ("y", "m"), ("psi", "rad"), ("vx", "m/s"), ("vy", "m/s"), ("omega", "rad/s"))}

    def _wheels_used(self, n: int) -> list[int]:
        return list(range(n))

    def _solver(self) -> None:
        if np.linalg.matrix_rank(self.J) < 3:
            raise NodeError(f"{self.name}: the wheel layout cannot observe x, y and heading "
                            f"(rank {np.linalg.matrix_rank(self.J)} of 3); it needs 3 independent wheels")
        self.J_pinv = np.linalg.pinv(self.J)

    def start(self, t_ns: int) -> None:
        n = len(self.wheels)
        self._raw: list[int | None] = [None] * n  # last raw count per wheel
        self._total = [0] * n  # unwrapped counts (ints: exact over any number of turns)
        self._used = [0] * n  # counts already integrated
        self._t_meas: int | None = None  # publication time of the counts integrated last
        self.x = self.y = self.psi = 0.0

    def _read_counts(self) -> tuple[bool, int | None]:
        """Unwrap every count sample that became visible; (any new, the newest sample's time)."""
        cpr = self.params.counts_per_rev
        half = cpr // 2
        new, t_new = False, None
        for k, port in enumerate(self.counts):
            for header, msg in port.samples:
                raw = int(round(msg.value)) % cpr
                if self._raw[k] is not None:
                    self._total[k] += (raw - self._raw[k] + half) % cpr - half
                else:
                    self._used[k] = self._total[k] = raw
                self._raw[k] = raw
                new, t_new = True, header.t_ns if t_new is None else max(t_new, header.t_ns)
        return new, t_new

    def _body_increment(self, dl: np.ndarray, t_ns: int) -> tuple[float, float, float]:
        dx, dy, dpsi = self.J_pinv @ dl
        return float(dx), float(dy), float(dpsi)

    def step(self, t_ns: int) -> None:
        new, t_meas = self._read_counts()
        if not new or any(r is None for r in self._raw):
            return  # no new counts (or not every wheel heard from yet: its zero is unknown)
        dl = np.array([(a - b) for a, b in zip(self._total, self._used)], dtype=float)
        dl *= self.metres_per_count[self.wheels]
        self._used = list(self._total)
        dx, dy, dpsi = self._body_increment(dl, t_ns)
        ex, ey = arc(self.psi, dx, dy, dpsi)
        self.x += ex
        self.y += ey
        self.psi += dpsi
        dt = (t_meas - self._t_meas) / 1e9 if self._t_meas is not None and t_meas > self._t_meas else None
        self._t_meas = t_meas
        vx, vy, w = (dx / dt, dy / dt, dpsi / dt) if dt else (0.0, 0.0, 0.0)
        self.pose_out.publish(Pose2D(x=self.x, y=self.y, psi=self.psi))
        self.twist_out.publish(Twist2D(vx=vx, vy=vy, omega=w))
        for k, v in (("x", self.x), ("y", self.y), ("psi", self.psi), ("vx", vx), ("vy", vy), ("omega", w)):
            self.scalar_out[k].publish(value=v)


class GyroBaseline(WheelOdometer):
    """Heading from the integrated gyro, translation from two wheels (the paper's baseline, §A2.1)."""

    class Params(WheelOdometer.Params):
        #: The wheels (1-based, of the layout) whose encoders the baseline reads: one orthogonal pair.
        wheels: list[int] = msgspec.field(default_factory=lambda: [1, 2])

    def _wheels_used(self, n: int) -> list[int]:
        used = self.params.wheels
        if len(used) < 2 or len(set(used)) != len(used) or any(not 1 <= w <= n for w in used):
            raise ValueError(f"{self.name}: wheels: expected 2 or more distinct wheels of 1..{n}, got {used}")
        return [w - 1 for w in used]

    def _solver(self) -> None:
        rows = self.J[self.wheels]
        if np.linalg.matrix_rank(rows[:, :2]) < 2:
            raise NodeError(f"{self.name}: wheels {self.params.wheels} roll in parallel: they cannot give x and y")
        self.A_pinv = np.linalg.pinv(rows[:, :2])
        self.arm = rows[:, 2]

    def setup(self) -> None:
        super().setup()
        self.gyro = self.input("gyro", unit="rad/s")

    def start(self, t_ns: int) -> None:
        super().start(t_ns)
        self._gyro_psi = 0.0  # integrated gyro heading
        self._gyro_last: tuple[int, float] | None = None
        self._psi_used = 0.0

    def _body_increment(self, dl: np.ndarray, t_ns: int) -> tuple[float, float, float]:
        dpsi = self._gyro_psi - self._psi_used
        self._psi_used = self._gyro_psi
        dx, dy = self.A_pinv @ (dl - self.arm * dpsi)  # the wheels' rotation part comes from the gyro
        return float(dx), float(dy), dpsi

    def step(self, t_ns: int) -> None:
        for header, msg in self.gyro.samples:  # each rate holds over the step it was measured in
            if self._gyro_last is not None:
                t0, w0 = self._gyro_last
                self._gyro_psi += w0 * (header.t_ns - t0) / 1e9
            self._gyro_last = (header.t_ns, msg.value)
        super().step(t_ns)


class PoseError(Node):
    """How far an estimate (``x y psi``) is from a reference (``x_ref y_ref psi_ref``).

    Out: ``distance`` [m], ``heading`` [rad, wrapped to (-pi, pi]], ``dx``, ``dy`` [m], at every step an
    estimate arrives, against the reference published ``delay`` before it (the reference's newest sample at
    or before then: set ``delay`` to what the estimate's pipeline lags the reference by); and, over the run
    so far, ``rms`` and ``max`` of the distance (the paper's RMSE and maximum error)."""

    class Params(Params):
        delay: Duration = 0

    period = "1ms"

    def setup(self) -> None:
        self.est = [self.input(k, unit=u) for k, u in (("x", "m"), ("y", "m"), ("psi", "rad"))]
        self.ref = [self.input(f"{k}_ref", unit=u) for k, u in (("x", "m"), ("y", "m"), ("psi", "rad"))]
        self.out = {k: self.output(k, unit=u) for k, u in
                    (("distance", "m"), ("heading", "rad"), ("dx", "m"), ("dy", "m"), ("rms", "m"), ("max", "m"))}
        self._delay = to_ns(self.params.delay)

    def start(self, t_ns: int) -> None:
        self._history: list[tuple[int, float, float, float]] = []  # reference samples (t, x, y, psi)
        self._n, self._sum_sq, self._max = 0, 0.0, 0.0

    def step(self, t_ns: int) -> None:
        xs, ys, ps = (port.samples for port in self.ref)
        for (h, mx), (_, my), (_, mp) in zip(xs, ys, ps):  # a reference publishes x, y, psi together
            self._history.append((h.t_ns, mx.value, my.value, mp.value))
        if not self.est[0].fresh or any(p.msg is None for p in self.est):
            return
        when = self.est[0].t_ns - self._delay
        ref = None
        while self._history and self._history[0][0] <= when:
            ref = self._history.pop(0)
        if ref is None:
            return
        self._history.insert(0, ref)  # still the newest at or before ``when`` until a newer one is due
        dx = self.est[0].value - ref[1]
        dy = self.est[1].value - ref[2]
        d = math.hypot(dx, dy)
        self._n += 1
        self._sum_sq += d * d
        self._max = max(self._max, d)
        self.out["distance"].publish(value=d)
        self.out["heading"].publish(value=math.remainder(self.est[2].value - ref[3], TWO_PI))
        self.out["dx"].publish(value=dx)
        self.out["dy"].publish(value=dy)
        self.out["rms"].publish(value=math.sqrt(self._sum_sq / self._n))
        self.out["max"].publish(value=self._max)
