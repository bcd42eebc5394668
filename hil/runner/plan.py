"""A run's plan: the scenario resolved for one seed, clock and layout — nodes, devices, links, events.

Both executors (one process, or one process per node) and the node worker build from the same plan, so
they agree on every period, latency, fault and parameter change.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any

from hil.faults import FaultOp
from hil.scenario.loader import TIMELINE, Loaded, _split_port
from hil.scenario.schema import Device
from hil.time.duration import to_ns


@dataclass
class NodePlan:
    name: str
    type: str
    cls: type
    params: Any
    period_ns: int
    offset_ns: int
    devices: list[str]
    external: bool = False
    process: str = ""  # the procs layout's process this node lives in

    def __post_init__(self) -> None:
        self.process = self.process or self.name


@dataclass
class Plan:
    loaded: Loaded
    run_id: str
    seed: int
    clock: str
    layout: str
    end_ns: int
    nodes: list[NodePlan]
    devices: dict[str, dict[str, Any]]
    #: (source "node/port", consumer node, consumer input, latency ns, index in the scenario's wiring)
    links: list[tuple[str, str, str, int, int]]
    #: consumer "node/input" -> fault windows, in timeline order
    faults: dict[str, list[tuple[Any, int, int | None, int]]] = field(default_factory=dict)
    #: node -> [(t_ns, param, value)] sorted by time
    params: dict[str, list[tuple[int, str, Any]]] = field(default_factory=dict)
    timeline_period_ns: int = 0

    @property
    def scenario(self):
        return self.loaded.scenario

    def node(self, name: str) -> NodePlan:
        return next(n for n in self.nodes if n.name == name)

    def signal_refs(self) -> list[str]:
        """Every signal the checks and plots read ("node/port" or "node/port.field")."""
        refs = list(self.scenario.outputs.plots)
        for check in self.scenario.checks:
            refs += [r for r in (getattr(check, f, None) for f in ("signal", "ref", "source")) if isinstance(r, str)]
        return refs

    def checked(self, topic: str) -> bool:
        """Whether a check or plot reads ``topic`` (a port name may hold dots: "n/Msg.Sig")."""
        return any(r == topic or r.startswith(topic + ".") for r in self.signal_refs())

    def records(self, topic: str) -> bool:
        """Whether the recording keeps ``topic``: it matches ``outputs.record`` or a check or plot reads it."""
        import fnmatch

        return any(fnmatch.fnmatchcase(topic, p) for p in self.scenario.outputs.record) or self.checked(topic)

    def fault_ops(self, consumer: str) -> list[FaultOp]:
        return [FaultOp(spec, on, off, self.seed, i) for spec, on, off, i in self.faults.get(consumer, [])]


def resolve_device(name: str, dev: Device, run_id: str, layout: str) -> dict[str, Any]:
    """A device as drivers see it. Emulated CAN is python-can ``virtual`` in one process, ``udp_multicast`` across."""
    kind = dev.kind
    out: dict[str, Any] = {"kind": kind, "emulated": dev.emulated, "options": dict(dev.options)}
    if kind == "can":
        if dev.emulated:
            if layout == "inproc":
                out.update(interface="virtual", channel=f"hil-{run_id}-{name}", bitrate=dev.bitrate, fd=dev.fd)
            else:
                # A multicast group and port per run and device, so concurrent runs never hear each other.
                h = hashlib.sha256(f"{run_id}/{name}".encode()).digest()
                out.update(interface="udp_multicast", channel=f"239.{h[0]}.{h[1]}.{h[2] or 1}", bitrate=dev.bitrate, fd=dev.fd)
                out["options"].setdefault("port", 20000 + int.from_bytes(h[3:5], "big") % 20000)
        else:
            out.update(interface=dev.can, channel=dev.channel, bitrate=dev.bitrate, fd=dev.fd)
    elif kind == "mavlink":
        out.update(connection=dev.mavlink)
    elif kind == "fmu":
        out.update(path=dev.fmu)
    return out


def _node_devices(params: Any, devices: dict[str, Any], emulates: str | None) -> list[str]:
    """Devices a node uses: the one it emulates plus any parameter whose value names a device."""
    used = [emulates] if emulates else []
    for value in getattr(params, "__struct_fields__", ()):
        v = getattr(params, value)
        if isinstance(v, str) and v in devices and v not in used:
            used.append(v)
    return used


def make_plan(loaded: Loaded, *, run_id: str, seed: int | None = None, clock: str | None = None,
              layout: str | None = None) -> Plan:
    scn = loaded.scenario
    clock = clock or scn.clock
    layout = layout or scn.layout
    if layout == "inproc":
        for i, spec in enumerate(scn.rig.nodes):
            if spec.external:
                raise loaded.error("an external node needs the procs layout (--layout procs)", ["rig", "nodes", i, "external"])
    devices = {n: resolve_device(n, d, run_id, layout) for n, d in scn.rig.devices.items()}
    nodes = []
    for spec in loaded.active_nodes:
        cls = loaded.node_classes[spec.name]
        params = loaded.node_params[spec.name]
        period = spec.period if spec.period is not None else cls.period
        nodes.append(NodePlan(spec.name, spec.type, cls, params, to_ns(period), to_ns(spec.offset),
                              _node_devices(params, devices, spec.emulates), spec.external, spec.process or ""))
    active = {n.name for n in nodes} | {TIMELINE}
    links = []
    for index, link in enumerate(loaded.links):
        src_node, _ = _split_port(link.source)
        dst_node, dst_port = _split_port(link.to)
        if src_node in active and dst_node in active:  # wires to a swapped-out emulator vanish with it
            links.append((link.source, dst_node, dst_port, to_ns(link.latency), index))
    plan = Plan(loaded, run_id, scn.seed if seed is None else seed, clock, layout, to_ns(scn.duration), nodes, devices, links)
    for i, ev in enumerate(scn.timeline):
        t = to_ns(ev.at)
        if ev.fault is not None:
            until = to_ns(ev.until) if ev.until is not None else None
            plan.faults.setdefault(ev.fault.on, []).append((ev.fault, t, until, i))
        for key, value in (ev.param or {}).items():
            node, _, pname = key.partition(".")
            plan.params.setdefault(node, []).append((t, pname, value))
    for events in plan.params.values():
        events.sort(key=lambda e: e[0])
    fastest = min((n.period_ns for n in nodes), default=1_000_000)
    plan.timeline_period_ns = to_ns(scn.timeline_period) if scn.timeline_period is not None else fastest
    return plan



def check_wiring(plan: Plan, manifests: dict[str, dict[str, Any]]) -> None:
    """Every wire names a declared output and input of the same schema. Ports exist only after setup, so
    this runs on the nodes' manifests (``Node.manifest()``), in whichever process they were set up."""
    for src, dst_node, dst_port, _, index in plan.links:
        s_node, _, s_port = src.partition("/")
        outputs, inputs = manifests[s_node]["outputs"], manifests[dst_node]["inputs"]
        problem = None
        if s_port not in outputs:
            problem = f"{s_node} has no output {s_port!r} (outputs: {', '.join(outputs) or 'none'})"
        elif dst_port not in inputs:
            problem = f"{dst_node} has no input {dst_port!r} (inputs: {', '.join(inputs) or 'none'})"
        elif outputs[s_port]["schema"] != inputs[dst_port]["schema"]:
            problem = (f"{src} carries {outputs[s_port]['schema']} but {dst_node}/{dst_port} takes "
                       f"{inputs[dst_port]['schema']}")
        if problem:
            raise plan.loaded.error(problem, ["wiring", index])
