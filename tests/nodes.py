"""Small node types for tests, registered by import path ("tests.nodes:FirstOrder")."""

from __future__ import annotations

import threading

from hil.node import Node, Params


class FirstOrder(Node):
    """A first-order lag plant: tau dy/dt = k u - y (exact discretisation)."""

    class Params(Params):
        tau: float = 0.1
        k: float = 1.0

    def setup(self):
        self.u = self.input("u")
        self.y = self.output("y")

    def start(self, t_ns):
        self.state, self.last = 0.0, t_ns

    def step(self, t_ns):
        import math

        dt = (t_ns - self.last) / 1e9
        self.last = t_ns
        u = self.u.value if self.u.msg is not None else 0.0
        a = math.exp(-dt / self.params.tau)
        self.state = a * self.state + (1 - a) * self.params.k * u
        self.y.publish(value=self.state)


class Hang(Node):
    """Stops answering at a given step, as a wedged driver would (blocks on an event nobody sets)."""

    class Params(Params):
        at_step: int = 10

    def setup(self):
        self.out = self.output("out")
        self.n = 0

    def step(self, t_ns):
        self.n += 1
        if self.n == self.params.at_step:
            threading.Event().wait()
        self.out.publish(value=float(self.n))


class Burn(Node):
    """Computes for a while every step (``iterations`` of arithmetic, no clock): a node too slow for its
    period, as a real-time run must notice."""

    class Params(Params):
        iterations: int = 0

    def setup(self):
        self.out = self.output("out")

    def step(self, t_ns):
        x = 0
        for i in range(self.params.iterations):
            x = (x * 31 + i) % 1_000_003
        self.out.publish(value=float(x))


class Crash(Node):
    class Params(Params):
        at_step: int = 10

    def setup(self):
        self.n = 0

    def step(self, t_ns):
        self.n += 1
        if self.n == self.params.at_step:
            raise RuntimeError("sensor unplugged")


class Counter(Node):
    """Publishes its step count; records what it last saw on its input (to test visibility rules)."""

    class Params(Params):
        gain: float = 1.0

    def setup(self):
        self.inp = self.input("inp")
        self.out = self.output("out")
        self.seen = self.output("seen")
        self.n = 0

    def step(self, t_ns):
        self.n += 1
        self.out.publish(value=self.n * self.params.gain)
        self.seen.publish(value=self.inp.value if self.inp.msg is not None else -1.0)


class Busy(Node):
    """A slow consumer: ``work`` rounds of arithmetic a step (real work: nodes never sleep), then passes on
    what it saw on its input."""

    class Params(Params):
        work: int = 10_000

    def setup(self):
        self.inp = self.input("inp")
        self.out = self.output("out")
        self.acc = self.output("acc")

    def step(self, t_ns):
        acc = 0
        for i in range(self.params.work):
            acc = (acc + i * i) % 65_521
        self.out.publish(value=self.inp.value if self.inp.msg is not None else -1.0)
        self.acc.publish(value=float(acc))


class Chatty(Node):
    """Logs a line every tenth step (its `log` output appears only then)."""

    def step(self, t_ns):
        if (t_ns // 1_000_000) % 10 == 5:
            self.log(f"step at {t_ns} ns")


class FailOpen(Node):
    """Its hardware is missing: open() fails (after the nodes before it opened their devices)."""

    def open(self):
        from hil.node import NodeError

        raise NodeError(f"{self.name}: adapter not found")


LAMP_EVENTS: list[tuple[str, str]] = []


class LampNode(Node):
    """Uses a device of the test kind ``lamp`` (see tests/test_contracts.py)."""

    class Params(Params):
        device: str = "lamp0"

    def setup(self):
        self.lamp = self.device(self.params.device, "lamp")
        self.level = self.output("level")

    def start(self, t_ns):
        LAMP_EVENTS.append(("start", "open" if self.lamp.is_open else "closed"))

    def step(self, t_ns):
        self.level.publish(value=self.lamp.brightness)

    def stop(self):
        LAMP_EVENTS.append(("stop", "open" if self.lamp.is_open else "closed"))


class NanSource(Node):
    """Publishes 1.0, then NaN from its fifth step (a diverging signal)."""

    def setup(self):
        self.out = self.output("out")
        self.n = 0

    def step(self, t_ns):
        self.n += 1
        self.out.publish(value=float("nan") if self.n >= 5 else 1.0)


class Fault(Node):
    """Misbehaves in one phase (``phase``: init, setup, open, start, step, stop), as ``do`` says: raise,
    hang (blocks on an event nobody sets), spin (loops in Python), wedge (hangs and swallows every
    interruption), exit
    (sys.exit(5)), hard_exit (os._exit(7)), abort (os.abort()) or kill (SIGKILLs its own process);
    ``at_step``: which step."""

    class Params(Params):
        phase: str = "step"
        do: str = "raise"
        at_step: int = 10

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.n = 0
        self._maybe("init")

    def _maybe(self, phase: str) -> None:
        if phase != self.params.phase:
            return
        do = self.params.do
        if do == "raise":
            raise RuntimeError(f"injected failure in {phase}")
        if do == "hang":
            threading.Event().wait()
        if do == "spin":
            while True:
                pass
        if do == "wedge":
            while True:
                try:
                    threading.Event().wait()
                except BaseException:
                    pass
        if do == "exit":
            import sys

            sys.exit(5)
        if do == "abort":
            import os

            os.abort()
        if do == "hard_exit":
            import os

            os._exit(7)
        if do == "kill":
            import os
            import signal

            os.kill(os.getpid(), signal.SIGKILL)

    def setup(self):
        self.out = self.output("out")
        self._maybe("setup")

    def open(self):
        self._maybe("open")

    def start(self, t_ns):
        self._maybe("start")

    def step(self, t_ns):
        self.n += 1
        if self.n == self.params.at_step:
            self._maybe("step")
        self.out.publish(value=float(self.n))

    def stop(self):
        self._maybe("stop")


class Finite(Node):
    """Refuses a non-finite input, as a careful controller would (raises in its step)."""

    def setup(self):
        self.inp = self.input("inp")
        self.out = self.output("out")

    def step(self, t_ns):
        import math

        if self.inp.msg is not None:
            if not math.isfinite(self.inp.value):
                raise ValueError(f"non-finite input {self.inp.value!r}")
            self.out.publish(value=self.inp.value)


class Loud(Node):
    """Logs a line of ``chars`` characters every step: frames bigger than a socket's buffer or a datagram."""

    class Params(Params):
        chars: int = 100_000

    def step(self, t_ns):
        self.log(f"{t_ns:012d}" + "x" * self.params.chars)
