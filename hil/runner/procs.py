"""The procs layout: nodes in their own processes (``hil node run``), each running the engine over its
nodes, kept in lockstep over Zenoh by ``hil.engine.leader`` and ``hil.engine.follower`` with no central round per step.

The runner's session is a router on a loopback port (or the scenario's ``bus.listen``); node processes are
its clients. The runner hosts the timeline and the recorder, spawns one process per process group (a
node's ``process:``, default its own name), waits until every node process is up, says go, and at the end
stop. A node process that dies, or a run that stalls, ends the run with the node named.

Every process of the run presents the run's secret (``hil.bus.auth``), made here and handed over in an
owner-only file beside the plan (``--secret``); the router refuses sessions without it, and the frames
carry its tag. The scenario's transport settings (TLS, mTLS, user/password, access control) apply to every
process, ``hil node run`` on another host included.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from functools import partial
from typing import Any, Callable

import zenoh

from hil.bus import keys
from hil.bus.auth import SECRET_FILE, RunSecret
from hil.bus.session import ONE_THREAD, free_endpoint, make_config, process_bus, token_alive, zenoh_runtime
from hil.engine import direct, sockets
from hil.engine.clock import PacedClock, VirtualClock
from hil.engine.host import NodeHost
from hil.engine.loop import Engine
from hil.engine.follower import ZenohFollower
from hil.engine.leader import ZenohLeader
from hil.engine.remote import RunAborted, RunLost
from hil.engine.watchdog import Watchdog
from hil.node import NodeError, StallError
from hil.runner.launch import START_ENV, Forked, die_with, node_argv, start_method
from hil.scenario.errors import ScenarioError
from hil.scenario.loader import TIMELINE, validate
from hil.scenario.plan import RUNNER, Plan, make_plan
from hil.time.realtime import epoch_to_monotonic, monotonic_to_epoch

READY_TIMEOUT_S = 60.0
#: How often the runner looks at its node processes' exit codes while the run goes (one system call each).
ALIVE_EVERY_S = 0.005
#: Node processes exit within this long of the runner's stop (their nodes' stop() included).
STOP_TIMEOUT_S = 10.0
#: After an abort, how long each step (abort, SIGTERM, SIGKILL) waits for node processes to exit.
ABORT_WAIT_S = 2.0
#: The runner's pid, handed to node processes: they die with it (``_die_with_runner``).
PARENT_ENV = "HIL_RUNNER_PID"
#: Real time: the start lies this far ahead of go, so every process is waiting when it comes.
REALTIME_LEAD_NS = 200_000_000


def link_lease_s(plan: Plan) -> float | None:
    """The lease every process of a run with nodes on other hosts (``external``) announces: half the stall
    timeout (at most Zenoh's 10 s), so that a host whose link goes silent (a cable out, a veth down: nothing
    is closed) leaves the bus, and is named as a lost process, before the run would call it a stall. On one
    host no link goes silent (a frozen process stays a stall, named with its step): Zenoh's default."""
    return min(10.0, plan.system.stall_timeout_s / 2) if plan.external else None  # (process_bus: ≥ 2 s)


def _clock(plan: Plan, hosts: list[NodeHost], t0_wall: int, idle=None):
    if plan.system.virtual:
        return VirtualClock()
    processes = len(plan.system.processes())
    return PacedClock(plan.system.pacing, {h.name: h.member.period_ns for h in hosts}, t0_ns=t0_wall,
                      processes=processes, idle=idle, end_ns=plan.system.end_ns)


class ProcsExecutor:
    """The runner's side: spawn, watch, record, and run the timeline on the engine."""

    def __init__(self, plan: Plan, recorder: Any, out_dir: str | None, progress: Callable[[int], None] | None = None):
        self.plan, self.recorder, self.out_dir, self.progress = plan, recorder, out_dir, progress
        self.procs: dict[str, subprocess.Popen | Forked] = {}
        self._logs: dict[str, Any] = {}
        self._plan_dir = "."
        self.engine: Engine | None = None
        self.transport: ZenohLeader | None = None
        self.alive: set[str] = set()
        self._up: set[str] = set()  # process groups that came up (lost if they leave before the end)
        self._token_seen = threading.Event()
        self._next_alive = 0.0  # (monotonic s) ``_check_alive`` looks at the exit codes again
        bus = plan.scenario.bus
        # Loopback unless the scenario listens elsewhere (a node on another machine must reach the router).
        self.endpoint = free_endpoint(bus.listen[0] if bus.listen else "tcp/127.0.0.1:0")
        # The node processes linked to each other, not only through this router (``hil.engine.direct``).
        self.links = (direct.endpoints(plan.system, list(self._groups()))
                      if direct.usable(self.endpoint, bus.connect, bus.extra, plan.external) else {})
        # ... or their frames over Unix-domain sockets (``hil.engine.sockets``): a path for each, in a private directory.
        self._socket_dir, self.socket_paths = (sockets.paths(RUNNER, list(self._groups()))
                                               if sockets.usable(self.endpoint, bus.connect, bus.extra, plan.external)
                                               else ("", {}))
        self._acceptor: sockets.Acceptor | None = None
        self._plan_dir = out_dir or os.path.join(tempfile.gettempdir(), f"hil-{plan.run_id}")
        os.makedirs(os.path.join(self._plan_dir, "logs"), exist_ok=True)
        self.secret, self.secret_file = RunSecret.new(), os.path.abspath(os.path.join(self._plan_dir, SECRET_FILE))
        self.secret.write(self.secret_file)
        self.plan_file = os.path.abspath(os.path.join(self._plan_dir, "plan.json"))
        # Forked before Zenoh starts here (``hil.runner.launch``); each waits until the router is up.
        self._forked = self._fork_nodes()
        try:
            if self.socket_paths:  # (after the fork: no node process holds the runner's listening socket)
                self._acceptor = sockets.Acceptor(plan.system, self.socket_paths[RUNNER], self.secret.signer(),
                                                  list(self._groups()))
            # The router on one Zenoh thread (when this process starts Zenoh here, as `hil run` does): the frames go
            # to a FIFO (``ZenohLeader``) and the callbacks to Python threads, so no Python runs on it.
            with zenoh_runtime(ONE_THREAD):
                self.session = zenoh.open(make_config(process_bus(bus, self.secret, mode="router", listen=[self.endpoint],
                                                                  connect=bus.connect, to_runner=False,
                                                                  dictionary_file=self.secret_file,
                                                                  lease_s=link_lease_s(plan))))
        except BaseException:
            for child in self._forked.values():
                child.abandon()
                child.wait()
            self._close_sockets()
            raise

    @property
    def steps(self) -> int:
        return self.engine.steps if self.engine is not None else 0

    @property
    def stats(self) -> dict[str, dict[str, float]]:
        """Real-time statistics of every node, as its process reported them."""
        peers = self.transport.peers.values() if self.transport is not None else ()
        return {p.member.name: p.done.stats for p in peers if p.done is not None and p.done.stats}

    @property
    def realtime(self) -> dict[str, dict[str, list[str]]]:
        """Process -> the OS settings it asked for and got (``Engine.realtime_report``), as each reported them."""
        out = {"runner": self.engine.realtime_report()} if self.engine is not None else {}
        peers = self.transport.peers.values() if self.transport is not None else ()
        out.update({p.member.process: p.done.realtime for p in peers if p.done is not None and p.done.realtime})
        return {k: v for k, v in out.items() if v}

    @property
    def dropped(self) -> dict[str, int]:
        """Frames from the bus that no process of the run took (reason -> count)."""
        return self.transport.all_dropped() if self.transport is not None else {}

    @property
    def lead_ns(self) -> int:
        """Virtual time: the furthest a node process got ahead (simulated) of what was recorded."""
        return self.transport.lead_ns if self.transport is not None else 0

    @property
    def sim_ns(self) -> int:
        """The simulated time the run reached: the runner's timeline, or less when a node process got less far
        (a node that failed at start acknowledged no step: the run simulated nothing)."""
        reached = self.engine.t_ns if self.engine is not None else 0
        peers = self.transport.peers.values() if self.transport is not None else ()
        for p in peers:
            if p.error is not None:  # (it acknowledged nothing when it failed at start)
                reached = min(reached, p.acked if p.acked is not None else 0)
            elif p.done is None and p.acked is not None:  # (in real time nobody acknowledges steps)
                reached = min(reached, p.acked)
        return reached

    def _check_alive(self) -> None:
        # (called every tick and every look of a wait: the exit codes at most every ALIVE_EVERY_S)
        now = time.monotonic()
        if now < self._next_alive and self._up <= self.alive:
            return
        self._next_alive = now + ALIVE_EVERY_S
        for name, proc in self.procs.items():
            if proc.poll() is not None:
                raise NodeError(f"node process {name!r} exited with code {proc.returncode}{self._log_tail(name)}")
        for name in sorted(self._up - self.alive):
            if token_alive(self.session, keys.control_key(self.plan.run_id, "alive", name)):
                self.alive.add(name)  # retracted on one route, alive on another
                continue
            self._lost(name)

    def _lost(self, name: str, how: str = "its session left the bus (the process died or froze, or the link to it "
                                          "or the router went down)") -> None:
        """Raise for node process ``name``, lost: its exit code and log if it is exiting, else ``how``."""
        proc = self.procs.get(name)
        if proc is not None:  # it may be exiting: then its exit code and log say more
            try:
                proc.wait(2.0)
            except subprocess.TimeoutExpired:
                pass
            else:
                raise NodeError(f"node process {name!r} exited with code {proc.returncode}{self._log_tail(name)}")
        nodes = ", ".join(self.plan.system.processes().get(name, [name]))
        raise NodeError(f"lost node process {name!r} (nodes {nodes}): {how}")

    def _log_tail(self, name: str) -> str:
        try:
            with open(os.path.join(self._plan_dir, "logs", f"{name}.log")) as f:
                lines = [line for line in f.read().splitlines() if line.strip()][-5:]
            return (":\n    " + "\n    ".join(lines)) if lines else ""
        except OSError:
            return ""

    def build(self) -> None:
        plan, system = self.plan, self.plan.system
        timeline = NodeHost(system.member(TIMELINE), system.stall_timeout_s)
        timeline.setup()
        frame_sockets = sockets.FrameSockets() if self._acceptor is not None else None
        self.transport = ZenohLeader(system, self.session, [TIMELINE], recorder=self.recorder, records=plan.records,
                                     alive=self._check_alive, schemas=plan.schemas(), signer=self.secret.signer(),
                                     sockets=frame_sockets, lost=partial(self._lost, how="its socket to the runner "
                                                                         "closed before its end (the process died)"))
        self.transport.wire([timeline])
        self._token_sub = self.session.liveliness().declare_subscriber(
            keys.control_key(plan.run_id, "alive", "*"), self._on_alive, history=True)
        self.engine = Engine(system, [timeline], transport=self.transport, progress=self.progress)
        self._spawn()
        groups = [g for g in system.processes() if g != RUNNER]
        ready_s = READY_TIMEOUT_S * (5 if plan.external else 1)
        deadline = time.monotonic() + ready_s
        acceptor = self._acceptor
        while not all(g in self.alive for g in groups) or (acceptor is not None and acceptor.waiting):
            self._check_alive()
            if acceptor is not None:
                acceptor.accept(frame_sockets)
            if time.monotonic() > deadline:
                missing = ", ".join(g for g in groups if g not in self.alive or acceptor is not None and g in acceptor.waiting)
                raise StallError(f"node processes did not come up within {ready_s:g} s: {missing}")
            # (woken by the next token: the last one is not waited for; a socket's connection is polled)
            self._token_seen.wait(0.001 if acceptor is not None and acceptor.waiting else 0.01)
            self._token_seen.clear()
        # Every process is connected (a token comes after its sockets): the paths are no longer needed, and
        # a connected socket outlives its path, so a runner killed from here on leaves no directory behind.
        self._close_sockets()

    def _on_alive(self, sample) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        if sample.kind == zenoh.SampleKind.PUT:
            self.alive.add(name)
            self._up.add(name)
            self._token_seen.set()
        else:
            self.alive.discard(name)

    def _groups(self) -> dict[str, list[str]]:
        """Process group -> its nodes, for the node processes this runner starts (not the runner's own, not
        those run by hand on another machine)."""
        plan = self.plan
        return {group: members for group, members in plan.system.processes().items()
                if group != RUNNER and not any(n in plan.external for n in members)}

    def _node_args(self, members: list[str]) -> argparse.Namespace:
        return argparse.Namespace(action="run", plan=self.plan_file, secret=self.secret_file, name=list(members),
                                  connect=[self.endpoint])

    def _node_env(self) -> dict[str, str]:
        env = dict(os.environ)
        env[PARENT_ENV] = str(os.getpid())
        env["PYTHONPATH"] = os.pathsep.join([os.getcwd(), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        return env

    def _fork_nodes(self) -> dict[str, Forked]:
        """The node processes forked now (none when they start as fresh interpreters), held until ``_spawn``."""
        try:
            method = start_method()
        except ValueError as exc:
            raise ScenarioError(str(exc), file=START_ENV) from None
        if method != "fork":
            return {}
        env, logs = self._node_env(), os.path.join(self._plan_dir, "logs")
        forked: dict[str, Forked] = {}
        try:
            for group, members in self._groups().items():
                forked[group] = Forked(self._node_args(members), env, os.path.join(logs, f"{group}.log"), node_main)
        except BaseException:
            for child in forked.values():
                child.abandon()
                child.wait()
            raise
        return forked

    def _spawn(self) -> None:
        plan = self.plan
        plan_dir, plan_file = self._plan_dir, self.plan_file
        # Written whole, then renamed into place: whoever reads it (a node process, a person copying it to
        # another host) never sees half a plan.
        with open(plan_file + ".part", "w") as f:
            json.dump({"document": plan.loaded.document, "file": plan.loaded.file, "base_dir": plan.loaded.base_dir,
                       "run_id": plan.run_id, "seed": plan.seed, "clock": plan.clock, "layout": plan.layout,
                       "out_dir": self.out_dir, "endpoint": self.endpoint, "links": self.links,
                       "sockets": self.socket_paths,
                       "devices": {name: d.settings for name, d in plan.devices.items()},
                       # every node's ports and devices as validation declared them: a node process
                       # declares (sets up) only the nodes it hosts, once
                       "manifests": plan.loaded.manifests}, f)
        os.replace(plan_file + ".part", plan_file)
        for group, members in plan.system.processes().items():
            if group == RUNNER or group in self._groups():
                continue
            names = [arg for name in members for arg in ("--name", name)]
            connect = (plan.scenario.bus.connect or [self.endpoint])[0]
            print(f"hil: waiting for external node(s) {', '.join(members)}; copy {plan_file} and {self.secret_file} "
                  f"(the run's secret: keep it private) to their machine and run:\n"
                  f"  hil node run --plan {plan_file} --secret {self.secret_file} {' '.join(names)} --connect {connect}",
                  file=sys.stderr)
        env = None
        for group, members in self._groups().items():
            if group in self._forked:
                self.procs[group] = self._forked[group]
                self._forked[group].release()
                continue
            env = env or self._node_env()
            args = self._node_args(members)  # (the same arguments a forked one gets)
            log = self._logs[group] = open(os.path.join(plan_dir, "logs", f"{group}.log"), "w")
            self.procs[group] = subprocess.Popen([sys.executable, "-m", "hil.cli", *node_argv(args)], stdout=log,
                                                 stderr=subprocess.STDOUT, env=env)

    def run(self) -> None:
        t0 = time.monotonic_ns() + REALTIME_LEAD_NS
        self.transport.say("go", t0_wall=monotonic_to_epoch(t0))
        # Real time: the timeline may wait long between its steps; the processes are watched meanwhile.
        self.engine.clock = _clock(self.plan, self.engine.hosts, t0, idle=self.transport.check)
        self.engine.run()
        self.transport.say("stop")
        deadline = time.monotonic() + STOP_TIMEOUT_S
        for name, proc in self.procs.items():
            try:
                code = proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                raise StallError(f"node process {name!r} did not exit within {STOP_TIMEOUT_S:g} s of the "
                                 f"end of the run{self._log_tail(name)}") from None
            if code != 0:  # e.g. a node's stop() failed, after every sample was in
                raise NodeError(f"node process {name!r} exited with code {code} at the end of the run"
                                f"{self._log_tail(name)}")

    def close(self) -> None:
        for group, child in self._forked.items():  # not yet released: it exits without joining
            child.abandon()
            self.procs.setdefault(group, child)
        if self.transport is not None and any(p.poll() is None for p in self.procs.values()):
            try:
                self.transport.say("abort")
            except Exception:
                pass
        # Then SIGTERM (a process still starting has not heard the abort), then SIGKILL: none is left behind.
        for ending in (None, subprocess.Popen.terminate, subprocess.Popen.kill):
            live = [p for p in self.procs.values() if p.poll() is None]
            for proc in live if ending is not None else ():
                ending(proc)
            deadline = time.monotonic() + ABORT_WAIT_S
            for proc in live:
                try:
                    proc.wait(max(0.01, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for log in self._logs.values():
            log.close()
        if self.transport is not None:
            self.transport.close()
        self.session.close()
        self._close_sockets()
        try:  # worthless after the run, but nobody needs to find it
            os.remove(self.secret_file)
        except OSError:
            pass

    def _close_sockets(self) -> None:
        if self._acceptor is not None:
            self._acceptor.close()
        if self._socket_dir:
            shutil.rmtree(self._socket_dir, ignore_errors=True)
            self._socket_dir = None


def load_plan(path: str) -> tuple[Plan, str | None]:
    with open(path) as f:
        spec = json.load(f)
    loaded = validate(spec["document"], file=spec["file"], sweep=False, manifests=spec.get("manifests"))
    loaded.base_dir = spec["base_dir"]
    plan = make_plan(loaded, run_id=spec["run_id"], seed=spec["seed"], clock=spec["clock"], layout=spec["layout"],
                     out_dir=spec.get("out_dir"), devices=spec.get("devices"))
    return plan, spec.get("out_dir")


def _die_with_runner() -> None:
    """A node process the runner spawned dies with it; one started by hand watches its token only."""
    runner = os.environ.pop(PARENT_ENV, None)  # not for this process's own children
    if runner is not None:
        die_with(int(runner))


def _terminate(signum, frame) -> None:
    """SIGTERM (the runner died, or someone stops this process): end as on Ctrl-C, and for certain soon."""
    timer = threading.Timer(STOP_TIMEOUT_S / 2, os._exit, (130,))
    timer.daemon = True
    timer.start()
    raise KeyboardInterrupt("terminated")


def node_main(args) -> int:
    """``hil node run``: host the named nodes of a run in this process, on the engine."""
    _die_with_runner()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    plan, out_dir = load_plan(args.plan)
    names = list(args.name)
    label = f"hil node {' '.join(names)}"
    joined = _join(args, plan, label)
    if isinstance(joined, int):
        return joined
    session, signer, linked, where = joined
    group = plan.system.member(names[0]).process
    with session:  # closed in every ending: a callback subscriber keeps the process alive otherwise
        frame_sockets = _frame_sockets(plan, group, where, signer, label) if group in where else None
        if isinstance(frame_sockets, int):
            return frame_sockets
        # The runner records what the plan says when it writes a recording (its out_dir), else nothing.
        transport = ZenohFollower(plan.system, session, names, signer=signer,
                                  records=plan.records if out_dir is not None else None, sockets=frame_sockets)
        try:
            hosts = _build_hosts(plan.system, names)
            transport.wire(hosts)
        except NodeError as exc:  # the runner sees this process exit and shows the log's tail
            print(f"{label}: {exc}", file=sys.stderr)
            return 3
        except KeyboardInterrupt:
            return 130
        if linked and (code := _reach(session, plan, group, label)):
            return code
        # Declared last: once the runner sees this token, every subscription above is known to the router
        # (and, linked directly, to every process this one exchanges frames with).
        token = session.liveliness().declare_token(keys.control_key(plan.run_id, "alive", group))
        try:
            return _follow(plan, hosts, transport, label, group)
        except KeyboardInterrupt:
            return 130
        finally:
            if transport.dropped:  # into this process's log; the runner reports the run's total
                print(f"{label}: dropped frames from the bus: {dict(transport.dropped)}", file=sys.stderr)
            token.undeclare()
            transport.close()


def _reach(session: zenoh.Session, plan: Plan, group: str, label: str) -> int:
    """Linked directly: wait until every process this one exchanges frames with is reached (0), else 3."""
    reach = direct.Reach(session, plan.system, group)
    missing = reach.wait(timeout_s=READY_TIMEOUT_S)
    if missing:
        print(f"{label}: no direct link to node process(es) {', '.join(missing)} within {READY_TIMEOUT_S:g} s "
              f"(without HIL_NODE_LINKS=direct every process goes through the runner's router)", file=sys.stderr)
        return 3
    return 0


def _frame_sockets(plan: Plan, group: str, where: dict[str, str], signer: Any, label: str) -> Any:
    """This process's frame sockets to the runner and its linked processes (``hil.engine.sockets``), or 3/130."""
    try:
        return sockets.join(plan.system, group, where, signer, READY_TIMEOUT_S)
    except (TimeoutError, OSError) as exc:
        print(f"{label}: no socket link to the run's processes within {READY_TIMEOUT_S:g} s ({exc}; with "
              f"HIL_NODE_LINKS=router the frames go through the runner's router)", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        return 130


def _join(args, plan: Plan, label: str) -> tuple[zenoh.Session, Any, bool, dict[str, str]] | int:
    """This process's Zenoh session in the run, the run's frame signer, whether it links directly to the
    other node processes (``hil.engine.direct``) and the socket paths of the run's processes
    (``hil.engine.sockets``; empty: none), or the exit code why not."""
    with open(args.plan) as f:
        written = json.load(f)
    runner_endpoint = written.get("endpoint")
    secret_file = args.secret or os.path.join(os.path.dirname(os.path.abspath(args.plan)), SECRET_FILE)
    try:
        secret = RunSecret.read(secret_file)
    except (OSError, ValueError) as exc:
        print(f"hil node: cannot read the run's secret ({exc}); pass --secret FILE (the {SECRET_FILE} beside the "
              f"runner's plan)", file=sys.stderr)
        return 2
    # Straight to the runner (always, without a router of the rig's own): show the run's secret to get in.
    to_runner = not plan.scenario.bus.connect or runner_endpoint in args.connect
    links, group = written.get("links") or {}, plan.system.member(args.name[0]).process
    linked = group in links and to_runner
    if linked:  # a peer, linked to the others directly (``hil.engine.direct``)
        bus = process_bus(plan.scenario.bus, secret, mode="peer", listen=[links[group]], to_runner=True,
                          connect=args.connect + direct.connects(plan.system, group, links), dictionary_file=secret_file)
        bus.extra.update(direct.PEER_SETTINGS)
    else:
        bus = process_bus(plan.scenario.bus, secret, mode="client", listen=[], connect=args.connect,
                          to_runner=to_runner, lease_s=link_lease_s(plan))
    try:
        session = zenoh.open(make_config(bus))
    except zenoh.ZError as exc:  # refused (credentials, certificates, access control) or unreachable
        print(f"{label}: cannot join the run at {', '.join(args.connect)}: {exc}", file=sys.stderr)
        return 3
    return session, secret.signer(), linked, (written.get("sockets") or {}) if to_runner else {}


def _build_hosts(system, names: list[str]) -> list[NodeHost]:
    """This process's nodes, built and declared (a node may hang in its constructor or setup too)."""
    hosts: list[NodeHost] = []
    with Watchdog(system.stall_timeout_s) as dog:
        for name in names:
            member = system.member(name)
            host = dog.call(f"node {name!r} in setup", lambda m=member: NodeHost(m, system.stall_timeout_s))
            dog.call(f"node {name!r} in setup", host.setup)
            hosts.append(host)
    return hosts


def _follow(plan: Plan, hosts: list[NodeHost], transport: ZenohFollower, label: str, group: str) -> int:
    """Wait for the runner's go, run the engine over this process's nodes; the exit code."""
    try:
        go = transport.wait_control("go")
    except RunLost as exc:
        print(f"{label}: {exc}", file=sys.stderr)
        return 3
    if go is None or go.op != "go":
        return 0
    engine = Engine(plan.system, hosts, clock=_clock(plan, hosts, epoch_to_monotonic(go.t0_wall)), transport=transport)
    try:
        if os.environ.get("HIL_PROFILE"):  # developer aid: profile this node process
            import cProfile

            cProfile.runctx("engine.run()", globals(), locals(), f"{os.environ['HIL_PROFILE']}.{group}.prof")
        else:
            engine.run()
    except RunAborted:
        return 0
    except RunLost as exc:  # nobody left to tell
        print(f"{label}: {exc}", file=sys.stderr)
        return 3
    except (NodeError, StallError) as exc:
        print(f"{label}: {exc}", file=sys.stderr)
        transport.failed(str(exc), isinstance(exc, StallError))
        try:
            transport.wait_control("stop", timeout_s=10.0)
        except (StallError, RunLost):
            pass
        return 3
    return 0
