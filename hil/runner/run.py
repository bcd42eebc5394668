"""One run of a scenario: plan, execute, record, check, report. Exit codes 0 passed, 1 failed, 2 invalid, 3 fault."""

from __future__ import annotations

import contextlib
import os
import time
import traceback
import uuid
from dataclasses import dataclass, field
from typing import Any

import msgspec
from rich.console import Console
from ruamel.yaml import YAML

from hil.bus.session import free_tcp_endpoint, open_session
from hil.devices import read_counters
from hil.checks import CheckResult, ColumnStore, evaluate
from hil.engine.clock import PacedClock
from hil.engine.host import NodeHost
from hil.engine.local import LocalTransport
from hil.engine.loop import Engine
from hil.node import NodeError, StallError
from hil.record import Recorder
from hil.scenario.errors import ScenarioError
from hil.scenario.loader import Loaded
from hil.scenario.plan import Plan, make_plan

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
    #: Device -> where a process outside the run can join it (emulated devices that allow it).
    joins: dict[str, str] = field(default_factory=dict)
    #: "<device>.<node>" -> {"counters": {...}, "warnings": [...]}: what each device handle counted.
    devices: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def warnings(self) -> list[str]:
        """What the devices warned about (an outside sender, stamps that do not advance ...)."""
        return [w for d in self.devices.values() for w in d.get("warnings", [])]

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

    def build(self) -> None:
        system = self.plan.system
        hosts = [NodeHost(m, system.stall_timeout_s) for m in system.members]
        for host in hosts:
            host.setup()
        self.transport = LocalTransport(system, recorder=self.recorder, records=self.plan.records, session=self.session)
        self.transport.wire(hosts)
        self.engine = Engine(system, hosts, transport=self.transport, progress=self.progress)

    def run(self) -> None:
        system = self.plan.system
        if not system.virtual:  # real time starts now, not when the plan was made
            self.engine.clock = PacedClock(system.pacing, {h.name: h.member.period_ns for h in self.engine.hosts})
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
        progress: bool = False, reports: bool = True) -> RunResult:
    """Run one scenario (no sweep) and write its outputs into ``out_dir`` (no files when None)."""
    console = console or Console(stderr=True)
    run_id = run_id or new_run_id(loaded.scenario.name)
    try:
        plan = make_plan(loaded, run_id=run_id, seed=seed, clock=clock, layout=layout, out_dir=out_dir)
    except ScenarioError as exc:
        return RunResult(INVALID, out_dir, error=str(exc))
    result = RunResult(PASSED, out_dir, plan=plan)
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
        _write_resolved(plan, out_dir)
    # What the checks and plots read is kept as the samples are written (compact, spilled to the run folder).
    store = ColumnStore(plan.signal_refs(), plan.end_ns, spill_dir=out_dir) if out_dir is not None else None
    recorder = Recorder(os.path.join(out_dir, "recording.mcap"), tap=store) if out_dir is not None else None
    bar = None
    wall0 = time.perf_counter()
    executor = None
    try:
        if plan.layout == "procs":  # the procs executor opens its own session, a router
            stack = contextlib.nullcontext()
        else:
            bus = plan.scenario.bus
            if bus.listen == ["tcp/127.0.0.1:0"]:  # a known port, so that `hil bus echo --connect` finds the run
                bus = msgspec.structs.replace(bus, listen=[free_tcp_endpoint()])
            stack = open_session(bus)
            result.endpoint = bus.listen[0] if bus.listen else None
        with stack as session:
            if plan.layout == "procs":
                from hil.runner.procs import ProcsExecutor

                executor = ProcsExecutor(plan, recorder, out_dir)
                result.endpoint = executor.endpoint
            else:
                executor = InprocExecutor(plan, recorder, session)
            executor.build()
            result.joins = {name: j for name, d in plan.devices.items() if d.emulated and (j := d.plugin.joins(d))}
            if progress:
                secret = f" --secret {executor.secret_file}" if plan.layout == "procs" else ""
                console.print(f"[dim]run {run_id}; watch it live: hil bus echo 'hil/{run_id}/**' --connect "
                              f"{result.endpoint}{secret}[/]")
                for name, where in result.joins.items():
                    console.print(f"{name}: outside processes join at {where}", markup=False, style="dim")
            if progress and console.is_terminal:
                bar, executor.progress = _progress_bar(console, plan)
                if executor.engine is not None:
                    executor.engine.progress = executor.progress
                bar.start()
            executor.run()
    except ScenarioError as exc:
        result.exit_code, result.error = INVALID, str(exc)
    except (NodeError, StallError) as exc:
        result.exit_code, result.error = FAULT, str(exc)
        _write_traceback(out_dir, exc)
    except KeyboardInterrupt:
        result.exit_code, result.error = FAULT, "interrupted"
    finally:
        if bar is not None:
            bar.stop()
        if executor is not None:  # first: the procs executor records what is still in flight as it closes
            result.steps, result.stats = executor.steps, executor.stats
            result.dropped = getattr(executor, "dropped", {})
            executor.close()
        if recorder is not None:
            recorder.close()
            result.samples = recorder.count
        if out_dir is not None:
            result.devices = read_counters(out_dir)
    result.wall_s = time.perf_counter() - wall0
    result.sim_s = plan.end_ns / 1e9
    if result.exit_code == INVALID:
        return result
    if recorder is not None:
        result.results = evaluate(list(plan.scenario.checks), store)
        if result.exit_code == PASSED and not all(r.passed for r in result.results):
            result.exit_code = FAILED
        if reports:
            _write_reports(plan, result, store)
    return result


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


def _write_traceback(out_dir: str | None, exc: BaseException) -> None:
    if out_dir is not None:
        with open(os.path.join(out_dir, "error.log"), "w") as f:
            f.write("".join(traceback.format_exception(exc)))


def _write_reports(plan: Plan, result: RunResult, store: ColumnStore) -> None:
    from hil.report import PlotSpec, plot_specs, write_junit, write_report

    scn = plan.scenario
    summary = {
        "scenario": scn.name, "run": plan.run_id, "seed": str(plan.seed), "clock": plan.clock, "layout": plan.layout,
        "simulated": f"{result.sim_s:g} s", "wall": f"{result.wall_s:.2f} s", "speed": f"{result.speed:.1f}x real time",
        "samples": str(result.samples),
        **({"bus frames dropped": ", ".join(f"{n} {why}" for why, n in sorted(result.dropped.items()))}
           if result.dropped else {}),
        "outcome": {PASSED: "passed", FAILED: "failed", FAULT: f"run-time fault: {result.error}"}[result.exit_code],
    }
    extra: dict[str, Any] = {}
    if result.stats:
        rows = ["| node | steps | jitter p50 µs | p99 µs | p99.9 µs | max µs | overruns | skipped |", "|---|---|---|---|---|---|---|---|"]
        for name, s in result.stats.items():
            rows.append(f"| {name} | {s['steps']} | {s['jitter_p50_us']:.1f} | {s['jitter_p99_us']:.1f} | "
                        f"{s['jitter_p999_us']:.1f} | {s['jitter_max_us']:.1f} | {s['overruns']} | {s['skipped']} |")
        extra["Real-time statistics"] = "\n".join(rows)
    if result.devices or result.joins:
        extra["Devices"] = _devices_section(result)
    props = {k: summary[k] for k in ("run", "seed", "clock", "layout")}
    if scn.outputs.junit:
        write_junit(os.path.join(result.out_dir, "junit.xml"), scn.name, result.results, result.wall_s, props,
                    error=result.error if result.exit_code == FAULT else None)
    if not scn.outputs.report:
        return
    plots = plot_specs(list(scn.checks))
    checked = {p.signal for p in plots}
    plots += [PlotSpec(signal=ref) for ref in scn.outputs.plots if ref not in checked]
    write_report(result.out_dir, title=f"hil run: {scn.name}", summary=summary, results=result.results, store=store,
                 plots=plots, extra_sections=extra or None, error=result.error if result.exit_code == FAULT else None)
