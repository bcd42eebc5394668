"""The timeline as a node: it publishes each scenario signal (steps, ramps, ruckig trajectories) as ``timeline/<signal>``.

Profiles are computed once from the scenario, so any process evaluates the same value at the same time.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass

from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory as RuckigTrajectory

from hil.node import Node
from hil.scenario.schema import Scenario
from hil.time.duration import to_ns


@dataclass
class _Segment:
    t0: int
    kind: str  # "hold", "ramp", "traj"
    p0: float
    p1: float = 0.0
    span: int = 0
    traj: RuckigTrajectory | None = None

    def at(self, t: int) -> tuple[float, float, float]:
        """Position, velocity, acceleration at time t (>= t0)."""
        if self.kind == "hold":
            return self.p0, 0.0, 0.0
        dt = (t - self.t0) / 1e9
        if self.kind == "ramp":
            if t >= self.t0 + self.span:
                return self.p1, 0.0, 0.0
            rate = (self.p1 - self.p0) / (self.span / 1e9)
            return self.p0 + rate * dt, rate, 0.0
        assert self.traj is not None
        if dt >= self.traj.duration:
            return self.p1, 0.0, 0.0
        p, v, a = self.traj.at_time(dt)
        return p[0], v[0], a[0]


class SignalProfile:
    def __init__(self, initial: float):
        self.segments = [_Segment(0, "hold", initial)]
        self._starts = [0]  # the segments' t0, for a binary search

    def at(self, t: int) -> tuple[float, float, float]:
        """The last segment that started at or before ``t`` (the first before any), at ``t``."""
        return self.segments[max(bisect_right(self._starts, t) - 1, 0)].at(t)

    def add(self, t0: int, kind: str, target: float, *, span: int = 0, limits=None) -> None:
        p, v, a = self.at(t0)
        if kind == "set":
            self.segments.append(_Segment(t0, "hold", target))
        elif kind == "ramp":
            self.segments.append(_Segment(t0, "ramp", p, target, span))
        else:
            inp = InputParameter(1)
            inp.current_position, inp.current_velocity, inp.current_acceleration = [p], [v], [a]
            inp.target_position, inp.target_velocity, inp.target_acceleration = [target], [0.0], [0.0]
            inp.max_velocity, inp.max_acceleration, inp.max_jerk = [limits.max_velocity], [limits.max_acceleration], [limits.max_jerk]
            traj = RuckigTrajectory(1)
            try:
                result = Ruckig(1).calculate(inp, traj)
            except RuckigError as exc:  # limits it cannot work with (max_velocity 1e-300); its message dumps its input
                why = str(exc).strip().splitlines()[0].replace("[ruckig] ", "").split(", dof")[0]
                raise ValueError(f"ruckig cannot plan a move from {p:g} to {target:g} with max_velocity "
                                 f"{limits.max_velocity:g}, max_acceleration {limits.max_acceleration:g}, max_jerk "
                                 f"{limits.max_jerk:g} ({why})") from None
            if result not in (Result.Working, Result.Finished):
                raise ValueError(f"ruckig cannot plan this trajectory ({result})")
            self.segments.append(_Segment(t0, "traj", p, target, traj=traj))
        self.segments.sort(key=lambda s: s.t0)
        self._starts = [s.t0 for s in self.segments]


class EventError(ValueError):
    """A timeline event whose profile cannot be made (``index``: its place in ``timeline``)."""

    def __init__(self, index: int, message: str):
        super().__init__(message)
        self.index = index


def build_profiles(scn: Scenario) -> dict[str, SignalProfile]:
    profiles = {name: SignalProfile(sig.initial) for name, sig in scn.signals.items()}
    events = sorted(enumerate(scn.timeline), key=lambda e: (to_ns(e[1].at), e[0]))
    for index, ev in events:
        t0 = to_ns(ev.at)
        try:
            for name, target in (ev.set or {}).items():
                profiles[name].add(t0, "set", target)
            for name, target in (ev.ramp or {}).items():
                profiles[name].add(t0, "ramp", target, span=to_ns(ev.over))
            for name, traj in (ev.trajectory or {}).items():
                profiles[name].add(t0, "traj", traj.to, limits=traj)
        except ValueError as exc:
            raise EventError(index, str(exc)) from None
    return profiles


class Timeline(Node):
    """Publishes every signal of the scenario at its period."""

    def __init__(self, scn: Scenario, **kw):
        super().__init__("timeline", **kw)
        self.profiles = build_profiles(scn)
        self.units = {name: sig.unit for name, sig in scn.signals.items()}

    def setup(self) -> None:
        self.ports = [(self.output(name, unit=self.units[name]), prof) for name, prof in self.profiles.items()]

    def step(self, t_ns: int) -> None:
        for port, prof in self.ports:
            port.publish_value(float(prof.at(t_ns)[0]))

    def stop(self) -> None:
        # Drop the ruckig objects now: nanobind reports (harmless) leaks for any still alive at exit.
        for prof in self.profiles.values():
            for seg in prof.segments:
                seg.traj = None
