"""One run of a scenario: plan, execute, record, check, report. Exit codes 0 passed, 1 failed, 2 invalid, 3 fault,
4 real time lost, 130 interrupted."""

from __future__ import annotations

import contextlib
import errno
import os
import re
import tempfile
import threading
import time
import traceback
import uuid
from dataclasses import dataclass, field
from typing import Any

import msgspec
import zenoh
from rich.console import Console
from ruamel.yaml import YAML

from hil.bus.auth import SECRET_FILE
from hil.bus.session import free_tcp_endpoint, guard_listener, is_local_endpoint, open_session
from hil.devices import read_counters
from hil.checks import CheckResult, ColumnStore, canonical_ref, evaluate
from hil.engine.clock import PacedClock
from hil.engine.watchdog import LAST_WORDS, Watchdog
from hil.engine.host import NodeHost
from hil.engine.local import LocalTransport
from hil.engine.loop import Engine
from hil.node import NodeError, RealTimeLost, StallError
from hil.record import Recorder, iter_messages
from hil.record.live import LiveError
from hil.runner.live import start_live
from hil.runner.outlock import FolderBusy, OutLock, free_reserve
from hil.scenario.errors import ScenarioError
from hil.scenario.loader import Loaded
from hil.scenario.plan import Plan, make_plan
from hil.time.duration import format_ns

PASSED, FAILED, INVALID, FAULT = 0, 1, 2, 3


@dataclass
class RunResult:
    exit_code: int
    out_dir: str | None
    results: list[CheckResult] = field(default_factory=list)
    error: str | None = None
    wall_s: float = 0.0
    sim_s: float = 0.0
    steps: int = 0
    samples: int = 0
    stats: dict[str, dict[str, float]] = field(default_factory=dict)
    plan: Plan | None = None
    endpoint: str | None = None
    #: Frames from the bus that no process took (multi-process runs): reason -> count.
    dropped: dict[str, int] = field(default_factory=dict)
    #: Virtual time across processes: the furthest (simulated ns) a node process got ahead of what the runner
    #: had recorded; at most the lead window (``hil.engine.remote.LEAD_WINDOW_NS``, 200 ms).
    lead_ns: int = 0
    #: Device -> where a process outside the run can join it (emulated devices that allow it).
    joins: dict[str, str] = field(default_factory=dict)
    #: "<device>.<node>" -> {"counters": {...}, "warnings": [...]}: what each device handle counted.
    devices: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: The live view's address, clients and overflows (``--live``), or None.
    live: str | None = None
    #: Real time: process -> {"settings": [asked vs got], "warnings": [refusals]} (``hil.time.rtsettings``).
    realtime: dict[str, dict[str, list[str]]] = field(default_factory=dict)
    #: Real time: why the run's pacing missed its budget, per node (empty: it held, or virtual time).
    realtime_lost: list[str] = field(default_factory=list)

    @property
    def warnings(self) -> list[str]:
        """What the devices warned about (an outside sender, stamps that do not advance ...), and the real-time
        settings the OS refused."""
        return ([w for d in self.devices.values() for w in d.get("warnings", [])]
                + [w for r in self.realtime.values() for w in r.get("warnings", [])])

    @property
    def speed(self) -> float:
        """Simulated seconds per wall second."""
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")

    @property
    def recording(self) -> str | None:
        return os.path.join(self.out_dir, "recording.mcap") if self.out_dir else None


class InprocExecutor:
    """Every node in this process: the engine on the local transport (Zenoh mirrors while someone listens)."""

    def __init__(self, plan: Plan, recorder: Recorder | None, session: Any):
        self.plan, self.recorder, self.session = plan, recorder, session
        self.progress = None
        self.engine: Engine | None = None
        self.transport: LocalTransport | None = None

    @property
    def steps(self) -> int:
        return self.engine.steps if self.engine is not None else 0

    @property
    def stats(self) -> dict[str, dict[str, float]]:
        return {k: v.summary() for k, v in self.engine.stats.items()} if self.engine is not None else {}

    @property
    def sim_ns(self) -> int:
        """The simulated time reached."""
        return self.engine.t_ns if self.engine is not None else 0

    @property
    def realtime(self) -> dict[str, dict[str, list[str]]]:
        """The OS settings this process asked for and got (one process: the runner's)."""
        report = self.engine.realtime_report() if self.engine is not None else {}
        return {"runner": report} if report else {}

    def build(self) -> None:
        system = self.plan.system
        hosts = []
        with Watchdog(system.stall_timeout_s) as dog:  # a node may hang in its constructor or setup too
            for m in system.members:
                host = dog.call(f"node {m.name!r} in setup", lambda m=m: NodeHost(m, system.stall_timeout_s))
                dog.call(f"node {m.name!r} in setup", host.setup)
                hosts.append(host)
        self.transport = LocalTransport(system, recorder=self.recorder, records=self.plan.records, session=self.session)
        self.transport.wire(hosts)
        self.engine = Engine(system, hosts, transport=self.transport, progress=self.progress)

    def run(self) -> None:
        system = self.plan.system
        if not system.virtual:  # real time starts now, not when the plan was made
            self.engine.clock = PacedClock(system.pacing, {h.name: h.member.period_ns for h in self.engine.hosts},
                                           end_ns=system.end_ns)
        self.engine.run()

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()


def new_run_id(name: str) -> str:
    return f"{name}-{uuid.uuid4().hex[:8]}"


def _write_resolved(plan: Plan, out_dir: str) -> None:
    doc = dict(plan.loaded.document)
    doc.update(seed=plan.seed, clock=plan.clock, layout=plan.layout)
    doc.pop("sweep", None)
    with open(os.path.join(out_dir, "scenario.yaml"), "w") as f:
        f.write(f"# resolved scenario of run {plan.run_id} (from {plan.loaded.file})\n")
        YAML(typ="safe", pure=True).dump(doc, f)


def _progress_bar(console: Console, plan: Plan):
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.fields[sim]}"),
                   TimeElapsedColumn(), console=console, transient=True)
    task = bar.add_task(plan.scenario.name, total=plan.end_ns, sim="")
    return bar, lambda t: bar.update(task, completed=t, sim=f"t={t / 1e9:.1f} s")


def run(loaded: Loaded, *, clock: str | None = None, layout: str | None = None, seed: int | None = None,
        out_dir: str | None = None, run_id: str | None = None, console: Console | None = None,
        progress: bool = False, reports: bool = True, live: str | None = None) -> RunResult:
    """Run one scenario (no sweep) and write its outputs into ``out_dir`` (no files when None).

    Every ending writes the outputs: a pass or a failed check, a fault (exit 3: a node, a stall, the disk,
    the bus), an interruption (Ctrl-C or SIGTERM: exit 130, at the simulated time reached), and the
    watchdog's last resort when a node ignores interruption. ``live``: serve the run over the Foxglove
    WebSocket protocol at this address (``HOST:PORT``; the scenario's ``live:`` when None)."""
    console = console or Console(stderr=True)
    run_id = run_id or new_run_id(loaded.scenario.name)
    try:
        plan = make_plan(loaded, run_id=run_id, seed=seed, clock=clock, layout=layout, out_dir=out_dir)
    except ScenarioError as exc:
        return RunResult(INVALID, out_dir, error=str(exc))
    result = RunResult(PASSED, out_dir, plan=plan)
    lock = None
    try:
        if out_dir is not None:
            os.makedirs(out_dir, exist_ok=True)
            lock = OutLock(out_dir).acquire(run_id)  # one run per folder (FolderBusy: exit 2)
            _write_resolved(plan, out_dir)
        # What the checks and plots read is kept as the samples are written (compact, spilled to the run folder).
        store = ColumnStore(plan.signal_refs(), plan.end_ns, spill_dir=out_dir) if out_dir is not None else None
        recorder = Recorder(os.path.join(out_dir, "recording.mcap"), tap=store) if out_dir is not None else None
    except FolderBusy as exc:
        result.exit_code, result.error = INVALID, str(exc)
        return result
    except OSError as exc:  # an unwritable output folder, a file where the folder should be, a full disk
        result.exit_code, result.error = FAULT, _os_error(exc, out_dir)
        if lock is not None:
            lock.release()
        return result
    ending = _Ending(plan, result, recorder, store, reports, time.perf_counter())
    LAST_WORDS.append(ending.last_words)
    try:
        _execute(plan, recorder, ending, console, progress=progress, live=live)
    except (Exception, KeyboardInterrupt) as exc:
        _judge(exc, result, ending)
    finally:
        ending.close_executor()
        LAST_WORDS.remove(ending.last_words)
    ending.write()
    if plan.layout != "procs" and ending.secret_file:
        with contextlib.suppress(OSError):
            os.remove(ending.secret_file)
    if lock is not None:
        lock.release()
    return result


def _session(plan: Plan, ending: "_Ending"):
    """This process's Zenoh session for the run (the procs executor opens its own, a router: none here).
    A listener beyond loopback wants the run's secret (``guard_listener``)."""
    if plan.layout == "procs":
        return contextlib.nullcontext()
    bus, result = plan.scenario.bus, ending.result
    if bus.listen == ["tcp/127.0.0.1:0"]:  # a known port, so that `hil bus echo --connect` finds the run
        bus = msgspec.structs.replace(bus, listen=[free_tcp_endpoint()])
    out_dir = result.out_dir
    secret_file = os.path.join(out_dir, SECRET_FILE) if out_dir else os.path.join(tempfile.gettempdir(),
                                                                                  f"bus-{plan.run_id}.secret")
    bus, guarded = guard_listener(bus, secret_file)
    ending.secret_file = secret_file if guarded else None
    ending.listen = bus.listen
    result.endpoint = bus.listen[0] if bus.listen else None
    return open_session(bus)


def _execute(plan: Plan, recorder: Recorder | None, ending: "_Ending", console: Console, *, progress: bool,
             live: str | None) -> None:
    """Build the layout's executor, start the live view, tell where to watch, run (with a progress bar)."""
    result, bar = ending.result, None
    try:
        with _session(plan, ending) as session:
            if plan.layout == "procs":
                from hil.runner.procs import ProcsExecutor

                executor = ProcsExecutor(plan, recorder, result.out_dir)
                result.endpoint = executor.endpoint
            else:
                executor = InprocExecutor(plan, recorder, session)
            ending.executor = executor
            executor.build()
            if recorder is not None and (live is not None or plan.scenario.live is not None):
                ending.live = start_live(plan, recorder, live, console)
                ending.wall0 += ending.live.waited_s  # waiting for a client is not the run's time
            result.joins = {name: j for name, d in plan.devices.items() if d.emulated and (j := d.plugin.joins(d))}
            if progress:
                _announce(console, plan, ending, executor)
            if progress and console.is_terminal:
                bar, executor.progress = _progress_bar(console, plan)
                if executor.engine is not None:
                    executor.engine.progress = executor.progress
                bar.start()
            executor.run()
    finally:
        if bar is not None:
            bar.stop()


def _announce(console: Console, plan: Plan, ending: "_Ending", executor: Any) -> None:
    """Where to watch the run live (what this process's session serves, to whom), and where outside
    processes join its emulated devices."""
    result = ending.result
    secret_file = executor.secret_file if plan.layout == "procs" else ending.secret_file
    secret = f" --secret {secret_file}" if secret_file else ""
    console.print(f"[dim]run {plan.run_id}; watch it live: hil bus echo 'hil/{plan.run_id}/**' --connect "
                  f"{result.endpoint}{secret}[/]")
    if plan.layout != "procs":
        who = ("clients presenting its secret" if secret_file else
               "any process of this machine" if all(is_local_endpoint(e) for e in ending.listen) else
               "clients passing the scenario's bus authentication")
        console.print(f"bus: every sample of the run is served at {', '.join(ending.listen)} to {who}",
                      markup=False, style="dim")
    for name, where in result.joins.items():
        console.print(f"{name}: outside processes join at {where}", markup=False, style="dim")


def _judge(exc: BaseException, result: RunResult, ending: "_Ending") -> None:
    """How the run ended when ``exc`` ended it: its exit code and error (``ending.exc``: the ones whose
    traceback goes to error.log)."""
    if isinstance(exc, ScenarioError):
        result.exit_code, result.error = INVALID, str(exc)
    elif isinstance(exc, RealTimeLost):  # a step past its real-time budget: the run ends naming the node
        result.exit_code, result.error = REALTIME_LOST, str(exc)
    elif isinstance(exc, (NodeError, StallError)):
        result.exit_code, result.error = FAULT, str(exc)
        ending.exc = exc
    elif isinstance(exc, LiveError):  # the live view's address: malformed, taken or not this host's
        result.exit_code, result.error = INVALID, str(exc)
    elif isinstance(exc, OSError):  # the disk filled up, the folder went away
        result.exit_code, result.error = FAULT, _os_error(exc, result.out_dir)
        ending.exc = exc
    elif isinstance(exc, zenoh.ZError):  # the bus: a fixed port already taken, an endpoint that cannot be opened
        result.exit_code, result.error = FAULT, f"the bus could not be opened: {_zenoh_error(exc)}"
        ending.exc = exc
    elif isinstance(exc, KeyboardInterrupt):  # Ctrl-C, or SIGTERM (hil run turns it into one)
        result.exit_code = INTERRUPTED
    else:  # a defect of hil itself: still a fault with outputs, the traceback in error.log
        result.exit_code, result.error = FAULT, f"internal error: {type(exc).__name__}: {exc} (traceback in error.log)"
        ending.exc = exc


#: Exit code of an interrupted run (Ctrl-C, SIGTERM), as a shell reports a process ended by SIGINT.
INTERRUPTED = 130
#: Exit code of a multi-seed verdict too close to call: too few seeds for an acceptance rule at its confidence.
INCONCLUSIVE = 5
#: Exit code of a real-time run whose pacing missed its budget (``realtime.max_late_steps``, a step past
#: ``realtime.step_budget``): its checks are not judged, as the data are not the controller's.
REALTIME_LOST = 4
#: Exit codes from the most to the least telling, for many runs ending in one code (a sweep, --seeds): an
#: interruption, then invalid input, a fault, real time lost (its checks unjudged), a failed check, an
#: inconclusive verdict, a pass. Numeric order would put real time lost (4) above a fault (3).
SEVERITY = (INTERRUPTED, INVALID, FAULT, REALTIME_LOST, FAILED, INCONCLUSIVE, PASSED)


def worst_exit_code(codes) -> int:
    """The most telling of ``codes`` (SEVERITY; an unknown code first), PASSED for none."""
    rank = {c: i for i, c in enumerate(SEVERITY)}
    return min(codes, key=lambda c: rank.get(c, -1), default=PASSED)


def _os_error(exc: OSError, out_dir: str | None) -> str:
    """An OS error as the user can act on it: the path and the OS's words."""
    if exc.filename is not None:
        return f"cannot write {exc.filename}: {exc.strerror or exc}"
    text = str(exc)
    return text if out_dir is None or out_dir in text else f"cannot write the outputs in {out_dir}: {text}"


def _zenoh_error(exc: Exception) -> str:
    """Zenoh's message without the Rust source locations it carries."""
    text = re.sub(r"\s*at \S+\.rs:\d+\.?", "", str(exc)).replace("[", "").replace("]", "")
    return " ".join(text.split())


class _Ending:
    """How a run ends, once: close the executor and the recording, evaluate the checks, write junit, report
    and error.log. The main thread does it, or the watchdog's thread when a node never comes back."""

    def __init__(self, plan: Plan, result: RunResult, recorder: Recorder | None, store: ColumnStore | None,
                 reports: bool, wall0: float):
        self.plan, self.result, self.recorder, self.store = plan, result, recorder, store
        self.reports, self.wall0 = reports, wall0
        self.executor: Any = None
        self.live: Any = None
        self.exc: BaseException | None = None
        #: The secret clients must present to this process's session (a listener beyond loopback), or None.
        self.secret_file: str | None = None
        self.listen: list[str] = []
        self._lock = threading.Lock()
        self._closed = self._written = False

    def close_executor(self) -> None:
        """First: the procs executor records what is still in flight as it closes."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        result, executor = self.result, self.executor
        if executor is not None:
            result.steps, result.stats = executor.steps, executor.stats
            result.realtime = getattr(executor, "realtime", {})
            if result.exit_code == PASSED and result.stats and self.plan.system.pacing is not None:
                result.realtime_lost = self.plan.system.pacing.budget.judge(result.stats)
                if result.realtime_lost:
                    result.exit_code = REALTIME_LOST
                    result.error = f"{RealTimeLost.PREFIX}" + "; ".join(result.realtime_lost)
            result.dropped = getattr(executor, "dropped", {})
            result.lead_ns = getattr(executor, "lead_ns", 0)
            reached = executor.sim_ns
            engine = executor.engine
            for text in (engine.stop_errors if engine is not None else ()):  # after another failure
                if text not in (result.error or ""):
                    self._problem(text)
            try:
                executor.close()
            except Exception as exc:
                self._problem(f"while closing the run: {type(exc).__name__}: {exc}")
        else:
            reached = 0
        ended = result.exit_code in (PASSED, FAILED) or (result.exit_code == REALTIME_LOST and result.realtime_lost)
        result.sim_s = (self.plan.end_ns if ended else min(reached, self.plan.end_ns)) / 1e9
        if result.exit_code == INTERRUPTED:
            result.error = f"interrupted at t = {format_ns(int(result.sim_s * 1e9))}"
        if self.recorder is not None:
            try:
                if self.plan.system.pacing is not None:  # real time: the settings and the verdict, in the file
                    self.recorder.metadata("hil.realtime", _realtime_metadata(result))
                self.recorder.close()
            except OSError as exc:
                self._problem(_os_error(exc, result.out_dir))
            result.samples = self.recorder.count
        if self.live is not None:  # after the recording's last chunk: the clients get it too
            result.live = self.live.summary()
            self.live.close()
        if result.out_dir is not None:
            result.devices = read_counters(result.out_dir)

    def last_words(self, why: str) -> None:
        """The watchdog's last resort (its thread; the main thread is wedged in a node): write everything."""
        self.result.exit_code, self.result.error = FAULT, why
        self.executor = _Wedged(self.executor)  # its session and devices are the process exit's to close
        self.close_executor()
        self.write()

    def _problem(self, text: str) -> None:
        result = self.result
        if result.exit_code in (PASSED, FAILED):
            result.exit_code, result.error = FAULT, text
        else:
            result.error = f"{result.error}; {text}" if result.error else text

    def write(self) -> None:
        with self._lock:
            if self._written:
                return
            self._written = True
        plan, result, recorder = self.plan, self.result, self.recorder
        result.wall_s = time.perf_counter() - self.wall0
        if result.exit_code == INVALID or recorder is None:
            return
        try:
            if result.exit_code == FAULT:
                _write_error_log(result.out_dir, self.exc, result.error)
            store = self.store
            # A run that stopped early (a fault, an interrupt) has no verdicts: its data end where it broke.
            early = result.error if result.exit_code in (FAULT, INTERRUPTED) else None
            lost = "real time lost" if result.exit_code == REALTIME_LOST else None
            result.results = evaluate(list(plan.scenario.checks), store, fault=early, unjudged=lost)
            if result.exit_code == PASSED and not all(r.passed for r in result.results):
                result.exit_code = FAILED
            if self.reports:
                _write_reports(plan, result, store)
        except OSError as exc:
            self._problem(_os_error(exc, result.out_dir))


class _Wedged:
    """The executor as the last resort sees it: its figures, nothing closed (the process exits next)."""

    def __init__(self, executor: Any):
        self.steps = executor.steps if executor is not None else 0
        self.sim_ns = executor.sim_ns if executor is not None else 0
        self.stats: dict = {}
        self.engine = None

    def close(self) -> None:
        pass


def _realtime_metadata(result: RunResult) -> dict[str, str]:
    """The recording's ``hil.realtime`` metadata: the verdict, each process's settings, each node's figures."""
    meta = {"verdict": str(result.error) if result.exit_code == REALTIME_LOST else "held its budget"}
    for proc, r in result.realtime.items():
        meta[f"settings.{proc}"] = "; ".join(r.get("settings", []))
        if r.get("warnings"):
            meta[f"warnings.{proc}"] = "; ".join(r["warnings"])
    for node, s in result.stats.items():
        meta[f"node.{node}"] = (f"steps {s['steps']:.0f}, late {s.get('late', 0):.0f}, skipped {s['skipped']:.0f}, "
                                f"lateness p50 {s['jitter_p50_us']:.1f} µs, p99 {s['jitter_p99_us']:.1f} µs, "
                                f"p99.9 {s['jitter_p999_us']:.1f} µs, max {s['jitter_max_us']:.1f} µs")
    return meta


def _devices_section(result: RunResult) -> str:
    """What each device handle counted (bad datagrams, frames from outside ...), its warnings, and where
    outside processes could join the emulated devices."""
    lines: list[str] = []
    if result.devices:
        keys = list(dict.fromkeys(k for d in result.devices.values() for k in d.get("counters", {})))
        lines += ["| device.node | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys)]
        for name, d in result.devices.items():
            c = d.get("counters", {})
            lines.append(f"| {name} | " + " | ".join(str(c.get(k, "")) for k in keys) + " |")
        lines.append("")
    lines += [f"- warning: {w}" for w in result.warnings]
    lines += [f"- {name}: outside processes join at {where}" for name, where in result.joins.items()]
    return "\n".join(lines)


def finished(out_dir: str) -> bool:
    """Whether the run in ``out_dir`` ended its recording (a file cut short lacks the closing magic)."""
    try:
        with open(os.path.join(out_dir, "recording.mcap"), "rb") as f:
            f.seek(-8, os.SEEK_END)
            return f.read() == b"\x89MCAP0\r\n"
    except OSError:
        return True  # no recording: nothing to finish


def finish_crashed(out_dir: str, why: str, *, file: str, base_dir: str) -> RunResult:
    """The outputs of a run whose process died without a word (a node's ``os.abort()``, a crash in native
    code, ``os._exit``), written by the process that watched it: the recording recovered, the checks over
    what it kept, junit, report and error.log."""
    from hil.record.recover import recover
    from hil.scenario.loader import validate

    with open(os.path.join(out_dir, "scenario.yaml")) as f:
        run_id = f.readline().split("run ", 1)[1].split(" ", 1)[0]  # the header _write_resolved wrote
        doc = YAML(typ="safe", pure=True).load(f)
    loaded = validate(doc, file=file)
    loaded.base_dir = base_dir
    plan = make_plan(loaded, run_id=run_id, seed=doc["seed"], clock=doc["clock"], layout=doc["layout"],
                     out_dir=out_dir)
    result = RunResult(FAULT, out_dir, error=why, plan=plan)
    path = os.path.join(out_dir, "recording.mcap")
    result.samples = recover(path).messages
    store = ColumnStore(plan.signal_refs(), plan.end_ns).feed(
        (topic, t_ns, payload) for topic, _, t_ns, _, payload in iter_messages(path))
    result.sim_s = max((t for _, _, t, _, _ in iter_messages(path)), default=0) / 1e9
    result.results = evaluate(list(plan.scenario.checks), store, fault=why)  # it broke: no verdicts, NOT EVALUABLE
    try:  # the procs run's bus credential, which its own ending would have removed
        os.remove(os.path.join(out_dir, SECRET_FILE))
    except OSError:
        pass
    _write_error_log(out_dir, None, why)
    _write_reports(plan, result, store)
    return result


def acceptance_note(scn) -> str | None:
    """What a single run says of the scenario's acceptance rules: they need many seeds, so it ignores them."""
    named = [c.label() for c in scn.checks if c.acceptance is not None]
    if scn.acceptance is None and not named:
        return None
    which = "the scenario's default rule" + (f" and the rules of {', '.join(map(repr, named))}" if named else "") \
        if scn.acceptance is not None else f"the acceptance rules of {', '.join(map(repr, named))}"
    return (f"This single run judges each check on its own; {which} apply over many seeds: "
            f"hil run --seeds N.")


def _write_error_log(out_dir: str | None, exc: BaseException | None, error: str | None) -> None:
    if out_dir is None:
        return
    text = "".join(traceback.format_exception(exc)) if exc is not None else f"{error}\n"
    path = os.path.join(out_dir, "error.log")
    try:
        with open(path, "w") as f:
            f.write(text)
    except OSError as full:
        if full.errno != errno.ENOSPC or not free_reserve(out_dir):
            raise
        with open(path, "w") as f:  # the disk filled: the run's reserve makes room for its last words
            f.write(text)


def _write_reports(plan: Plan, result: RunResult, store: ColumnStore) -> None:
    from hil.report import PlotSpec, plot_specs, write_junit, write_report
    from hil.report.logs import log_section
    from hil.runner.report_process import renderer

    scn = plan.scenario
    summary = {
        "scenario": scn.name, "run": plan.run_id, "seed": str(plan.seed), "clock": plan.clock, "layout": plan.layout,
        "simulated": f"{result.sim_s:g} s", "wall": f"{result.wall_s:.2f} s", "speed": f"{result.speed:.1f}x real time",
        "samples": str(result.samples),
        **({"live view": result.live} if result.live else {}),
        **({"bus frames dropped": ", ".join(f"{n} {why}" for why, n in sorted(result.dropped.items()))}
           if result.dropped else {}),
        "command": f"hil run {plan.loaded.file} --seed {plan.seed} --clock {plan.clock} --layout {plan.layout}"
                   " (scenario.yaml here: the scenario as run, --set overrides applied)",
        "outcome": {PASSED: "passed", FAILED: "failed", FAULT: f"run-time fault: {result.error}",
                    INTERRUPTED: str(result.error), REALTIME_LOST: str(result.error)}[result.exit_code],
    }
    extra: dict[str, Any] = {}
    lead = None
    if plan.system.pacing is not None:  # real time: the verdict on the pacing first, with its figures
        from hil.report.realtime import realtime_lead

        lead = realtime_lead(result.stats, result.realtime, lost=result.exit_code == REALTIME_LOST,
                             why=result.error or "")
    if result.devices or result.joins:
        extra["Devices"] = _devices_section(result)
    if (note := acceptance_note(scn)) is not None:
        extra["Acceptance over seeds"] = note
    if store.logs:
        extra["Node logs"] = log_section(store.logs, store.log_count)
    props = {k: summary[k] for k in ("run", "seed", "clock", "layout")}
    if scn.outputs.junit:
        write_junit(os.path.join(result.out_dir, "junit.xml"), scn.name, result.results, result.wall_s, props,
                    error=result.error if result.exit_code in (FAULT, INTERRUPTED) else None,
                    interrupted=result.exit_code == INTERRUPTED)
    if not scn.outputs.report:
        return
    plots = plot_specs(list(scn.checks))
    # One figure a signal: an extra plot of a checked signal ("pid/u" is "pid/u.value") is that signal's.
    shown = {canonical_ref(p.signal) for p in plots}
    for ref in scn.outputs.plots:
        if canonical_ref(ref) not in shown:
            shown.add(canonical_ref(ref))
            plots.append(PlotSpec(signal=ref))
    write_report(result.out_dir, title=f"hil run: {scn.name}", summary=summary, results=result.results, store=store,
                 plots=plots, extra_sections=extra or None, error=result.error if result.exit_code in (FAULT, INTERRUPTED) else None,
                 lead=lead, interrupted=result.exit_code == INTERRUPTED, renderer=renderer())
