"""``holonomic.drive``: a remote-controlled holonomic chassis (Mecanum, omni): body-frame commands -> the
velocity of a plant that takes it in its own (world or deck) frame.

The operator commands ``v_forward``, ``v_left`` [m/s] and ``yaw_rate`` [rad/s] in the chassis frame; the
node rotates the translation by the chassis heading ``psi`` (the plant's, e.g. the odometer_deck FMU's
``psi_rel``), so a constant command drives an arc (``v / yaw_rate`` radius) as the chassis would (what
the chassis really does is the plant's; the odometer measures that), and publishes ``vx``, ``vy`` (plant frame) and ``wz``. A missing command reads 0.
"""

from __future__ import annotations

import math

from hil.node import Node, Params


class BodyDrive(Node):
    """Body-frame velocity command -> plant-frame velocity, by the plant's heading."""

    class Params(Params):
        pass

    period = "1ms"

    def setup(self) -> None:
        self.forward = self.input("v_forward", unit="m/s")
        self.left = self.input("v_left", unit="m/s")
        self.yaw_rate = self.input("yaw_rate", unit="rad/s")
        self.psi = self.input("psi", unit="rad")
        self.vx_out = self.output("vx", unit="m/s")
        self.vy_out = self.output("vy", unit="m/s")
        self.wz_out = self.output("wz", unit="rad/s")

    def step(self, t_ns: int) -> None:
        u, v, w = (p.msg.value if p.msg is not None else 0.0 for p in (self.forward, self.left, self.yaw_rate))
        psi = self.psi.msg.value if self.psi.msg is not None else 0.0  # one plant step old, as an operator sees it
        c, s = math.cos(psi), math.sin(psi)
        self.vx_out.publish(value=c * u - s * v)
        self.vy_out.publish(value=s * u + c * v)
        self.wz_out.publish(value=w)
