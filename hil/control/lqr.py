"""``lqr``: LQR hover control of the X3D (profile 0, rate command), designed with python-control.

The design model is the linearised hover model of ``fmus/x3d/README.md``: state
x = [x, y, z, roll, pitch, yaw, vx, vy, vz] (world ENU, Euler Z-Y-X), input u = [p, q, r, δT] (body FLU
rates, thrust minus m·g). K = ``control.lqr(A, B, Q, R)``; u = -K·(x - x_ref), with the position and
velocity errors rotated into the yaw-aligned frame first (the model is linearised at yaw 0).

``frame: ned`` (default, for the MAVLink driver's outputs): the state inputs are NED positions and
velocities and NED/FRD Euler angles, the references NED, and the rate outputs FRD; inside, everything is
converted to ENU/FLU. ``frame: enu``: inputs and outputs as the FMU has them.

Outputs: ``p_cmd``, ``q_cmd``, ``r_cmd`` (rad/s), ``thrust`` (N) and ``thrust_norm`` (thrust / thrust_max,
for SET_ATTITUDE_TARGET).
"""

from __future__ import annotations

import math
from typing import Literal

import msgspec
import numpy as np

from hil.node import Node, NodeError, Params

_STATE = ("x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz")


class LQRParams(Params):
    frame: Literal["ned", "enu"] = "ned"
    mass: float = 0.54
    g: float = 9.807
    k_omega: float = 1.0
    thrust_max: float = 10.59
    #: Linear drag (kg/s) of the design model, per world axis.
    drag: list[float] = msgspec.field(default_factory=lambda: [0.0, 0.0, 0.0])
    #: Diagonal of Q (9 state weights, order x y z roll pitch yaw vx vy vz) and of R (4: p q r δT).
    q: list[float] = msgspec.field(default_factory=lambda: [1.0] * 9)
    r: list[float] = msgspec.field(default_factory=lambda: [1.0] * 4)
    #: Rate command limits (rad/s) and thrust limits (N).
    rate_max: float = 3.5
    yaw_rate_max: float = 1.75


def design(p: LQRParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(K, A, B) of the hover model."""
    import control

    if len(p.q) != 9 or len(p.r) != 4:
        raise NodeError(f"lqr: q needs 9 weights and r needs 4 (got {len(p.q)} and {len(p.r)})")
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


class LQR(Node):
    Params = LQRParams
    period = "10ms"

    def setup(self) -> None:
        self.K, self.A, self.B = design(self.params)
        self.meas = {n: self.input(n) for n in _STATE}
        self.ref = {n: self.input(f"{n}_ref") for n in ("x", "y", "z", "yaw")}
        self.o = {n: self.output(n, unit="rad/s") for n in ("p_cmd", "q_cmd", "r_cmd")}
        self.o_thrust = self.output("thrust", unit="N")
        self.o_norm = self.output("thrust_norm", unit="1")

    def _enu(self, v: dict[str, float], r: dict[str, float | None]):
        if self.params.frame == "enu":
            return v, r
        e = {"x": v["y"], "y": v["x"], "z": -v["z"], "vx": v["vy"], "vy": v["vx"], "vz": -v["vz"],
             "roll": v["roll"], "pitch": -v["pitch"], "yaw": math.pi / 2 - v["yaw"]}
        re = {"x": r["y"], "y": r["x"], "z": -r["z"] if r["z"] is not None else None,
              "yaw": (math.pi / 2 - r["yaw"]) if r["yaw"] is not None else None}
        return e, re

    def step(self, t_ns: int) -> None:
        if any(port.msg is None for port in self.meas.values()):
            return
        v = {n: self.meas[n].value for n in _STATE}
        r = {n: (self.ref[n].value if self.ref[n].msg is not None else None) for n in self.ref}
        s, ref = self._enu(v, r)
        for n in ("x", "y", "z"):
            if ref[n] is None:
                ref[n] = s[n]
        psi = s["yaw"]
        yaw_ref = ref["yaw"] if ref["yaw"] is not None else psi
        c, sn = math.cos(psi), math.sin(psi)
        ex, ey = s["x"] - ref["x"], s["y"] - ref["y"]
        err = np.array([
            c * ex + sn * ey, -sn * ex + c * ey, s["z"] - ref["z"],
            s["roll"], s["pitch"], math.remainder(psi - yaw_ref, 2 * math.pi),
            c * s["vx"] + sn * s["vy"], -sn * s["vx"] + c * s["vy"], s["vz"],
        ])
        u = -self.K @ err
        p = self.params
        rates = [max(-p.rate_max, min(p.rate_max, u[0])), max(-p.rate_max, min(p.rate_max, u[1])),
                 max(-p.yaw_rate_max, min(p.yaw_rate_max, u[2]))]
        thrust = max(0.0, min(p.thrust_max, p.mass * p.g + u[3]))
        if p.frame == "ned":
            rates = [rates[0], -rates[1], -rates[2]]
        for n, val in zip(("p_cmd", "q_cmd", "r_cmd"), rates):
            self.o[n].publish(value=float(val))
        self.o_thrust.publish(value=float(thrust))
        self.o_norm.publish(value=float(thrust / p.thrust_max))
