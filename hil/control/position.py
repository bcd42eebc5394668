"""``position``: a position controller for a multirotor. It works per axis in whatever frame it is wired
in (with the MAVLink driver: NED, so an altitude of 1 m is ``z_ref = -1``).

``output: velocity`` (default): a PI position loop with limits -> ``vx_sp``, ``vy_sp``, ``vz_sp``, for the
vehicle's own velocity loop (SET_POSITION_TARGET_LOCAL_NED with velocities). ``output: position``: the
references pass through as ``x_sp``, ``y_sp``, ``z_sp`` (the vehicle's position loop does the work).
"""

from __future__ import annotations

import math
from typing import Literal

from hil.node import Node, Params

_AX = ("x", "y", "z")


class PositionControllerParams(Params):
    output: Literal["velocity", "position"] = "velocity"
    kp_xy: float = 1.0
    kp_z: float = 1.2
    ki_xy: float = 0.0
    ki_z: float = 0.0
    #: Speed limits of the velocity setpoints (m/s).
    v_max_xy: float = 2.0
    v_max_z: float = 1.0
    #: Integrator limit (m/s of output).
    i_max: float = 0.5


class PositionController(Node):
    """A multirotor position controller, per axis: velocity set-points (PI) or positions passed through."""

    Params = PositionControllerParams
    period = "20ms"

    def setup(self) -> None:
        self.meas = {a: self.input(a, unit="m") for a in _AX}
        self.ref = {a: self.input(f"{a}_ref", unit="m") for a in _AX}
        if self.params.output == "velocity":
            self.out = {a: self.output(f"v{a}_sp", unit="m/s") for a in _AX}
        else:
            self.out = {a: self.output(f"{a}_sp", unit="m") for a in _AX}

    def start(self, t_ns: int) -> None:
        self.integral = dict.fromkeys(_AX, 0.0)
        self.last_t: int | None = None

    def step(self, t_ns: int) -> None:
        p = self.params
        dt = (t_ns - self.last_t) / 1e9 if self.last_t is not None else 0.0
        self.last_t = t_ns
        if p.output == "position":
            for a in _AX:
                if self.ref[a].msg is not None:
                    self.out[a].publish(value=self.ref[a].value)
            return
        if any(self.meas[a].msg is None or self.ref[a].msg is None for a in _AX):
            return
        v = {}
        for a in _AX:
            e = self.ref[a].value - self.meas[a].value
            kp, ki = (p.kp_z, p.ki_z) if a == "z" else (p.kp_xy, p.ki_xy)
            if ki:
                self.integral[a] = min(max(self.integral[a] + ki * e * dt, -p.i_max), p.i_max)
            v[a] = kp * e + self.integral[a]
        h = math.hypot(v["x"], v["y"])
        if h > p.v_max_xy:
            v["x"], v["y"] = v["x"] * p.v_max_xy / h, v["y"] * p.v_max_xy / h
        v["z"] = min(max(v["z"], -p.v_max_z), p.v_max_z)
        for a in _AX:
            self.out[a].publish(value=v[a])
