"""Run each node in its own process (``hil node run``), coordinated over Zenoh.

The runner's session is a router on a loopback port; node processes are its clients, so every
subscription is known to the router before time starts. The timeline runs here. In virtual time the
runner grants steps and waits for acknowledgements (see ``protocol``); in real time it sends a start time
and each node paces itself.
"""

from __future__ import annotations

import collections
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from typing import Any

import zenoh

from hil.bus import keys
from hil.bus.header import Header
from hil.bus.session import BusConfig, free_tcp_endpoint, make_config
from hil.node import NodeError, StallError
from hil.record.writer import Recorder
from hil.runner import protocol
from hil.runner.inproc import TimelineHost
from hil.runner.plan import Plan, check_wiring
from hil.scenario.loader import TIMELINE
from hil.time.schedule import Schedule
from hil.time.duration import format_ns

READY_TIMEOUT_S = 60.0


class ProcsExecutor:
    def __init__(self, plan: Plan, recorder: Recorder | None, out_dir: str | None):
        self.plan, self.recorder, self.out_dir = plan, recorder, out_dir
        self.progress = None
        self.steps = 0
        self.stats: dict[str, Any] = {}
        self.procs: dict[str, subprocess.Popen] = {}
        listen = plan.scenario.bus.listen
        # Loopback unless the scenario listens elsewhere (a node on another machine must reach the router).
        self.endpoint = listen[0] if listen and not listen[0].endswith(":0") else free_tcp_endpoint()
        bus = plan.scenario.bus
        self.session = zenoh.open(make_config(BusConfig(mode="router", listen=[self.endpoint], extra=bus.extra)))
        self._acks: collections.deque = collections.deque()
        self._status: dict[str, str] = {}
        self._samples: collections.deque = collections.deque()
        self._event = threading.Condition()
        self.last_seq: dict[str, int] = {}  # topic -> last sequence acknowledged by its node
        self.received: dict[str, int] = {}  # topic -> last sequence the recorder holds
        self.schemas: dict[str, str] = {}
        self.manifest: dict[str, dict[str, Any]] = {}  # node -> its ports, as it declared them
        self.units: dict[str, str] = {}
        self.sent: dict[str, dict[str, int]] = {}
        self.alive: set[str] = set()
        self._want_data = False
        self._recorded: dict[str, bool] = {}
        self._joined: set[str] = set()  # nodes seen alive once the run started: losing one is a fault
        self._logs: dict[str, Any] = {}
        self._plan_dir = "."
        self.timeline: TimelineHost | None = None  # built in build(), like the publishers below
        self._grant_pubs: dict[str, Any] = {}
        self._process_of: dict[str, str] = {}  # node -> the process (group) hosting it

    # -- plumbing ---------------------------------------------------------------------------------
    def _notify(self) -> None:
        with self._event:
            self._event.notify_all()

    def _on_ack(self, sample) -> None:
        self._acks.append(protocol.decode_ack(sample.payload.to_bytes()))
        self._notify()

    def _on_status(self, sample) -> None:
        st = protocol.decode_status(sample.payload.to_bytes())
        self._status[st.node] = st.waiting

    def _on_data(self, sample) -> None:
        self._samples.append((str(sample.key_expr), Header.unpack(sample.attachment.to_bytes()), sample.payload.to_bytes()))
        if self._want_data:  # wake the main thread only when it waits for samples, not on every one
            self._notify()

    def _on_alive(self, sample) -> None:
        node = str(sample.key_expr).rsplit("/", 1)[-1]
        if sample.kind == zenoh.SampleKind.PUT:
            self.alive.add(node)
        else:
            self.alive.discard(node)
        self._notify()

    def _wait(self, what, done, timeout_s: float, describe) -> None:
        """Wait until ``done()``; a node process that dies or stays silent ends the run with its name."""
        deadline = time.monotonic() + timeout_s
        with self._event:  # checked under the lock the callbacks notify with, so no wake-up is lost
            while not done():
                for name, proc in self.procs.items():
                    if proc.poll() is not None:
                        raise NodeError(f"node process {name!r} exited with code {proc.returncode} while {what}"
                                        f"{self._log_tail(name)}")
                if time.monotonic() > deadline:
                    raise StallError(describe())
                self._event.wait(0.05)

    def _log_tail(self, name: str) -> str:
        path = os.path.join(self._plan_dir, "logs", f"{name}.log")
        try:
            with open(path) as f:
                lines = [line for line in f.read().splitlines() if line.strip()][-5:]
            return (":\n    " + "\n    ".join(lines)) if lines else ""
        except OSError:
            return ""

    # -- building ---------------------------------------------------------------------------------
    def build(self) -> None:
        plan, s = self.plan, self.session
        run = plan.run_id
        self._subs = [
            s.declare_subscriber(keys.control_key(run, "ack", "*"), self._on_ack),
            s.declare_subscriber(keys.control_key(run, "status", "*"), self._on_status),
            # Real time: samples queue in a channel the pacing loop drains (no thread hand-off per sample).
            s.declare_subscriber(keys.run_data(run), self._on_data) if plan.clock == "virtual"
            else s.declare_subscriber(keys.run_data(run), zenoh.handlers.FifoChannel(1 << 16)),
            s.liveliness().declare_subscriber(keys.control_key(run, "alive", "*"), self._on_alive, history=True),
        ]
        self.timeline = TimelineHost(plan)
        self.timeline.setup()
        for pname, port in self.timeline.node.outputs.items():
            pub = s.declare_publisher(keys.data_key(run, TIMELINE, pname), congestion_control=zenoh.CongestionControl.BLOCK)
            port._sink = lambda p, header, payload, pub=pub: pub.put(payload, attachment=header.pack())
            self.schemas[f"{TIMELINE}/{pname}"] = "hil.Scalar"
            self.units[f"{TIMELINE}/{pname}"] = port.unit
        for n in plan.nodes:
            self._grant_pubs[n.name] = s.declare_publisher(keys.control_key(run, "step", n.name),
                                                           congestion_control=zenoh.CongestionControl.BLOCK)
        self._spawn()
        names = [n.name for n in plan.nodes]
        ready_s = READY_TIMEOUT_S * (5 if any(n.external for n in plan.nodes) else 1)
        self._wait("starting", lambda: self._setup_error() or all(n in self.alive for n in names), ready_s,
                   lambda: f"node processes did not come up within {ready_s:g} s: "
                           f"{', '.join(n for n in names if n not in self.alive)}")
        if (err := self._setup_error()):
            raise NodeError(err)
        self._manifests()
        check_wiring(self.plan, {TIMELINE: self.timeline.node.manifest(), **self.manifest})
        self._joined = set(names)

    def _setup_error(self) -> str | None:
        for ack in list(self._acks):
            if ack.op == "setup" and ack.error:
                return ack.error
        return None

    def _spawn(self) -> None:
        plan = self.plan
        plan_dir = self._plan_dir = self.out_dir or os.path.join(tempfile.gettempdir(), f"hil-{plan.run_id}")
        os.makedirs(os.path.join(plan_dir, "logs"), exist_ok=True)
        plan_file = os.path.abspath(os.path.join(plan_dir, "plan.json"))
        with open(plan_file, "w") as f:
            json.dump({"document": plan.loaded.document, "file": plan.loaded.file, "base_dir": plan.loaded.base_dir,
                       "run_id": plan.run_id, "seed": plan.seed, "clock": plan.clock, "layout": plan.layout,
                       "out_dir": self.out_dir}, f)
        for n in plan.nodes:
            if n.external:
                print(f"hil: waiting for external node {n.name!r}; on its machine run:\n"
                      f"  hil node run --plan {plan_file} --name {n.name} --connect {self.endpoint}", file=sys.stderr)
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([os.getcwd(), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        groups: dict[str, list[str]] = {}
        for n in plan.nodes:
            if not n.external:
                groups.setdefault(n.process, []).append(n.name)
        for group, members in groups.items():
            log = open(os.path.join(plan_dir, "logs", f"{group}.log"), "w")
            self._logs[group] = log
            names = [arg for name in members for arg in ("--name", name)]
            self.procs[group] = subprocess.Popen(
                [sys.executable, "-m", "hil.cli", "node", "run", "--plan", plan_file, *names,
                 "--connect", self.endpoint], stdout=log, stderr=subprocess.STDOUT, env=env)
            for name in members:
                self._process_of[name] = group

    def _manifests(self) -> None:
        for n in self.plan.nodes:
            replies = list(self.session.get(keys.control_key(self.plan.run_id, "manifest", n.name), timeout=10.0))
            ok = [r.ok for r in replies if r.ok is not None]
            if not ok:
                raise NodeError(f"node {n.name!r} did not describe its ports")
            manifest = self.manifest[n.name] = json.loads(ok[0].payload.to_bytes())
            for pname, port in manifest["outputs"].items():
                topic = f"{n.name}/{pname}"
                self.schemas[topic], self.units[topic] = port["schema"], port["unit"]
        if self.recorder is not None:
            for topic, unit in self.units.items():
                self.recorder.declare(topic, unit)

    # -- running ----------------------------------------------------------------------------------
    def _collect(self) -> dict[str, protocol.Ack]:
        acks = {}
        while self._acks:
            ack = self._acks.popleft()
            acks[ack.node] = ack
            for port, (schema, unit) in ack.ports.items():
                topic = f"{ack.node}/{port}"
                self.schemas[topic], self.units[topic] = schema, unit
                if self.recorder is not None:
                    self.recorder.declare(topic, unit)
            for port, seq in ack.seqs.items():
                self.last_seq[f"{ack.node}/{port}"] = seq
            self.sent[ack.node] = ack.sent
        return acks

    def _record(self) -> None:
        fifo = self._subs[2] if self.plan.clock == "realtime" else None
        while fifo is not None and (sample := fifo.try_recv()) is not None:
            self._samples.append((str(sample.key_expr), Header.unpack(sample.attachment.to_bytes()), sample.payload.to_bytes()))
        while self._samples:
            key, header, payload = self._samples.popleft()
            _, node, port = keys.split_data_key(key)
            topic = f"{node}/{port}"
            if header.seq > self.received.get(topic, 0):
                self.received[topic] = header.seq
            if self.recorder is not None:
                keep = self._recorded.get(topic)
                if keep is None:
                    keep = self._recorded[topic] = self.plan.records(topic)
                if keep:
                    self.recorder.add(topic, self.schemas.get(topic) or "hil.Log", header, payload)

    def _recorded_all(self) -> bool:
        self._record()
        done = all(self.received.get(t, 0) >= s for t, s in self.last_seq.items())
        self._want_data = not done
        return done

    def _round(self, op: str, t: int, names: list[str], grants: dict[str, protocol.Grant] | None = None) -> None:
        pending = set(names)
        for name in names:
            g = grants[name] if grants else protocol.Grant(op=op, t=t)
            self._grant_pubs[name].put(protocol.encode(g))

        def done() -> bool:
            for name, ack in self._collect().items():
                if ack.error:
                    cls = StallError if ack.stall else NodeError
                    raise cls(ack.error)
                if ack.t == t and ack.op == op:
                    pending.discard(name)
            return not pending

        def describe() -> str:
            name = sorted(pending)[0]
            waiting = self._status.get(name)
            return (f"node {name!r} stalled at step t={t / 1e9:.6f} s ({op}): no answer within "
                    f"{self.plan.scenario.stall_timeout:g} s" + (f"; it is waiting for {waiting}" if waiting else ""))

        self._wait(f"at t={format_ns(t)}", done, self.plan.scenario.stall_timeout, describe)

    def run(self) -> None:
        plan = self.plan
        names = [n.name for n in plan.nodes]
        self.timeline.start(0)
        self._round("start", 0, names)
        if plan.clock == "realtime":
            self._run_realtime(names)
        else:
            self._run_virtual()
        self._wait("recording", self._recorded_all, 10.0, lambda: "the recorder is missing samples")
        self._finish(names, "stop")

    def _run_virtual(self) -> None:
        plan = self.plan
        hosts = [self.timeline] + [plan.node(n.name) for n in plan.nodes]
        entries = [(TIMELINE, plan.timeline_period_ns, 0)] + [(n.name, n.period_ns, n.offset_ns) for n in plan.nodes]
        feeds: dict[str, list[tuple[str, str]]] = {}
        for src, dst_node, dst_port, _, _ in plan.links:
            feeds.setdefault(dst_node, []).append((dst_port, src))
        devices = {n.name: n.devices for n in plan.nodes}
        last_report = 0
        for t, due in Schedule(entries, plan.end_ns):
            totals: dict[str, int] = {}
            for sent in self.sent.values():
                for dev, k in sent.items():
                    totals[dev] = totals.get(dev, 0) + k
            remote = []
            grants = {}
            for i in due:
                if i == 0:
                    self.timeline.prepare(t, None)
                    self.timeline.step(t)
                    for pname, port in self.timeline.node.outputs.items():
                        self.last_seq[f"{TIMELINE}/{pname}"] = port.seq
                    continue
                name = entries[i][0]
                expect = {port: self.last_seq.get(src, 0) for port, src in feeds.get(name, [])}
                own = self.sent.get(name, {})
                others = {d: totals.get(d, 0) - own.get(d, 0) for d in devices[name]}
                grants[name] = protocol.Grant(op="step", t=t, expect=expect, others=others)
                remote.append(name)
            if remote:
                self._round("step", t, remote, grants)
            self.steps += 1
            if self.recorder is not None:
                self._wait("recording", self._recorded_all, self.plan.scenario.stall_timeout,
                           lambda: f"samples of t={format_ns(t)} did not reach the recorder")
                self.recorder.flush(t)
            if self.progress is not None and t - last_report >= 100_000_000:
                last_report = t
                self.progress(t)

    def _run_realtime(self, names: list[str]) -> None:
        from hil.time.realtime import Pacer, spin_for

        plan = self.plan
        t0 = time.monotonic_ns() + 200_000_000
        for name in names:
            self._grant_pubs[name].put(protocol.encode(protocol.Grant(op="go", t0_wall=t0)))
        processes = len({n.process for n in plan.nodes}) + 1
        pacer = Pacer(plan.scenario.realtime.speed, t0_ns=t0, spin_ns=spin_for(plan.scenario.realtime, processes))
        done: dict[str, protocol.Ack] = {}
        for t, _ in Schedule([(TIMELINE, plan.timeline_period_ns, 0)], plan.end_ns):
            pacer.wait_until(t)
            self.timeline.prepare(t, None)
            self.timeline.step(t)
            self._record()
            if self.recorder is not None:
                self.recorder.flush(t - 50_000_000)  # real time: samples may come a little late
            self.steps += 1
            if self.progress is not None and t % 100_000_000 == 0:
                self.progress(t)
        def finished() -> bool:
            for name, ack in self._collect().items():
                if ack.op == "done":
                    done[name] = ack
                    if ack.error:
                        raise NodeError(ack.error)
            return len(done) == len(names)
        self._wait("finishing", finished, 10.0, lambda: f"nodes did not finish: {', '.join(n for n in names if n not in done)}")
        self.stats = {name: _Summary(ack.stats or {}) for name, ack in done.items()}
        # Real time has no exact completeness: take what arrived.
        self.last_seq = {t: s for t, s in self.last_seq.items() if t.startswith(TIMELINE + "/")}

    def _finish(self, names: list[str], op: str) -> None:
        for name in names:
            proc = self.procs.get(self._process_of.get(name, ""))
            if proc is None or proc.poll() is None:  # an external node has no process of ours
                self._grant_pubs[name].put(protocol.encode(protocol.Grant(op=op)))
        deadline = time.monotonic() + 10.0
        for proc in self.procs.values():
            try:
                proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()

    def close(self) -> None:
        if self.timeline is not None:
            self.timeline.stop()
        for name in self._grant_pubs:
            proc = self.procs.get(self._process_of.get(name, ""))
            if proc is None or proc.poll() is None:
                try:
                    self._grant_pubs[name].put(protocol.encode(protocol.Grant(op="abort")))
                except Exception:
                    pass
        for proc in self.procs.values():
            try:
                proc.wait(5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for log in self._logs.values():
            log.close()
        self.session.close()


class _Summary:
    """Adapts a node process's statistics to the executor's ``stats`` interface."""

    def __init__(self, summary: dict[str, float]):
        self._summary = summary

    def summary(self) -> dict[str, float]:
        return self._summary
