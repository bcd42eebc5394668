"""Run every node in this process, in virtual time (as fast as they compute) or paced in real time."""

from __future__ import annotations

import time
from functools import lru_cache, partial
from typing import Any, Callable

import zenoh

from hil.bus import keys
from hil.bus.header import Header
from hil.bus.links import LinkModel
from hil.bus.schemas import schema_name
from hil.node import OutputPort, StallError
from hil.record.writer import Recorder
from hil.runner.host import NodeHost
from hil.runner.plan import Plan, check_wiring
from hil.runner.timeline import Timeline
from hil.runner.watchdog import Watchdog
from hil.scenario.loader import TIMELINE
from hil.time.realtime import Pacer, StepStats, spin_for
from hil.time.schedule import Schedule
from hil.time.duration import to_ns


_schema_name = lru_cache(maxsize=None)(schema_name)


class TimelineHost(NodeHost):
    """The timeline is an ordinary node to the schedule, built from the scenario rather than the registry."""

    def __init__(self, plan: Plan):  # noqa: D401 - no NodeHost.__init__: nothing to resolve
        from hil.runner.plan import NodePlan

        self.plan = plan
        self.spec = NodePlan(TIMELINE, "timeline", Timeline, None, plan.timeline_period_ns, 0, [])
        self.node = Timeline(plan.scenario)
        self._params = []
        self.label = "node 'timeline'"


def wire_outputs(hosts: list[NodeHost], emit: Callable[[str, OutputPort, Header, bytes], None]) -> dict[str, OutputPort]:
    """Give every output port its sink; return topic -> port."""
    ports = {}
    for host in hosts:
        for pname, port in host.node.outputs.items():
            topic = f"{host.name}/{pname}"
            ports[topic] = port
            port._sink = partial(emit, topic)
    return ports


def _attach_later(executor: "InprocExecutor", name: str):
    """An output declared after setup (``Node.log``) is wired like the others when it appears."""
    def attach(port: OutputPort) -> None:
        topic = f"{name}/{port.name}"
        port._sink = partial(executor._emit, topic)
        if executor.recorder is not None:
            executor.recorder.declare(topic, port.unit)
        if executor.session is not None:
            executor._declare_mirrors({topic: port})
    return attach


class InprocExecutor:
    def __init__(self, plan: Plan, recorder: Recorder | None, session: zenoh.Session | None, out_dir: str | None,
                 progress: Callable[[int], None] | None = None, endpoint: str | None = None):
        self.plan, self.recorder, self.session, self.out_dir = plan, recorder, session, out_dir
        self.progress = progress
        #: Where `hil bus echo --connect` reaches this run's session.
        self.endpoint = endpoint
        self.hosts: list[NodeHost] = []
        self.stats: dict[str, StepStats] = {}
        self.steps = 0
        self._links: dict[str, list[LinkModel]] = {}
        self._mirrors: dict[str, Any] = {}
        self._recorded: dict[str, bool] = {}

    # -- building ---------------------------------------------------------------------------------
    def build(self) -> None:
        plan = self.plan
        self.hosts = [TimelineHost(plan)] + [NodeHost(plan, n, self.out_dir) for n in plan.nodes]
        for host in self.hosts:
            host.setup()
        check_wiring(plan, {h.name: h.node.manifest() for h in self.hosts})
        by_name = {h.name: h.node for h in self.hosts}
        for src, dst_node, dst_port, latency, _ in plan.links:
            consumer = f"{dst_node}/{dst_port}"
            model = LinkModel(f"{src}->{consumer}", by_name[dst_node].inputs[dst_port], latency, plan.fault_ops(consumer))
            self._links.setdefault(src, []).append(model)
        ports = wire_outputs(self.hosts, self._emit)
        if self.recorder is not None:
            for topic, port in ports.items():
                self.recorder.declare(topic, port.unit)
        if self.session is not None:
            self._declare_mirrors(ports)
        for host in self.hosts:
            host.node._attach = _attach_later(self, host.name)

    def _declare_mirrors(self, ports: dict[str, OutputPort]) -> None:
        """Publish on Zenoh only while someone listens (``hil bus echo``): the lockstep does not need it."""
        for topic in ports:
            node, _, port = topic.partition("/")
            pub = self.session.declare_publisher(keys.data_key(self.plan.run_id, node, port))
            state = {"pub": pub, "on": False}
            state["listener"] = pub.declare_matching_listener(lambda st, state=state: state.__setitem__("on", st.matching))
            self._mirrors[topic] = state

    def _emit(self, topic: str, port: OutputPort, header: Header, payload: bytes) -> None:
        recorder = self.recorder
        if recorder is not None:
            keep = self._recorded.get(topic)
            if keep is None:
                keep = self._recorded[topic] = self.plan.records(topic)
            if keep:
                recorder.add(topic, _schema_name(port.schema), header, payload)
        for link in self._links.get(topic, ()):
            link.push(header, payload)
        mirror = self._mirrors.get(topic)
        if mirror is not None and mirror["on"]:
            mirror["pub"].put(payload, attachment=header.pack())

    def close(self) -> None:
        """Nothing to release here: the session belongs to the caller."""

    # -- running ----------------------------------------------------------------------------------
    def run(self) -> None:
        plan = self.plan
        schedule = Schedule([(h.name, h.spec.period_ns, h.spec.offset_ns) for h in self.hosts], plan.end_ns)
        virtual = plan.clock == "virtual"
        with Watchdog(plan.scenario.stall_timeout) as dog:
            try:
                for host in self.hosts:
                    dog.arm(f"{host.label} in start")
                    host.start(0)
                dog.disarm()
                if virtual:
                    self._run_virtual(schedule, dog)
                else:
                    self._run_realtime(schedule, dog)
            except KeyboardInterrupt:
                if dog.fired:
                    raise StallError(dog.fired) from None
                raise
            finally:
                dog.disarm()
                # Samples published in stop() are not recorded, in any layout (they have no step of their own).
                self.recorder = None
                for host in self.hosts:
                    host.stop()

    def _run_virtual(self, schedule: Schedule, dog: Watchdog) -> None:
        hosts, recorder, progress = self.hosts, self.recorder, self.progress
        synced = [h for h in hosts if h.node.exchanges]
        totals: dict[str, int] = {}
        last_report = 0
        for t, due in schedule:
            if synced:
                totals = {}
                for h in synced:
                    for dev, n in h.sent().items():
                        totals[dev] = totals.get(dev, 0) + n
            for i in due:
                host = hosts[i]
                dog.arm(host.label, t)
                if host.node.exchanges:
                    own = host.sent()
                    host.prepare(t, {d: totals.get(d, 0) - own.get(d, 0) for d in own})
                else:
                    host.prepare(t, None)
                host.step(t)
            dog.disarm()
            self.steps += 1
            if recorder is not None:
                recorder.flush(t)
            if progress is not None and t - last_report >= 100_000_000:
                last_report = t
                progress(t)

    def _run_realtime(self, schedule: Schedule, dog: Watchdog) -> None:
        rt = self.plan.scenario.realtime
        pacer = Pacer(rt.speed, spin_ns=spin_for(rt, 1))
        for h in self.hosts:
            deadline = to_ns(rt.deadline) if rt.deadline is not None else h.spec.period_ns
            self.stats[h.name] = StepStats(h.spec.period_ns, int(deadline / rt.speed))
        skip = rt.overrun == "skip"
        last_report = 0
        for t, due in schedule:
            late = pacer.wait_until(t)
            for i in due:
                host = self.hosts[i]
                st = self.stats[host.name]
                if skip and late > st.deadline_ns:
                    st.skipped += 1  # this step's slot has passed: drop it rather than run it late
                    continue
                started = time.monotonic_ns()
                dog.arm(host.label, t)
                host.prepare(t, None)
                host.step(t)
                st.add(started - pacer.wall_of(t), time.monotonic_ns() - started)
            dog.disarm()
            self.steps += 1
            if self.recorder is not None:
                self.recorder.flush(t)
            if self.progress is not None and t - last_report >= 100_000_000:
                last_report = t
                self.progress(t)
