"""Four tiny node types for ``bench/bench_ring.py``: the ring plant -> sensor -> controller -> actuator -> plant.

Used from the benchmark's scenario as ``type: "ring_nodes:Plant"`` etc. (the scenario's folder, ``bench/``,
is first on the module search path when its types are resolved). The arithmetic of each node is a plain
function below, which the benchmark's HELICS federates call too, so both compute the same floats.

Every node publishes one ``Scalar`` per step, also before its input has seen anything (it then reads 0.0,
as a HELICS input reads its default): the ring has no start-up transient that depends on the framework.
"""

from __future__ import annotations

from hil.node import Node, Params


# -- the arithmetic, shared with the HELICS federates ----------------------------------------------------
def lag_coefficient(period_s: float, tau_s: float) -> float:
    return period_s / tau_s


def lag(x: float, u: float, a: float) -> float:
    """First-order lag, forward Euler: x += a (u - x) with a = period / tau."""
    return x + a * (u - x)


def gain(x: float, k: float) -> float:
    return k * x


def pi(integral: float, r: float, y: float, kp: float, ki_dt: float) -> tuple[float, float]:
    """PI on a constant setpoint r: returns (u, new integral)."""
    e = r - y
    integral = integral + ki_dt * e
    return kp * e + integral, integral


def saturate(u: float, lo: float, hi: float) -> float:
    return min(max(u, lo), hi)


# -- the nodes ------------------------------------------------------------------------------------------
class Plant(Node):
    """First-order lag integrating its input ``u``; publishes its state as ``y``.

    ``final_file``: at stop, the node writes ``repr(final state)`` and ``repr(sum of the states over all
    steps)`` there (one per line), so the benchmark can compare trajectories in every process layout."""

    class Params(Params):
        tau: float = 0.05  # s
        final_file: str = ""

    period = "1ms"

    def setup(self):
        self.u = self.input("u")
        self.y = self.output("y")

    def start(self, t_ns):
        self.x = 0.0
        self.total = 0.0
        self.a = lag_coefficient(self.ctx.period_ns / 1e9, self.params.tau)

    def step(self, t_ns):
        u = self.u.msg.value if self.u.msg is not None else 0.0
        self.x = x = lag(self.x, u, self.a)
        self.total += x
        self.y.publish(value=x)

    def stop(self):
        if self.params.final_file:
            with open(self.params.final_file, "w") as f:
                f.write(f"{self.x!r}\n{self.total!r}\n")


class Sensor(Node):
    """Noise-free gain: ``y = k x``."""

    class Params(Params):
        k: float = 1.0

    period = "1ms"

    def setup(self):
        self.x = self.input("x")
        self.y = self.output("y")

    def step(self, t_ns):
        x = self.x.msg.value if self.x.msg is not None else 0.0
        self.y.publish(value=gain(x, self.params.k))


class Controller(Node):
    """PI on a constant setpoint: ``u = kp e + integral``, ``integral += ki period e``, ``e = setpoint - y``."""

    class Params(Params):
        setpoint: float = 1.0
        kp: float = 3.0
        ki: float = 20.0

    period = "1ms"

    def setup(self):
        self.y = self.input("y")
        self.u = self.output("u")

    def start(self, t_ns):
        self.integral = 0.0
        self.ki_dt = self.params.ki * (self.ctx.period_ns / 1e9)

    def step(self, t_ns):
        y = self.y.msg.value if self.y.msg is not None else 0.0
        p = self.params
        u, self.integral = pi(self.integral, p.setpoint, y, p.kp, self.ki_dt)
        self.u.publish(value=u)


class Actuator(Node):
    """Saturation: ``y = min(max(u, -limit), limit)``."""

    class Params(Params):
        limit: float = 1.2

    period = "1ms"

    def setup(self):
        self.u = self.input("u")
        self.y = self.output("y")

    def step(self, t_ns):
        u = self.u.msg.value if self.u.msg is not None else 0.0
        lim = self.params.limit
        self.y.publish(value=saturate(u, -lim, lim))
