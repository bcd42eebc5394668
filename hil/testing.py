"""A public test harness for nodes: feed inputs at given times, step, read what was published.

It runs the nodes on the framework's own engine and local transport, so a sample fed (or published) at
``t`` is visible strictly after ``t`` exactly as in a run, devices are declared, opened and closed by the
framework, and several nodes may share a device (emulated CAN, MAVLink) with out-of-bus traffic
synchronised as in virtual time. ::

    from hil.bus.schemas import Scalar
    from hil.control.pid import PID
    from hil.testing import Harness

    def test_p_controller():
        with Harness(PID("pid", PID.Params(kp=2.0))) as h:
            h.feed("setpoint", 1.0, at=0)
            h.feed("measurement", 0.25, at=0)
            h.run(until="3ms")                  # steps at 0, 1 and 2 ms
            assert h.published("u") == [(1_000_000, Scalar(value=1.5)), (2_000_000, Scalar(value=1.5))]
            # nothing at 0: what is fed at 0 is visible from the next step on

Several nodes: ``Harness([a, b], wires=["a/y -> b/u"], devices={"can0": {"can": "emulated"}})``; every device
the nodes state they use, emulated: ``devices=emulated_rig(a, b)``.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterable, Mapping
from typing import Any

import msgspec

from hil import devices as device_kinds
from hil import registry
from hil.bus import codec
from hil.bus.header import Header
from hil.bus.schemas import Log, Message, Scalar
from hil.devices import ResolvedDevice, RunInfo
from hil.engine.clock import FreeClock, VirtualClock
from hil.engine.host import NodeHost
from hil.engine.links import LinkModel
from hil.engine.local import LocalTransport
from hil.engine.loop import Engine
from hil.engine.system import Member, System, Wire
from hil.node import Node, Params
from hil.time.duration import Duration, to_ns

_runs = itertools.count()
FOREVER = 1 << 62


def _ns(t: Duration) -> int:
    """A time or duration given to the harness: an int is nanoseconds (as ``published`` and ``now_ns`` give
    them), a string has its unit (``"10ms"``), a float is seconds."""
    if isinstance(t, int) and not isinstance(t, bool):
        return t
    return to_ns(t)


def emulated_devices(rig: Mapping[str, Mapping[str, Any]], run_id: str | None = None) -> dict[str, ResolvedDevice]:
    """Rig entries (``{"can0": {"can": "emulated"}}``) resolved as one run in one process would see them."""
    # the pid too: emulated devices derive channels and UDP ports from the run id, and two test processes
    # (two pytest sessions, a benchmark) must not share them
    run = RunInfo(run_id or f"harness-{os.getpid()}-{next(_runs)}", "inproc")
    out = {}
    for name, entry in rig.items():
        kind_name = device_kinds.kind_of(dict(entry))
        kind = device_kinds.kind(kind_name)
        config = msgspec.convert(dict(entry), kind.Config)
        out[name] = ResolvedDevice(name, kind_name, kind.emulated(config), kind.resolve(name, config, run), kind)
    return out


def emulated_rig(*nodes: Node | tuple[type[Node], Any]) -> dict[str, dict[str, str]]:
    """Every device these nodes (or (node type, params) pairs) state they use (``Node.devices_for``), as
    emulated rig entries: ``Harness(node, devices=emulated_rig(node))``."""
    rig: dict[str, dict[str, str]] = {}
    for n in nodes:
        cls, params = (type(n), n.params) if isinstance(n, Node) else n
        for name, kind in cls.devices_for(params).items():
            rig[name] = {kind: "emulated"}
    return rig


class Harness:
    """Run ``nodes`` (one or several) on the engine; see the module docstring."""

    def __init__(self, nodes: Node | Iterable[Node], *, wires: Iterable[str] = (),
                 devices: Mapping[str, Mapping[str, Any]] | None = None,
                 periods: Mapping[str, Duration] | None = None, offsets: Mapping[str, Duration] | None = None,
                 run_id: str | None = None, sync: bool = True, keep: bool = True):
        """``sync=False``: devices are not synchronised between steps but read whatever has arrived, and
        nodes see ``ctx.clock == "realtime"`` — for a node talking to a peer outside the harness.
        ``keep=False``: published samples are not kept (``published`` stays empty), for benchmarks."""
        self.nodes = [nodes] if isinstance(nodes, Node) else list(nodes)
        self.by_name = {n.name: n for n in self.nodes}
        resolved = emulated_devices(devices, run_id) if devices else {}
        periods, offsets = dict(periods or {}), dict(offsets or {})
        members = []
        for n in self.nodes:
            n.ctx.devices.update(resolved)
            if run_id is not None:
                n.ctx.run_id = run_id
            if not sync:
                n.ctx.clock = "realtime"
            if n.name in periods:
                period_ns = _ns(periods[n.name])
            else:  # the class default is a scenario duration (an int there is seconds)
                period_ns = to_ns(type(n).period if type(n).period is not None else "1ms")
            n.ctx.period_ns = period_ns
            offset_ns = _ns(offsets[n.name]) if n.name in offsets else to_ns(type(n).offset)
            members.append(Member(n.name, lambda n=n: n, period_ns, offset_ns))
        wire_list = []
        for text in wires:
            src, _, dst = (part.strip() for part in text.partition("->"))
            node, _, port = dst.partition("/")
            wire_list.append(Wire(src, node, port))
        self.system = System("harness", FOREVER, members, wire_list)
        self.hosts = [NodeHost(m) for m in members]
        for host in self.hosts:
            host.setup()
        for text, w in zip(wires, wire_list):  # ports exist once declared: name a missing one clearly
            try:
                self._output(w.source)
                self._port(f"{w.node}/{w.port}", "input")
            except (KeyError, ValueError) as exc:
                raise type(exc)(f"wire {text.strip()!r}: {exc.args[0]}") from None
        for m, host in zip(members, self.hosts):
            m.manifest = host.node.manifest()
        self.transport = LocalTransport(self.system)
        self.transport.wire(self.hosts)
        if keep:
            self.transport.taps.append(self._capture)
        self.engine = Engine(self.system, self.hosts, clock=VirtualClock() if sync else FreeClock(),
                             transport=self.transport, end_ns=FOREVER)
        self._published: dict[str, list[tuple[int, Any]]] = {}
        self._feeds: dict[str, tuple[LinkModel, itertools.count]] = {}
        self._started = False
        self._stopped = False

    # -- inputs -------------------------------------------------------------------------------------
    def _port(self, ref: str, what: str):
        """``node/port`` (or ``port`` with one node) -> (topic, the node's input or output port)."""
        node, sep, port = ref.partition("/")
        if not sep:
            if len(self.nodes) != 1:
                raise ValueError(f"name the node: 'node/{ref}'")
            node, port = self.nodes[0].name, ref
        if node not in self.by_name:
            raise KeyError(f"no node {node!r} (nodes: {', '.join(self.by_name)})")
        ports = self.by_name[node].inputs if what == "input" else self.by_name[node].outputs
        if port not in ports:
            raise KeyError(f"{node} has no {what} {port!r} ({what}s: {', '.join(ports) or 'none'})")
        return f"{node}/{port}", ports[port]

    def _input(self, ref: str):
        return self._port(ref, "input")

    def feed(self, port: str, value: float | Message, *, at: Duration = 0, latency: Duration = 0) -> None:
        """Publish ``value`` (a message, or a number for a Scalar input) into an input at time ``at``: it is
        visible to the node's steps after ``at`` (plus ``latency``), as if a wired node had published it.
        Times given to the harness (``at``, ``latency``, ``until``, ``periods``, ``offsets``): an int is
        nanoseconds, a string has its unit (``"10ms"``), a float is seconds."""
        key, inp = self._input(port)
        msg = Scalar(value=float(value)) if not isinstance(value, Message) else value
        if type(msg) is not inp.schema:
            raise TypeError(f"{key} takes {inp.schema.__name__}, not {type(msg).__name__}")
        payload = codec.encode(msg)
        try:  # what the bus cannot carry (a NaN is JSON null) fails here, not as a decode error in a later step
            codec.decoder(inp.schema).decode(payload)
        except msgspec.ValidationError as exc:
            raise ValueError(f"{key}: {msg!r} cannot be sent on the bus: {exc}") from None
        if key not in self._feeds:
            self._feeds[key] = (LinkModel(f"harness->{key}", inp, _ns(latency)), itertools.count(1))
        link, seqs = self._feeds[key]
        link.latency_ns = _ns(latency)
        link.push(Header(_ns(at), next(seqs), "harness"), payload)

    # -- running ------------------------------------------------------------------------------------
    def start(self) -> "Harness":
        """Open the devices and start the nodes at t = 0 (``run`` does it on first use)."""
        if not self._started:
            self._started = True
            try:
                for host in self.hosts:
                    host.open()
                self.engine.start(0)
            except BaseException:
                self.close()
                raise
        return self

    def run(self, until: Duration) -> "Harness":
        """Every tick before ``until``."""
        self.start()
        self.engine.run_until(_ns(until))
        return self

    @property
    def now_ns(self) -> int:
        """The time the next ``run`` continues from."""
        return self.engine.t_ns

    def close(self) -> None:
        """Stop the nodes and close their devices (also at the end of a ``with`` block)."""
        if not self._stopped:
            self._stopped = True
            self.engine.stop()

    def __enter__(self) -> "Harness":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- outputs ------------------------------------------------------------------------------------
    def _capture(self, topic: str, port: Any, header: Header, msg: Any) -> None:
        self._published.setdefault(topic, []).append((header.t_ns, msg))

    def _output(self, ref: str):
        return self._port(ref, "output")

    def _topic(self, ref: str) -> str:
        return self._output(ref)[0]

    def published(self, port: str) -> list[tuple[int, Any]]:
        """Every sample an output published so far: [(t_ns, message)], oldest first."""
        return list(self._published.get(self._topic(port), []))

    def values(self, port: str) -> list[float]:
        """The ``value`` of every sample of a Scalar output."""
        return [msg.value for _, msg in self.published(port)]

    def last(self, port: str) -> Any:
        """The newest message of an output (None if it published nothing)."""
        got = self._published.get(self._topic(port))
        return got[-1][1] if got else None


# -- a device kind's conformance check ----------------------------------------------------------------------
def _load(ref: str) -> Any:
    """``module:name`` imported."""
    module, _, name = ref.partition(":")
    return getattr(registry.import_module(module), name)


class ConformanceSender(Node):
    """``check_device_kind``'s sender: at every step, ``count`` messages made by ``message(index, k)`` (``k``
    counts its messages from 0), sent on ``device``."""

    class Params(Params):
        device: str
        message: str  # "module:function"
        index: int = 0
        count: int = 1
        options: dict[str, Any] = {}

    def setup(self):
        self.handle = self.device(self.params.device, **self.params.options)
        self.k = 0

    def open(self):
        self.make = _load(self.params.message)

    def step(self, t_ns):
        for _ in range(self.params.count):
            self.handle.send(self.make(self.params.index, self.k), t_ns)
            self.k += 1


class ConformanceReceiver(Node):
    """``check_device_kind``'s receiver: publishes every step's batch as ``describe``-d JSON on ``batch``."""

    class Params(Params):
        device: str
        describe: str = ""  # "module:function"; default repr
        options: dict[str, Any] = {}

    def setup(self):
        self.handle = self.device(self.params.device, **self.params.options)
        self.batch = self.output("batch", Log)

    def open(self):
        self.describe = _load(self.params.describe) if self.params.describe else repr

    def step(self, t_ns):
        got = [self.describe(m) for m in self.handle.receive()]
        self.batch.publish(level="info", text=msgspec.json.encode(got).decode())


def check_device_kind(device: Mapping[str, Any], message: str, *, describe: str = "", senders: int = 1,
                      count: int = 1, steps: int = 40, period: str = "1ms",
                      sender_options: Mapping[str, Any] | None = None,
                      receiver_options: Mapping[str, Any] | None = None,
                      layouts: Iterable[str] = ("inproc", "procs")) -> None:
    """A device kind's conformance check, for its author's tests: ``senders`` sender nodes and one receiver on
    one device (the rig entry ``device``, e.g. ``{"udp_datagram": "emulated"}``), run for ``steps`` steps in
    every layout (one process; one process per node); the batches the receiver is handed must be identical
    step by step, and hold every message sent before the last step. ``message`` ("module:function") makes
    sender ``i``'s ``k``-th message, ``describe`` turns a received one into JSON-able data (default ``repr``);
    both are imported by name, in each node process. Raises AssertionError naming the first differing step.
    The kind must be findable in node processes: an entry point, or :func:`hil.devices.register` (inherited)."""
    import tempfile

    import yaml

    from hil.record.reader import read_samples
    from hil.runner import PASSED, run
    from hil.scenario import load

    steps_ns = to_ns(period)
    nodes = [{"name": f"sender{i}", "type": "hil.testing:ConformanceSender", "period": period,
              "params": {"device": "dev", "message": message, "index": i, "count": count,
                         "options": dict(sender_options or {})}} for i in range(senders)]
    nodes.append({"name": "receiver", "type": "hil.testing:ConformanceReceiver", "period": period,
                  "params": {"device": "dev", "describe": describe, "options": dict(receiver_options or {})}})
    doc = {"name": "device_kind_check", "duration": f"{steps * steps_ns}ns",
           "rig": {"devices": {"dev": dict(device)}, "nodes": nodes}}
    batches: dict[str, list[tuple[int, list]]] = {}
    with tempfile.TemporaryDirectory(prefix="hil-kind-check-") as tmp:
        path = os.path.join(tmp, "check.yaml")
        with open(path, "w") as f:
            yaml.safe_dump(doc, f)
        for layout in layouts:
            out = os.path.join(tmp, layout)
            res = run(load(path), layout=layout, out_dir=out)
            assert res.exit_code == PASSED, f"device kind check, layout {layout}: the run failed: {res.error}"
            (samples,) = read_samples(os.path.join(out, "recording.mcap"),
                                      keep=lambda t: t == "receiver/batch").values()
            batches[layout] = [(t, msgspec.json.decode(msgspec.json.decode(d)["text"])) for t, _, d in samples]
    _compare_batches(batches, per_step=senders * count)


def _compare_batches(batches: Mapping[str, list[tuple[int, list]]], per_step: int) -> None:
    """The receiver's batches of each layout (``[(t_ns, [message, ...]), ...]``) identical, step by step, and
    holding every message sent before the last step (``per_step`` a step)."""
    (first, a), *others = batches.items()
    got, expected = sum(len(b) for _, b in a), per_step * (len(a) - 1)
    assert got == expected, (f"device kind check, layout {first}: the receiver was handed {got} messages, not the "
                             f"{expected} sent before the last step")
    for layout, b in others:
        for k, ((ta, ma), (tb, mb)) in enumerate(zip(a, b)):
            assert (ta, ma) == (tb, mb), (f"device kind check: step {k} (t={ta} ns) differs between layouts {first} "
                                          f"and {layout}: {first} handed {ma!r}, {layout} {mb!r}")
        assert len(a) == len(b), f"device kind check: {first} has {len(a)} steps, {layout} {len(b)}"
