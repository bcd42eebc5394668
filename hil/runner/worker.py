"""``hil node run``: host one node of a run in this process, stepped by the runner over Zenoh.

In virtual time the node steps when granted, once it holds the samples the grant names; in real time it
paces itself on the monotonic clock from the start time the runner sends.
"""

from __future__ import annotations

import collections
import json
import os
import queue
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
    """One node of this process: its inputs, outputs, grants and acknowledgements."""

    def __init__(self, plan: Plan, name: str, out_dir: str | None, session: zenoh.Session, grants: "queue.Queue"):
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
        self._grants = session.declare_subscriber(keys.control_key(self.run_id, "step", name),
                                                  lambda smp: grants.put((self, protocol.decode_grant(smp.payload.to_bytes()))))
        self._acks = session.declare_publisher(keys.control_key(self.run_id, "ack", name), congestion_control=zenoh.CongestionControl.BLOCK)
        self._manifest = session.declare_queryable(keys.control_key(self.run_id, "manifest", name), self._on_manifest)
        # Declared last: once the runner sees this token, every subscription above is known to it.
        self._token = session.liveliness().declare_token(keys.control_key(self.run_id, "alive", name))

    def _declare_output(self, pname, port) -> None:
        # Not `express`: an express put writes synchronously, ~300 µs after the process slept (measured);
        # a plain put hands the sample to Zenoh's sender (~5 µs) and arrives as fast.
        pub = self.session.declare_publisher(keys.data_key(self.run_id, self.name, pname),
                                             congestion_control=zenoh.CongestionControl.BLOCK)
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

    def handle(self, grant: protocol.Grant) -> bool:
        """Carry out one grant (virtual time, or the start of real time); True once the node is done."""
        if grant.op in ("stop", "abort"):
            self.host.stop()
            self._ack(grant.op, grant.t)
            return True
        try:
            if grant.op == "start":
                self.host.start(grant.t)
            elif grant.op == "step":
                self._wait_inputs(grant)
                self.host.prepare(grant.t, grant.others)
                self.host.step(grant.t)
            self._ack(grant.op, grant.t)
        except StallError as exc:
            self._ack(grant.op, grant.t, error=str(exc), stall=True)
        except NodeError as exc:
            traceback.print_exc()
            self._ack(grant.op, grant.t, error=str(exc))
        return False

    def close(self) -> None:
        self._token.undeclare()


def serve(workers: list[Worker], grants: "queue.Queue", plan: Plan) -> None:
    """Carry out grants until every node of this process is done. In real time, once every node has
    started and the runner says go, pace them all on one schedule."""
    live = set(workers)
    while live:
        worker, grant = grants.get()
        if grant.op == "go":
            run_realtime(workers, grant, plan)
            return
        if worker.handle(grant):
            live.discard(worker)


def run_realtime(workers: list[Worker], go: protocol.Grant, plan: Plan) -> None:
    """Pace this process's nodes from the runner's start time to the end of the run."""
    rt = plan.scenario.realtime
    processes = len({n.process for n in plan.nodes}) + 1
    pacer = Pacer(rt.speed, t0_ns=go.t0_wall, spin_ns=spin_for(rt, processes))
    stats = []
    for w in workers:
        deadline = to_ns(rt.deadline) if rt.deadline is not None else w.host.spec.period_ns
        stats.append(StepStats(w.host.spec.period_ns, int(deadline / rt.speed)))
    errors: dict[Worker, str] = {}
    entries = [(w.name, w.host.spec.period_ns, w.host.spec.offset_ns) for w in workers]
    for t, due in Schedule(entries, plan.end_ns):
        late = pacer.wait_until(t)
        for i in due:
            w, st = workers[i], stats[i]
            if w in errors:
                continue
            if rt.overrun == "skip" and late > st.deadline_ns:
                st.skipped += 1
                continue
            started = time.monotonic_ns()
            try:
                w._drain()
                w.host.prepare(t, None)
                w.host.step(t)
            except NodeError as exc:
                errors[w] = str(exc)
            st.add(started - pacer.wall_of(t), time.monotonic_ns() - started)
    for w, st in zip(workers, stats):
        w.host.stop()
        w._ack("done", plan.end_ns, error=errors.get(w), stats=st.summary())


def main(args) -> int:
    plan, out_dir = load_plan(args.plan)
    cfg = BusConfig(mode="client", listen=[], connect=args.connect)
    grants: queue.Queue = queue.Queue()
    with open_session(cfg) as session:
        workers = []
        try:
            for name in args.name:
                workers.append(Worker(plan, name, out_dir, session, grants))
        except NodeError as exc:
            failed = args.name[len(workers)]
            session.put(keys.control_key(plan.run_id, "ack", failed),
                        protocol.encode(protocol.Ack(node=failed, op="setup", error=str(exc))))
            print(f"hil node {failed}: {exc}", file=sys.stderr)
            time.sleep(0.2)  # let the put leave before the session closes (framework code, not node code)
            return 3
        try:
            if os.environ.get("HIL_PROFILE"):  # developer aid: profile this node process
                import cProfile

                cProfile.runctx("serve(workers, grants, plan)", globals(), locals(),
                                f"{os.environ['HIL_PROFILE']}.{'_'.join(args.name)}.prof")
            else:
                serve(workers, grants, plan)
        finally:
            for w in workers:
                w.close()
    return 0
