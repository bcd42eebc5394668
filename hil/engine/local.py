"""The local transport: nodes in this process hand samples straight to the inputs they feed (through the
wire's latency and faults), to the recorder, and to Zenoh while someone listens (``hil bus echo``).

The lean path: a sample reaches the inputs it feeds as the message object whenever that object is what
its JSON would decode to (``codec.lean``); it is encoded once, and only when the recorder keeps it,
Zenoh carries it, or it is not plain. A port whose samples nobody takes (not wired here, not recorded,
nobody listening) gets no sink at all: publishing then only counts.
"""

from __future__ import annotations

from functools import lru_cache, partial
from typing import Any, Callable

from hil.bus import keys
from hil.bus.header import Header, header_of
from hil.bus.codec import encode, lean
from hil.bus.schemas import Message, Scalar, schema_name
from hil.engine.host import NodeHost
from hil.engine.links import LinkModel
from hil.engine.system import System
from hil.engine.transport import NO_HOOKS, StepHooks
from hil.node import ORDER_SLOTS, OutputPort

_schema_name = lru_cache(maxsize=None)(schema_name)


def _lean_scalar(msg: Scalar) -> Scalar | None:
    """``codec.lean(Scalar)``, its condition written here so that it compiles with this module: the commonest
    sample's hand-over is then a C call, not the generated function's Python frame (a value that is not a
    finite float goes as bytes)."""
    value = msg.value
    return msg if type(value) is float and value - value == 0.0 else None


class LocalTransport:
    """``recorder`` (``declare``/``add``/``flush``) keeps the topics ``records(topic)`` accepts; ``session``
    mirrors each topic on Zenoh while a subscriber matches it. ``forward(port, header, payload)`` (the Zenoh
    transports, which deliver in this process through this one) is handed every sample of the topics
    ``forwards(topic)`` accepts (default all) as its JSON bytes."""

    def __init__(self, system: System, *, recorder: Any = None, records: Callable[[str], bool] | None = None,
                 session: Any = None, mirror: bool = True,
                 forward: Callable[[OutputPort, Header, bytes], None] | None = None,
                 forwards: Callable[[str], bool] | None = None):
        self.system, self.recorder, self.session = system, recorder, session
        self._forward = forward
        self._forwards = forwards or (lambda topic: True)
        if recorder is not None:  # in real time no step may wait for a whole chunk to be written
            recorder.steady = not system.virtual
        self._records = records or (lambda topic: True)
        self._mirror_only_when_matched = mirror
        self._links: dict[str, list[LinkModel]] = {}
        self._pubs: dict[str, Any] = {}
        self._recorded: dict[str, bool] = {}
        self._outputs: dict[str, OutputPort] = {}
        self._lean: dict[str, Callable[[Message], Message | None]] = {}
        #: Extra taps (the test harness): callables(topic, port, header, message) seeing every sample;
        #: add them before the run starts.
        self.taps: list[Callable[[str, OutputPort, Header, Message], None]] = []

    # -- building -----------------------------------------------------------------------------------
    def wire(self, hosts: list[NodeHost]) -> None:
        """Connect every output of these hosts; wires between two of them deliver in this process."""
        by_name = {h.name: h.node for h in hosts}
        for w in self.system.wires:
            if w.node in by_name and w.source_node in by_name:
                consumer = f"{w.node}/{w.port}"
                model = LinkModel(f"{w.source}->{consumer}", by_name[w.node].inputs[w.port], w.latency_ns, w.faults())
                self._links.setdefault(w.source, []).append(model)
        for host in hosts:
            for pname, port in host.node.outputs.items():
                topic = f"{host.name}/{pname}"
                if self.recorder is not None:
                    self.recorder.declare(topic, port.unit)
                if self.session is not None:
                    self._declare_publisher(topic)
                self._outputs[topic] = port
                self._lean[topic] = _lean_scalar if port.schema is Scalar else lean(port.schema)
                port._sink = partial(self._first, topic)

    def _first(self, topic: str, port: OutputPort, stamp: tuple[int, int, str], msg: Message) -> None:
        """The first sample of a port: from now on its sink is what its samples need (``_refresh``)."""
        self._refresh(topic)
        self._emit(topic, port, header_of(stamp), msg)

    def _emit_stamped(self, topic: str, port: OutputPort, stamp: tuple[int, int, str], msg: Message) -> None:
        self._emit(topic, port, header_of(stamp), msg)

    def _refresh(self, topic: str) -> None:
        """Give ``topic``'s port the sink its samples need now; called again when that changes (a Zenoh
        listener comes or goes, the recording ends). None when nobody takes them; the general ``_emit``
        with Zenoh, taps or ``forward`` (every sample goes in the node's frame); else a
        closure doing only what is needed -- the recorder, the wires -- this being every sample's path (its
        ``Header`` made only for the wires: the recorder takes the stamp's time and sequence)."""
        port = self._outputs[topic]
        pub = self._pubs.get(topic)
        if (self._forward is not None and self._forwards(topic)) or self.taps or (pub is not None and pub["on"]):
            port._sink = partial(self._emit_stamped, topic)
            return
        links = tuple(self._links.get(topic, ()))
        keep = self.recorder.keep if self.recorder is not None and self.keeps(topic) else None
        if not links and keep is None:
            port._sink = None
            return
        handover, schema = self._lean[topic], _schema_name(port.schema)
        tap = self._value_tap(topic, port) if keep is not None else None
        # A wire without faults is ``LinkModel.push``'s common case, inlined: the consumer's pending list gets the
        # sample at its time plus the latency (at least 1 ns); a wire with faults keeps its push. (The input's
        # list is looked up per sample: it replaces it as it takes samples.)
        wires = tuple((None, link.push) if link.faults else (link.port, link.latency_ns or 1) for link in links)
        slots = ORDER_SLOTS  # (a closure's cell: no global lookup a sample)
        if keep is None and len(wires) == 1 and wires[0][0] is not None:  # the commonest: one wire, nothing recorded
            (dest, delay), = wires

            def sink(port: OutputPort, stamp: tuple[int, int, str], msg: Message) -> None:
                data = handover(msg)
                dest._pending.append((stamp[0] + delay, stamp[1] * slots, header_of(stamp),
                                      data if data is not None else encode(msg)))
        else:
            def sink(port: OutputPort, stamp: tuple[int, int, str], msg: Message) -> None:
                payload = None
                if keep is not None:  # (the recorder's add, inlined)
                    payload = encode(msg)
                    keep((stamp[0], topic, stamp[1], schema, payload))
                    if tap is not None:  # (the checks' store, from the value: no decoding of the payload again)
                        tap(stamp[0], msg.value, payload)
                if wires:
                    data = handover(msg)
                    if data is None:
                        data = payload if payload is not None else encode(msg)
                    header = header_of(stamp)
                    for dest, how in wires:
                        if dest is None:
                            how(header, data)
                        else:
                            dest._pending.append((stamp[0] + how, stamp[1] * slots, header, data))

        port._sink = sink

    def started(self, hosts: list[NodeHost]) -> None:
        """Every local node has started (the taps are in)."""
        for topic in self._outputs:
            self._refresh(topic)

    def _declare_publisher(self, topic: str) -> None:
        import zenoh

        node, _, port = topic.partition("/")
        # Not `express`: an express put writes synchronously, ~300 µs after the process slept (measured);
        # a plain put hands the sample to Zenoh's sender (~5 µs) and arrives as fast.
        pub = self.session.declare_publisher(keys.data_key(self.system.run_id, node, port),
                                             congestion_control=zenoh.CongestionControl.BLOCK)
        state = {"pub": pub, "on": not self._mirror_only_when_matched}
        self._pubs[topic] = state
        if self._mirror_only_when_matched:
            # Called on Zenoh's thread (indirect=False): zenoh-python's default starts a thread per callback,
            # 46 for x3d_hover, ~25 ms to declare and undeclare them (~1 ms this way, measured).
            state["listener"] = pub.declare_matching_listener(
                zenoh.handlers.Callback(lambda st: self._matching(topic, st.matching), indirect=False))

    def _matching(self, topic: str, on: bool) -> None:
        """(A Zenoh thread.) Someone started or stopped listening to ``topic``."""
        self._pubs[topic]["on"] = on
        if topic in self._outputs:
            self._refresh(topic)

    def _emit(self, topic: str, port: OutputPort, header: Header, msg: Message) -> None:
        """A published sample: to the wires in this process as the message object when it is plain
        (``codec.lean``: what a JSON round trip would give back), else as its JSON bytes, decoded by the
        consumer as in another process (so a NaN is the same fault in every layout); JSON encoded once,
        only when someone needs it (the recorder, Zenoh, a sample that is not plain)."""
        payload = None
        recorder = self.recorder
        if recorder is not None and self.keeps(topic):
            payload = encode(msg)
            recorder.add(topic, _schema_name(port.schema), header, payload)
            tap = self._value_tap(topic, port)
            if tap is not None:
                tap(header.t_ns, msg.value, payload)
        links = self._links.get(topic)
        if links:
            data = self._lean[topic](msg)
            if data is None:
                data = payload = payload if payload is not None else encode(msg)
            for link in links:
                link.push(header, data)
        pub = self._pubs.get(topic)
        if pub is not None and pub["on"]:
            payload = payload if payload is not None else encode(msg)
            pub["pub"].put(payload, attachment=header.pack())
        for tap in self.taps:
            tap(topic, port, header, msg)
        if self._forward is not None and self._forwards(topic):
            self._forward(port, header, payload if payload is not None else encode(msg))

    def _value_tap(self, topic: str, port: OutputPort):
        """The recorder's tap for a Scalar port's values, fed where they are published (``Recorder.value_tap``)."""
        value_tap = getattr(self.recorder, "value_tap", None)  # (a recorder need not have one)
        return value_tap(topic) if value_tap is not None and port.schema is Scalar else None

    def keeps(self, topic: str) -> bool:
        """Whether the recorder keeps ``topic`` (the filter, asked once per topic)."""
        keep = self._recorded.get(topic)
        if keep is None:
            keep = self._recorded[topic] = self._records(topic)
        return keep

    # -- the engine's hooks (``hil.engine.transport.Transport``) -------------------------------------
    def hooks(self, host: NodeHost) -> StepHooks:
        """Everything a local node may see is already here, and nobody elsewhere sends on its devices."""
        return NO_HOOKS

    def after_tick(self, t_ns: int) -> None:
        if self.recorder is not None:
            self.recorder.flush(t_ns)

    def finish(self, end_ns: int, stats: dict[str, Any], realtime: dict[str, list[str]] | None = None) -> None:
        """After the last tick (``stats``: the clock's per-node statistics; ``realtime``: this process's OS
        settings as applied, ``{"settings": [...], "warnings": [...]}``)."""

    def stopping(self) -> None:
        """The run is over: samples published in ``stop()`` are not recorded, in any layout."""
        self.recorder = None
        for topic in self._outputs:
            self._refresh(topic)

    def close(self) -> None:
        for state in self._pubs.values():
            try:
                state["pub"].undeclare()
            except Exception:
                pass
        self._pubs = {}
