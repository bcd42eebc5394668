"""``lqr``: LQR hover control of the X3D (rate command), designed with python-control.

The design model is the linearised hover model of ``fmus/x3d/README.md`` (the paper's Eq. 12 in the
FMU's ENU/FLU convention): state x = [x, y, z, roll, pitch, yaw, vx, vy, vz], input u = [p, q, r, δT]
(body FLU rates, thrust minus m·g). K = ``control.lqr(A, B, Q, R)`` (the paper's Eq. 25); u = −K·(x − x_ref),
with position and velocity errors yaw-aligned. Ports and frames: :mod:`hil.systems.x3d.quad`.

The paper chose Q and R by Bryson's rule and does not print them (its Eq. 24 is missing); Q = I₉, R = I₄
(the defaults) reproduce its LQR rows on the rebuilt model (digest §4.2).
"""

from __future__ import annotations

import msgspec
import numpy as np

from hil.node import NodeError

from .quad import QuadController, QuadParams, QuadState


class LQRParams(QuadParams):
    k_omega: float = 1.0
    #: Linear drag (kg/s) of the design model, per world axis.
    drag: list[float] = msgspec.field(default_factory=lambda: [0.0, 0.0, 0.0])
    #: Diagonal of Q (9 state weights, order x y z roll pitch yaw vx vy vz) and of R (4: p q r δT).
    q: list[float] = msgspec.field(default_factory=lambda: [1.0] * 9)
    r: list[float] = msgspec.field(default_factory=lambda: [1.0] * 4)


def design(p: LQRParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(K, A, B) of the hover model."""
    import control

    if len(p.q) != 9 or len(p.r) != 4:
        raise NodeError(f"lqr: q needs 9 weights and r needs 4 (got {len(p.q)} and {len(p.r)})")
    if len(p.drag) != 3:
        raise NodeError(f"lqr: drag needs 3 values (x, y, z), got {len(p.drag)}")
    A = np.zeros((9, 9))
    A[0, 6] = A[1, 7] = A[2, 8] = 1.0
    A[6, 4] = p.g
    A[7, 3] = -p.g
    for i in range(3):
        A[6 + i, 6 + i] = -p.drag[i] / p.mass
    B = np.zeros((9, 4))
    B[3, 0] = B[4, 1] = B[5, 2] = p.k_omega
    B[8, 3] = 1.0 / p.mass
    K, _, _ = control.lqr(A, B, np.diag(p.q), np.diag(p.r))
    return np.asarray(K), A, B


class LQR(QuadController):
    """LQR hover control of the X3D (body-rate commands), designed with python-control."""

    Params = LQRParams

    def setup(self) -> None:
        super().setup()
        self.K, self.A, self.B = design(self.params)
        self._negK = -self.K

    def control(self, t_ns: int, s: QuadState) -> tuple[float, float, float, float]:
        err = (s.x - s.x_ref, s.y - s.y_ref, s.z - s.z_ref, s.roll, s.pitch, s.yaw_err, s.vx, s.vy, s.vz)
        return tuple((self._negK @ np.array(err)).tolist())  # type: ignore[return-value]
