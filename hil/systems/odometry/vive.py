"""Node type ``odometry.vive``: ground truth as Lu et al. 2021 measured it, with HTC VIVE trackers.

A chassis tracker (at the chassis centre) and, on a floating platform, a second tracker on the platform
(§3.4) report their world poses with sub-millimetre noise (``noise_std`` per axis, ``yaw_noise_std``;
seeded); as in the paper only x, y and yaw are used. The chassis pose is then re-expressed in the platform
frame, the digest's corrected form of the paper's transform (erratum D4)::

    p' = R(theta_T)^T (p - p_T)        psi' = psi - theta_T

(p, psi the chassis tracker, p_T, theta_T the platform tracker), and taken relative to its first sample,
rotated into the start heading: the frame the odometer starts in (its pose starts at 0). On fixed ground
(``platform: false``) the chassis tracker alone, relative to its start, is the truth.

The trackers see horizontal projections: on a tilted platform a distance rolled on the deck looks
cos(tilt) times as long (digest A6 item 7), which the odometer does not see; that is part of the error
the paper measured against VIVE. Inputs: ``x_w y_w psi_w`` (the chassis in the world), with ``platform``
``deck_x deck_y deck_psi`` (the platform tracker; the odometer_deck FMU's outputs of the same names).
Outputs: ``x y psi`` (Scalars) and ``pose`` (``hil.Pose2D``): the ground truth; ``chassis`` and
``platform_pose`` (``hil.Pose2D``): what each tracker reported, in the world.
"""

from __future__ import annotations

import math

from hil.bus.schemas import Pose2D
from hil.node import Node, Params


class ViveTrackers(Node):
    """VIVE trackers on the chassis (and the platform): ground truth in the odometer's frame."""

    class Params(Params):
        #: Standard deviation of each tracker's position, per axis [m] (VIVE: sub-millimetre).
        noise_std: float = 0.0005
        #: Standard deviation of each tracker's yaw [rad].
        yaw_noise_std: float = 0.0005
        #: A second tracker on a floating platform: the truth is the chassis in the platform's frame.
        platform: bool = False

    period = "4ms"  # SteamVR's 250 Hz

    def setup(self) -> None:
        p = self.params
        if p.noise_std < 0 or p.yaw_noise_std < 0:
            raise ValueError(f"{self.name}: noise_std and yaw_noise_std must be >= 0")
        self.chassis_in = [self.input(k, unit=u) for k, u in (("x_w", "m"), ("y_w", "m"), ("psi_w", "rad"))]
        self.platform_in = ([self.input(k, unit=u) for k, u in (("deck_x", "m"), ("deck_y", "m"), ("deck_psi", "rad"))]
                            if p.platform else [])
        self.out = {k: self.output(k, unit=u) for k, u in (("x", "m"), ("y", "m"), ("psi", "rad"))}
        self.pose_out = self.output("pose", Pose2D)
        self.chassis_out = self.output("chassis", Pose2D)
        self.platform_out = self.output("platform_pose", Pose2D) if p.platform else None

    def start(self, t_ns: int) -> None:
        self._rng = self.ctx.rng
        self._origin: tuple[float, float, float] | None = None

    def _tracker(self, ports) -> tuple[float, float, float]:
        p = self.params
        x, y, yaw = (port.msg.value for port in ports)
        if p.noise_std > 0:
            x, y = x + self._rng.normal(0.0, p.noise_std), y + self._rng.normal(0.0, p.noise_std)
        if p.yaw_noise_std > 0:
            yaw += self._rng.normal(0.0, p.yaw_noise_std)
        return x, y, yaw

    def step(self, t_ns: int) -> None:
        ports = self.chassis_in + self.platform_in
        if any(port.msg is None for port in ports):
            return
        x, y, psi = self._tracker(self.chassis_in)
        self.chassis_out.publish(Pose2D(x=x, y=y, psi=psi))
        if self.params.platform:
            tx, ty, tyaw = self._tracker(self.platform_in)
            self.platform_out.publish(Pose2D(x=tx, y=ty, psi=tyaw))
            c, s = math.cos(tyaw), math.sin(tyaw)
            x, y, psi = c * (x - tx) + s * (y - ty), -s * (x - tx) + c * (y - ty), psi - tyaw
        if self._origin is None:
            self._origin = (x, y, psi)
        x0, y0, psi0 = self._origin
        c, s = math.cos(psi0), math.sin(psi0)
        rx, ry, rpsi = c * (x - x0) + s * (y - y0), -s * (x - x0) + c * (y - y0), psi - psi0
        self.out["x"].publish(value=rx)
        self.out["y"].publish(value=ry)
        self.out["psi"].publish(value=rpsi)
        self.pose_out.publish(Pose2D(x=rx, y=ry, psi=rpsi))
