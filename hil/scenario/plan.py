"""A run's plan: the scenario resolved for one run id, seed, clock and layout — the engine's System (nodes,
wires, faults, parameter changes), the devices as resolved for this layout, and what is recorded.

Every process of a run builds the same plan from the same scenario, so they agree on every period,
latency, fault and parameter change.
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass, replace
from typing import Any

from hil.checks.spec import signal_refs
from hil.devices import ResolvedDevice, RunInfo
from hil.engine.system import Member, Pacing, System, Wire
from hil.faults import FaultOp
from hil.node import NodeContext
from hil.scenario.loader import TIMELINE, Loaded, resolve_devices, split_port
from hil.time.duration import to_ns
from hil.time.realtime import Budget
from hil.time.rtsettings import RtSettings

#: The process (procs layout) that hosts the timeline and records: the runner's own.
RUNNER = "@runner"


@dataclass
class Plan:
    loaded: Loaded
    run_id: str
    seed: int
    clock: str
    layout: str
    system: System
    devices: dict[str, ResolvedDevice]
    #: Nodes that someone starts by hand (``hil node run``) on another machine: the run waits for them.
    external: set[str]

    @property
    def scenario(self):
        return self.loaded.scenario

    @property
    def end_ns(self) -> int:
        return self.system.end_ns

    def signal_refs(self) -> list[str]:
        """Every signal the checks and plots read ("node/port" or "node/port.field")."""
        return list(self.scenario.outputs.plots) + signal_refs(self.scenario.checks)

    def checked(self, topic: str) -> bool:
        """Whether a check or plot reads ``topic`` (a port name may hold dots: "n/Msg.Sig")."""
        return any(r == topic or r.startswith(topic + ".") for r in self.signal_refs())

    def records(self, topic: str) -> bool:
        """Whether the recording keeps ``topic``: it matches ``outputs.record`` or a check or plot reads it."""
        return any(fnmatch.fnmatchcase(topic, p) for p in self.scenario.outputs.record) or self.checked(topic)

    def schemas(self) -> dict[str, str]:
        """Topic -> schema name of every output of the run."""
        return {f"{node}/{port}": spec["schema"] for node, man in self.loaded.manifests.items()
                for port, spec in man["outputs"].items()}


def make_plan(loaded: Loaded, *, run_id: str, seed: int | None = None, clock: str | None = None,
              layout: str | None = None, out_dir: str | None = None, devices: dict[str, dict] | None = None) -> Plan:
    """The run of ``loaded``; ``devices``: device settings the runner resolved (a node process gets them from
    the plan file, so that ports the OS chose are the same in every process)."""
    scn = loaded.scenario
    clock = clock or scn.clock
    layout = layout or scn.layout
    seed = scn.seed if seed is None else seed
    if layout == "inproc":
        for i, spec in enumerate(scn.rig.nodes):
            if spec.external:
                raise loaded.error("an external node needs the procs layout (--layout procs)", ["rig", "nodes", i, "external"])
    devices = resolve_devices(loaded, RunInfo(run_id, layout), devices)
    params, faults = _timeline_events(scn)

    def context(name: str, period_ns: int) -> NodeContext:
        return NodeContext(name=name, run_id=run_id, seed=seed, clock=clock, layout=layout, period_ns=period_ns,
                           out_dir=out_dir, devices=devices, base_dir=loaded.base_dir,
                           stall_timeout_s=scn.stall_timeout)

    members = _members(loaded, context, params)
    system = System(run_id, to_ns(scn.duration), members, _wires(loaded, {m.name for m in members}, faults, seed),
                    _pacing(scn) if clock == "realtime" else None, scn.stall_timeout)
    external = {spec.name for spec in loaded.active_nodes if spec.external}
    return Plan(loaded, run_id, seed, clock, layout, system, devices, external)


def _timeline_events(scn) -> tuple[dict[str, list[tuple[int, str, Any]]], dict[str, list[tuple[Any, int, int | None, int]]]]:
    """The timeline's parameter changes (node -> [(t, parameter, value)], in time order) and faults (input
    -> [(fault, on, off, event index)])."""
    params: dict[str, list[tuple[int, str, Any]]] = {}
    faults: dict[str, list[tuple[Any, int, int | None, int]]] = {}
    for i, ev in enumerate(scn.timeline):
        t = to_ns(ev.at)
        if ev.fault is not None:
            faults.setdefault(ev.fault.on, []).append((ev.fault, t, to_ns(ev.until) if ev.until is not None else None, i))
        for key, value in (ev.param or {}).items():
            node, _, pname = key.partition(".")
            params.setdefault(node, []).append((t, pname, value))
    for events in params.values():
        events.sort(key=lambda e: e[0])
    return params, faults


def _members(loaded: Loaded, context, params: dict[str, list[tuple[int, str, Any]]]) -> list[Member]:
    """The running nodes, the timeline first (at the fastest node's period unless the scenario says)."""
    scn = loaded.scenario
    members = []
    for spec in loaded.active_nodes:
        cls, p = loaded.node_classes[spec.name], loaded.node_params[spec.name]
        period = to_ns(spec.period if spec.period is not None else cls.period)
        make = (lambda cls=cls, name=spec.name, p=p, period=period: cls(name, p, context(name, period)))
        members.append(Member(spec.name, make, period, to_ns(spec.offset), params.get(spec.name, []),
                              spec.process or "", loaded.manifests[spec.name]))
    fastest = min((m.period_ns for m in members), default=1_000_000)
    timeline_period = to_ns(scn.timeline_period) if scn.timeline_period is not None else fastest
    members.insert(0, Member(TIMELINE, lambda: loaded.make_timeline(context(TIMELINE, timeline_period)),
                             timeline_period, 0, [], RUNNER, loaded.manifests[TIMELINE]))
    return members


def _wires(loaded: Loaded, active: set[str], faults: dict[str, list], seed: int) -> list[Wire]:
    """The links between running nodes, each with its latency and the faults the timeline puts on it."""
    wires = []
    for link in loaded.links:
        src_node, _ = split_port(link.source)
        dst_node, dst_port = split_port(link.to)
        if src_node in active and dst_node in active:  # wires to a swapped-out emulator vanish with it
            fs = faults.get(link.to, [])
            wires.append(Wire(link.source, dst_node, dst_port, to_ns(link.latency),
                              lambda fs=fs: [FaultOp(spec, on, off, seed, i) for spec, on, off, i in fs]))
    return wires


def _pacing(scn) -> Pacing:
    """Real time: the scenario's pacing, budget and OS settings."""
    rt = scn.realtime
    return Pacing(rt.speed, rt.overrun, to_ns(rt.deadline) if rt.deadline is not None else None,
                  to_ns(rt.spin) if rt.spin is not None else None, budget=_budget(rt), os=_os_settings(rt),
                  step_budget_ns=to_ns(rt.step_budget) if rt.step_budget is not None else None)


def _budget(rt) -> Budget:
    """The scenario's real-time budget, in ns."""
    nodes = {name: (b.max_late_steps, to_ns(b.max_lateness) if b.max_lateness is not None else None)
             for name, b in rt.nodes.items()}
    return Budget(rt.max_late_steps, to_ns(rt.max_lateness) if rt.max_lateness is not None else None, nodes)


def _os_settings(rt) -> dict[str, RtSettings]:
    """Process group -> what it asks the OS for (``runner`` is the runner's process: every node inproc)."""
    policy = rt.policy or ("fifo" if rt.priority is not None else "other")
    priority = (rt.priority or DEFAULT_PRIORITY) if policy in ("fifo", "rr") else 0
    base = RtSettings(policy, priority, None, rt.mlock, rt.gc)
    cpus = rt.cpus if isinstance(rt.cpus, dict) else {"default": rt.cpus} if rt.cpus is not None else {}
    out = {"default": base}
    for group, cs in cpus.items():
        out[RUNNER if group == "runner" else group] = replace(base, cpus=tuple(cs))
    return out


#: The SCHED_FIFO/RR priority when a policy is named without one (chrt's and many rigs' middle choice).
DEFAULT_PRIORITY = 50
