"""The node model: declared ports and parameters, a period, and start/step/stop.

A node is a few lines::

    class Gain(Node):
        class Params(Params):
            k: float = 2.0

        def setup(self):                            # declare only: ports follow from params
            self.u = self.input("u")                # Scalar unless a schema is given
            self.y = self.output("y", unit="V")

        def step(self, t_ns):
            if self.u.msg is not None:
                self.y.publish(value=self.params.k * self.u.value)

Time is handed to the node (``t_ns``, integer nanoseconds of simulated or paced time); node code never
reads the wall clock or sleeps. Inputs follow sampled-data semantics: a sample published at step ``t``
is visible to the consumer's steps strictly after ``t`` (plus any latency the link adds), whichever
clock and process layout runs the node.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, ClassVar

import msgspec
import numpy as np

from hil.bus import codec
from hil.bus.header import Header
from hil.bus.keys import check_name
from hil.bus.schemas import Log, Message, Scalar, schema_name

if TYPE_CHECKING:
    from hil.time import Duration


#: A pending sample is ``(visible_at, order, header, payload)``; ``order`` is its header's sequence times this,
#: plus the index of the copy a wire's faults made of it (fewer than this), so copies keep their sample's place.
ORDER_SLOTS = 4


class Params(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Base of a node type's parameters: a typed schema that validation and the JSON Schema export use."""


def nested_params(qualname: str) -> Callable[[type[Params]], type[Params]]:
    """Name a node type's ``Params`` declared beside its class as if it nested there (``"MotorEncoder.Params"``):
    what the schema export, ``hil list`` and pickling read. A node type compiled as an extension type cannot
    hold a class in its body (Cython), so it declares ``Params = ...`` there instead."""

    def name(cls: type[Params]) -> type[Params]:
        cls.__qualname__, cls.__name__ = qualname, qualname.rpartition(".")[2]
        return cls

    return name


class NodeError(Exception):
    """A node failed at run time (hardware missing, a model error, a protocol fault). Exit code 3.

    Raised from ``setup`` (which validation runs), it is a scenario error at the node's entry; ``where``
    (e.g. ``["params", "start_values", "R"]``) points further into that entry."""

    def __init__(self, message: str = "", *, where: list[str | int] | None = None):
        super().__init__(message)
        self.where = list(where or ())


class StallError(NodeError):
    """A node did not finish a step in time; the message names the node, the step and what it waited on."""


class RealTimeLost(StallError):
    """Real time: a step ran past its step budget (the run ends naming the node; exit code 4)."""

    PREFIX = "real time lost: "


@dataclass
class NodeContext:
    """What the framework hands a node: who it is, its run, its seed and devices, where outputs go."""

    name: str
    run_id: str = "local"
    seed: int = 0
    clock: str = "virtual"  # "virtual" or "realtime"
    period_ns: int = 0  # the node's step period in this run
    layout: str = "inproc"  # "inproc" or "procs"
    out_dir: str | None = None
    #: The rig's devices as resolved for this run, by name (``hil.devices.ResolvedDevice``).
    devices: dict[str, Any] = field(default_factory=dict)
    #: Folder of the scenario file: relative paths in parameters are relative to it.
    base_dir: str = "."
    #: How long a driver may wait for out-of-bus traffic in virtual time before it is a stall (wall seconds).
    stall_timeout_s: float = 10.0

    def path(self, p: str) -> str:
        """A parameter's file path, resolved against the scenario's folder."""
        import os

        return p if os.path.isabs(p) else os.path.normpath(os.path.join(self.base_dir, p))

    def output_path(self, *parts: str) -> str | None:
        """A file in the run's output folder (None when the run writes no outputs)."""
        import os

        if self.out_dir is None:
            return None
        path = os.path.join(self.out_dir, *parts)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        return path

    @property
    def rng(self) -> np.random.Generator:
        """A generator seeded from the scenario seed and the node's name: the same in every layout."""
        return np.random.default_rng([self.seed, zlib.crc32(self.name.encode())])


class InputPort:
    """An input: the latest visible message (``msg``), when it was published (``t_ns``), and whether it is new.

    "Latest" means last to arrive: a sample a link delays past a newer one overwrites it, as a reordering
    network would (check ``t_ns`` or ``samples`` when order matters).
    """

    __slots__ = ("name", "schema", "unit", "msg", "t_ns", "fresh", "samples", "_pending", "_decode")

    def __init__(self, name: str, schema: type[Message], unit: str = ""):
        self.name, self.schema, self.unit = name, schema, unit
        self.msg: Any = None
        self.t_ns: int | None = None
        self.fresh = False
        #: Every sample that became visible at this step, oldest first: (header, message).
        self.samples: list[tuple[Header, Any]] = []
        self._pending: list[tuple[int, int, Header, bytes]] = []  # (visible_at, order, header, payload)
        self._decode = codec.decoder(schema).decode

    @property
    def value(self) -> float:
        """The ``value`` field of the latest message (scalar ports); raises if nothing arrived yet."""
        if self.msg is None:
            raise LookupError(f"input {self.name!r} has received nothing yet")
        return self.msg.value

    def get(self, default: Any = None) -> Any:
        return default if self.msg is None else self.msg

    # -- framework side -------------------------------------------------------------------------
    def _deliver(self, visible_at: int, order: int, header: Header, payload: bytes) -> None:
        self._pending.append((visible_at, order, header, payload))

    def _advance(self, t_ns: int) -> None:
        """Make visible every pending sample whose time has come (sampled-data: strictly after publication)."""
        pending = self._pending
        if not pending:
            self.fresh = False
            if self.samples:
                self.samples = []
            return
        # The common cases: one sample a step, due now, and perhaps the producer's sample of this very step
        # (it stepped first; visible after this step).
        first = pending[0]
        if first[0] <= t_ns and (len(pending) == 1 or (len(pending) == 2 and pending[1][0] > t_ns)):
            del pending[0]  # (in place: links append to the port's list as they find it)
            _, _, header, data = first
            if type(data) is bytes:
                try:
                    data = self._decode(data)
                except msgspec.ValidationError:  # a null number (NaN or inf on the wire): read as NaN
                    data = codec.decode(self.schema, data)
            self.samples = [(header, data)]
            self.msg, self.t_ns, self.fresh = data, header[0], True  # (its t_ns: a tuple's item, no lookup)
            return
        self._advance_all(t_ns)

    def _advance_all(self, t_ns: int) -> None:
        """``_advance`` of any pending list: several samples due, or some not yet."""
        pending = self._pending
        if all(p[0] <= t_ns for p in pending):
            due, self._pending = pending, []
        else:
            due = [p for p in pending if p[0] <= t_ns]
            self._pending = [p for p in pending if p[0] > t_ns]
        if not due:
            self.fresh = False
            self.samples = []
            return
        if len(due) > 1:
            due.sort(key=lambda p: (p[0], p[1]))
        decode = self._decode
        # In one process a sample arrives as the message object itself; from another (or through a fault
        # that rewrites it) as its JSON bytes.
        try:
            self.samples = [(header, decode(data) if type(data) is bytes else data) for _, _, header, data in due]
        except msgspec.ValidationError:  # a null number (NaN or inf on the wire): codec.decode reads it as NaN
            schema = self.schema
            self.samples = [(header, codec.decode(schema, data) if type(data) is bytes else data)
                            for _, _, header, data in due]
        header, self.msg = self.samples[-1]
        self.t_ns = header.t_ns
        self.fresh = True


class OutputPort:
    """An output: ``publish(msg)``, ``publish(**fields)`` or, on a ``Scalar`` port, ``publish_value(x)``; the
    framework stamps time, sequence and source."""

    __slots__ = ("name", "schema", "unit", "seq", "_node", "_sink", "_scalar")

    def __init__(self, node: "Node", name: str, schema: type[Message], unit: str = ""):
        self.name, self.schema, self.unit = name, schema, unit
        self.seq = 0
        self._node = node
        self._scalar = schema is Scalar
        #: The framework's: receives (port, stamp, message), the stamp being the sample's header fields
        #: ``(t_ns, seq, source)`` as a plain tuple (a ``Header`` is made only for a consumer); it encodes only
        #: for who needs bytes. None while nobody takes this port's samples (they are only counted).
        self._sink: Callable[[OutputPort, tuple[int, int, str], Message], None] | None = None

    def publish_value(self, value: float) -> None:
        """``publish(value=value)`` on a ``Scalar`` port without its keyword dict (the commonest sample of all:
        the nodes of a hot loop call this)."""
        if not self._scalar:
            self.publish(value=value)  # (the general path, and its error for a schema without ``value``)
            return
        if type(value) is not float:
            value = float(value)
        self.seq += 1
        sink = self._sink
        if sink is not None:  # (nobody takes it: no message to build)
            node = self._node
            sink(self, (node.now_ns, self.seq, node.name), Scalar(value=value))

    def publish(self, msg: Message | None = None, /, **fields: Any) -> None:
        """Publish a message (``Scalar`` values are made floats, as a JSON round trip across processes
        would make them, so that every layout hands consumers the same thing)."""
        if msg is None:
            if self._scalar and len(fields) == 1 and "value" in fields:  # the commonest sample of all
                self.publish_value(fields["value"])
                return
            if self._scalar and type(fields.get("value")) is not float:
                fields["value"] = float(fields["value"])
            msg = self.schema(**fields)
        elif type(msg) is not self.schema:
            raise TypeError(f"{self._node.name}/{self.name} publishes {self.schema.__name__}, not {type(msg).__name__}")
        elif type(msg) is Scalar and type(msg.value) is not float:
            msg = Scalar(value=float(msg.value))
        self.seq += 1
        sink = self._sink
        if sink is not None:
            node = self._node
            sink(self, (node.now_ns, self.seq, node.name), msg)


class Exchange:
    """Traffic a node exchanges outside the hil bus (CAN frames, MAVLink packets), made deterministic.

    In virtual time the framework counts what every node ``sent`` on a device and, before a step, calls
    :meth:`sync` with how many messages the other nodes had sent on that device before this step; the
    driver blocks until it holds exactly those, so a frame sent at step ``t`` is seen strictly after ``t``
    whatever the process layout, and hands the node exactly those. In real time ``sync`` is not called;
    drivers read what has arrived.

    This is what the engine sees. A device kind does not implement it: it builds its handle on
    :class:`hil.exchange.DeviceHandle`, which implements all of it over the kind's raw send and receive.
    """

    def __init__(self, device: str):
        self.device = device
        self.sent = 0

    def sync(self, others_sent: int, timeout_s: float, t_ns: int | None = None) -> None:  # pragma: no cover
        """Block until this step's traffic is in; ``t_ns`` (the step's time) lets a driver hold back messages
        stamped at or after it that arrived early."""
        raise NotImplementedError

    # Across processes in virtual time the framework may carry the traffic itself, in the acknowledgements
    # its processes exchange anyway, instead of the driver's own transport: a driver that can says so in
    # ``carry`` and then hands over what it sent (``carried``) and takes what the others sent (``deliver``).
    def carry(self) -> bool:
        """Let the framework carry this device's traffic from now on (virtual time, users in several
        processes); False: the driver keeps its own transport."""
        return False

    def carried(self) -> bytes | None:
        """What this handle sent since the last call, encoded as one JSON value by the driver (None: nothing)."""
        return None

    def deliver(self, sender: str, data: bytes, count: int) -> None:  # pragma: no cover
        """What node ``sender`` sent on the device: its ``carried`` value, ``count`` messages by its counts. A
        value that does not decode or holds another number raises ``ValueError`` and delivers nothing."""
        raise NotImplementedError


class Node:
    """Base class of every node type. Override ``setup`` (declare ports), ``start``, ``step``, ``stop``."""

    #: Parameter schema; a subclass nests its own ``class Params(Params)``.
    Params: ClassVar[type[Params]] = Params
    #: Default period and offset when the scenario gives none.
    period: ClassVar["Duration | None"] = None
    offset: ClassVar["Duration"] = 0
    #: The kind of the one device a node uses, named by its ``device`` parameter (``"can"``, ``"mavlink"``):
    #: ``devices_for`` then states it; a node with other devices overrides ``devices_for`` instead.
    device_kind: ClassVar[str | None] = None

    def __init__(self, name: str, params: Params | None = None, ctx: NodeContext | None = None):
        self.name = check_name(name, "node name")
        self.params = params if params is not None else type(self).Params()
        self.ctx = ctx or NodeContext(name=name)
        self.inputs: dict[str, InputPort] = {}
        self.outputs: dict[str, OutputPort] = {}
        self.exchanges: list[Exchange] = []
        #: Device handles declared in setup (``device``), by device name; the framework opens and closes them.
        self.devices: dict[str, Any] = {}
        self.now_ns = 0
        self._log_port: OutputPort | None = None

    # -- declarations (call from setup) ----------------------------------------------------------
    def input(self, name: str, schema: type[Message] = Scalar, *, unit: str = "") -> InputPort:
        check_name(name, f"input of {self.name!r}")
        if name in self.inputs:
            raise ValueError(f"{self.name}: input {name!r} declared twice")
        port = self.inputs[name] = InputPort(name, schema, unit)
        return port

    def output(self, name: str, schema: type[Message] = Scalar, *, unit: str = "") -> OutputPort:
        check_name(name, f"output of {self.name!r}")
        if name in self.outputs:
            raise ValueError(f"{self.name}: output {name!r} declared twice")
        port = self.outputs[name] = OutputPort(self, name, schema, unit)
        return port

    def device(self, name: str, kind: str | None = None, **options: Any) -> Any:
        """Declare that this node uses the rig's device ``name`` (of ``kind``, when given) and return its handle.

        The handle is the device kind's (a ``CanPort`` for ``can``...), not yet open: the framework opens it
        after setup and closes it after stop. A handle that is an :class:`Exchange` is synchronised in
        virtual time. ``options`` go to the kind (e.g. ``log=False``)."""
        resolved = self.ctx.devices.get(name)
        if resolved is None:
            known = ", ".join(sorted(self.ctx.devices)) or "none"
            raise NodeError(f"node {self.name!r}: no device {name!r} in the rig (devices: {known})")
        if kind is not None and resolved.kind != kind:
            raise NodeError(f"node {self.name!r}: device {name!r} is a {resolved.kind!r} device, not {kind!r}")
        if name in self.devices:
            raise NodeError(f"node {self.name!r}: device {name!r} declared twice")
        handle = resolved.plugin.handle(resolved, self, **options)
        self.devices[name] = handle
        if isinstance(handle, Exchange):
            self.exchange(handle)
        return handle

    def exchange(self, ex: Exchange) -> Exchange:
        """Register a driver's out-of-bus traffic so the virtual clock can keep it deterministic."""
        self.exchanges.append(ex)
        return ex

    def log(self, text: str, level: str = "info") -> None:
        """Record a line on the node's ``log`` output (never printed by node code)."""
        if self._log_port is None:
            self._log_port = self.outputs.get("log") or self.output("log", Log)
        self._log_port.publish(level=level, text=text)

    # -- lifecycle -------------------------------------------------------------------------------
    def setup(self) -> None:
        """Declare ports and devices from the parameters; open nothing. Also called to validate a scenario."""

    def open(self) -> None:
        """The declared devices are open: acquire anything else the run needs (an FMU instance, a codec)."""

    def start(self, t_ns: int) -> None:
        """Time starts at ``t_ns``; reset state here."""

    def step(self, t_ns: int) -> None:
        """One periodic update at ``t_ns``: read inputs, publish outputs."""

    def stop(self) -> None:
        """Time is over (or the run failed): release what ``open`` acquired (the framework closes the devices).
        Must not raise. Samples published here are not recorded (they belong to no step)."""

    @classmethod
    def devices_for(cls, params: Params) -> dict[str, str]:
        """The rig devices a node of these parameters uses, as data: device name -> kind (what its ``setup``
        asks ``self.device`` for). ``hil list TYPE`` and ``hil.testing.Harness`` read it to emulate them;
        a node type that uses one device sets ``device_kind``, one with others overrides this (the default:
        none)."""
        return {params.device: cls.device_kind} if cls.device_kind else {}

    @classmethod
    def param_problem(cls, name: str, params: Params, ctx: NodeContext) -> str | None:
        """Why a timeline ``param:`` event may not change ``name`` (None: it may). Checked when the scenario
        is validated; the default accepts the fields of ``Params``. A node with parameters of its own
        making (an FMU's tunables) overrides it."""
        fields = cls.Params.__struct_fields__
        if name in fields:
            return None
        return f"no parameter {name!r} (it has: {', '.join(fields) or 'none'})"

    @classmethod
    def param_value_problem(cls, name: str, value: Any, params: Params, ctx: NodeContext) -> tuple[str, list] | None:
        """Why a timeline ``param:`` event may not set ``name`` to ``value`` beyond its schema: ``(problem, path
        inside the value)``, or None. Checked when the scenario is validated; the default finds none."""
        return None

    def set_param(self, name: str, value: Any) -> None:
        """A timeline parameter change; the default validates it against the schema and replaces it."""
        fields = msgspec.structs.asdict(self.params)
        if name not in fields:
            raise KeyError(f"{self.name} has no parameter {name!r} (it has {', '.join(fields)})")
        fields[name] = value
        self.params = msgspec.convert(fields, type(self.params))

    # -- introspection -----------------------------------------------------------------------------
    def manifest(self) -> dict[str, Any]:
        """Ports with schema and unit, and devices: what validation, the recorder and ``hil list`` know of a node."""
        return {
            "inputs": {n: {"schema": schema_name(p.schema), "unit": p.unit} for n, p in self.inputs.items()},
            "outputs": {n: {"schema": schema_name(p.schema), "unit": p.unit} for n, p in self.outputs.items()},
            "devices": {n: self.ctx.devices[n].kind for n in self.devices},
            "exchanges": sorted({ex.device for ex in self.exchanges}),
        }
