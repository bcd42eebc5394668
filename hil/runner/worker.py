"""``hil node run``: host one node of a run in this process, stepped by the runner over Zenoh.

In virtual time the node steps when granted, once it holds the samples the grant names; in real time it
paces itself on the monotonic clock from the start time the runner sends.
"""

from __future__ import annotations

import collections
import json
import sys
import threading
import time
import traceback

import zenoh

from hil.bus import keys
from hil.bus.header import Header
from hil.bus.links import LinkModel
from hil.bus.session import BusConfig, open_session
from hil.node import NodeError, StallError
from hil.runner import protocol
from hil.runner.host import NodeHost
from hil.runner.plan import Plan, make_plan
from hil.scenario.loader import validate
from hil.time.duration import to_ns
from hil.time.realtime import Pacer, StepStats, spin_for
from hil.time.schedule import Schedule

#: After this long waiting for inputs, tell the runner what we wait on (it decides when that is a stall).
STATUS_AFTER_S = 1.0


def load_plan(path: str) -> tuple[Plan, str | None]:
    with open(path) as f:
        spec = json.load(f)
    loaded = validate(spec["document"], file=spec["file"])
    loaded.base_dir = spec["base_dir"]
    plan = make_plan(loaded, run_id=spec["run_id"], seed=spec["seed"], clock=spec["clock"], layout=spec["layout"])
    return plan, spec.get("out_dir")


class Worker:
    def __init__(self, plan: Plan, name: str, out_dir: str | None, session: zenoh.Session):
        self.plan, self.name, self.session = plan, name, session
        self.run_id = plan.run_id
        self.host = NodeHost(plan, plan.node(name), out_dir)
        self.host.setup()
        node = self.host.node
        self._inbox: collections.deque = collections.deque()
        self._arrived = threading.Condition()
        self.have: dict[str, int] = {}
        self._links: dict[str, LinkModel] = {}
        self._subs = []
        for src, dst_node, dst_port, latency, _ in plan.links:
            if dst_node != name or dst_port not in node.inputs:
                continue
            consumer = f"{dst_node}/{dst_port}"
            self._links[dst_port] = LinkModel(f"{src}->{consumer}", node.inputs[dst_port], latency, plan.fault_ops(consumer))
            self.have[dst_port] = 0
            s_node, _, s_port = src.partition("/")
            self._subs.append(session.declare_subscriber(keys.data_key(self.run_id, s_node, s_port),
                                                         (lambda port: lambda smp: self._on_sample(port, smp))(dst_port)))
        self._pubs = {}
        for pname, port in node.outputs.items():
            self._declare_output(pname, port)
        self._new_ports: dict[str, list[str]] = {}
        node._attach = self._attach
        self._grants = session.declare_subscriber(keys.control_key(self.run_id, "step", name), zenoh.handlers.FifoChannel(1024))
        self._acks = session.declare_publisher(keys.control_key(self.run_id, "ack", name), congestion_control=zenoh.CongestionControl.BLOCK, express=True)
        self._manifest = session.declare_queryable(keys.control_key(self.run_id, "manifest", name), self._on_manifest)
        # Declared last: once the runner sees this token, every subscription above is known to it.
        self._token = session.liveliness().declare_token(keys.control_key(self.run_id, "alive", name))

    def _declare_output(self, pname, port) -> None:
        # Lockstep waits on every sample, so send each at once; real time lets Zenoh batch (less CPU).
        pub = self.session.declare_publisher(keys.data_key(self.run_id, self.name, pname),
                                             congestion_control=zenoh.CongestionControl.BLOCK,
                                             express=self.plan.clock == "virtual")
        self._pubs[pname] = pub
        port._sink = lambda p, header, payload, pub=pub: pub.put(payload, attachment=header.pack())

    def _attach(self, port) -> None:
        from hil.bus.schemas import schema_name

        self._declare_output(port.name, port)
        self._new_ports[port.name] = [schema_name(port.schema), port.unit]

    def _on_manifest(self, query) -> None:
        query.reply(query.key_expr, json.dumps(self.host.node.manifest()))

    def _on_sample(self, port: str, sample) -> None:
        header = Header.unpack(sample.attachment.to_bytes())
        self._inbox.append((port, header, sample.payload.to_bytes()))
        with self._arrived:
            self._arrived.notify()

    def _drain(self) -> None:
        while self._inbox:
            port, header, payload = self._inbox.popleft()
            self._links[port].push(header, payload)
            if header.seq > self.have[port]:
                self.have[port] = header.seq

    def _wait_inputs(self, grant: protocol.Grant) -> None:
        since = time.monotonic()
        reported = False
        while True:
            self._drain()
            missing = [(p, s) for p, s in grant.expect.items() if self.have.get(p, 0) < s]
            if not missing:
                return
            if not reported and time.monotonic() - since > STATUS_AFTER_S:
                reported = True
                p, s = missing[0]
                what = f"input {p!r} (needs sample {s} from {self._links[p].name.split('->')[0]}, has {self.have[p]})"
                self.session.put(keys.control_key(self.run_id, "status", self.name),
                                 protocol.encode(protocol.Status(node=self.name, t=grant.t, waiting=what)))
            with self._arrived:
                if not self._inbox:
                    self._arrived.wait(0.05)

    def _ack(self, op: str, t: int, **kw) -> None:
        node = self.host.node
        seqs = {p: port.seq for p, port in node.outputs.items()}
        ports, self._new_ports = self._new_ports, {}
        self._acks.put(protocol.encode(protocol.Ack(node=self.name, op=op, t=t, seqs=seqs, sent=self.host.sent(),
                                                    ports=ports, **kw)))

    def serve(self) -> None:
        while True:
            grant = protocol.decode_grant(self._grants.recv().payload.to_bytes())
            if grant.op in ("stop", "abort"):
                self.host.stop()
                self._ack(grant.op, grant.t)
                return
            try:
                if grant.op == "start":
                    self.host.start(grant.t)
                    if self.plan.clock == "realtime":
                        self._ack("start", grant.t)
                        self._run_realtime(protocol.decode_grant(self._grants.recv().payload.to_bytes()))
                        return
                else:
                    self._wait_inputs(grant)
                    self.host.prepare(grant.t, grant.others)
                    self.host.step(grant.t)
                self._ack(grant.op, grant.t)
            except StallError as exc:
                self._ack(grant.op, grant.t, error=str(exc), stall=True)
            except NodeError as exc:
                traceback.print_exc()
                self._ack(grant.op, grant.t, error=str(exc))

    def _run_realtime(self, go: protocol.Grant) -> None:
        """Pace this node from the runner's start time; stop at the end of the run or when told."""
        rt = self.plan.scenario.realtime
        pacer = Pacer(rt.speed, t0_ns=go.t0_wall, spin_ns=spin_for(rt, len(self.plan.nodes) + 1))
        spec = self.host.spec
        deadline = to_ns(rt.deadline) if rt.deadline is not None else spec.period_ns
        stats = StepStats(spec.period_ns, int(deadline / rt.speed))
        error = None
        try:
            for t, _ in Schedule([(self.name, spec.period_ns, spec.offset_ns)], self.plan.end_ns):
                late = pacer.wait_until(t)
                if rt.overrun == "skip" and late > stats.deadline_ns:
                    stats.skipped += 1
                    continue
                started = time.monotonic_ns()
                self._drain()
                self.host.prepare(t, None)
                self.host.step(t)
                stats.add(started - pacer.wall_of(t), time.monotonic_ns() - started)
        except NodeError as exc:
            error = str(exc)
        self.host.stop()
        self._ack("done", self.plan.end_ns, error=error, stats=stats.summary())

    def close(self) -> None:
        self._token.undeclare()


def main(args) -> int:
    plan, out_dir = load_plan(args.plan)
    cfg = BusConfig(mode="client", listen=[], connect=args.connect)
    with open_session(cfg) as session:
        try:
            worker = Worker(plan, args.name, out_dir, session)
        except NodeError as exc:
            session.put(keys.control_key(plan.run_id, "ack", args.name),
                        protocol.encode(protocol.Ack(node=args.name, op="setup", error=str(exc))))
            print(f"hil node {args.name}: {exc}", file=sys.stderr)
            time.sleep(0.2)  # let the put leave before the session closes (framework code, not node code)
            return 3
        try:
            worker.serve()
        finally:
            worker.close()
    return 0
