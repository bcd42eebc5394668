"""The ``hil`` command: run, sweep, validate, list, init, schema, replay, recover, report, bus echo|hz, router,
node run; and the commands installed packages register in the ``hil.commands`` entry-point group (hil's own:
``fmu info`` and ``import ssp`` from the FMU driver, ``calibrate`` from the omni system).

Exit codes: 0 passed, 1 a check failed, 2 invalid input, 3 a run-time fault, 4 real time lost (pacing missed
its budget), 5 an inconclusive verdict over seeds (``--seeds``: too few to decide an acceptance rule),
130 interrupted.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
from pathlib import Path

from rich.console import Console
from rich.text import Text

from hil import compiled
from hil.runner.run import FAILED, FAULT, INTERRUPTED, INVALID, PASSED, REALTIME_LOST

console = Console(stderr=True, highlight=False)
out = Console(highlight=False)


def print_error(label: str, text: str) -> None:
    """``label: text`` on stderr as plain text: nothing in ``text`` is read as markup (``[/]``) or emoji
    (``:100:``), and it is never wrapped, so ``file:line`` stays whole."""
    from hil.scenario.errors import printable

    console.print(Text.assemble((f"{label}:", "red"), " ", printable(str(text))), soft_wrap=True)


def plain(text: str) -> Text:
    """A user's or a node's text (a docstring, a description, a value) shown verbatim in rich output."""
    return Text(str(text))


def load_scenario(args):
    """The scenario ``args.scenario`` names (a path or ``example:NAME``), with ``--rig``, ``--set`` and the
    real-time flags applied: what a registered command (``hil.commands``) loads a scenario with, as ``hil
    run`` does; errors are ``ScenarioError`` naming file, line and path."""
    from hil.scenario.errors import ScenarioError
    from hil.scenario.loader import load

    if args.scenario.startswith("example:"):  # a scenario shipped with hil (hil list names them)
        from hil import examples

        try:
            args.scenario = str(examples.resolve(args.scenario))
        except LookupError as exc:
            raise ScenarioError(str(exc.args[0]), file=args.scenario) from None
    return load(args.scenario, rig=getattr(args, "rig", None),
                overrides=(getattr(args, "set", None) or []) + _realtime_overrides(args),
                allow_import=not getattr(args, "no_import", False))


#: ``hil run``'s real-time flags -> the ``realtime:`` field each sets (``--set realtime.X=...`` spelled short).
_RT_FLAGS = {"rt_policy": "policy", "rt_priority": "priority", "cpus": "cpus", "mlock": "mlock", "gc": "gc",
             "max_late_steps": "max_late_steps"}


def _realtime_overrides(args) -> list[str]:
    out = []
    for flag, field in _RT_FLAGS.items():
        value = getattr(args, flag, None)
        if value is None or value is False:
            continue
        if flag == "cpus":
            value = "[" + value + "]"
        out.append(f"realtime.{field}={str(value).lower() if value is True else value}")
    return out


def default_out(name: str) -> str:
    """A new folder runs/<name>-<time>, made here: a second run started in the same second gets -2, -3, ..."""
    base = os.path.join("runs", f"{name}-{time.strftime('%Y%m%d-%H%M%S')}")
    os.makedirs("runs", exist_ok=True)
    for n in range(1, 10_000):
        path = base if n == 1 else f"{base}-{n}"
        try:
            os.mkdir(path)  # atomic: exactly one run gets each folder
            return path
        except FileExistsError:
            continue
    raise FileExistsError(f"{base}: too many runs in one second")


def cmd_run(args) -> int:
    """``hil run``, watched: the run happens in a child process, so that a node that aborts, crashes in native
    code or calls ``os._exit`` (no handler sees those) still ends in exit 3 with the outputs written. The
    report process starts first: it imports the report's libraries while this process loads the scenario."""
    from hil.runner import report_process

    try:
        report_process.start()
    except ValueError as exc:  # a bad HIL_REPORT_TIMEOUT
        print_error("error", str(exc))
        return INVALID
    try:
        return _cmd_run(args)
    finally:
        report_process.stop()


def _cmd_run(args) -> int:
    from hil.runner import report_process

    loaded = load_scenario(args)
    if args.seeds is not None or loaded.sweep.params or loaded.sweep.seeds > 1:
        report_process.stop()  # each point's run draws its own report
    if args.seeds is not None:
        return cmd_seeds(args, loaded)
    if loaded.sweep.params or loaded.sweep.seeds > 1:  # a sweep: its points one after another, here
        args.set = (args.set or []) + [f"{k}={v}" for k in ("seed", "clock", "layout")
                                       if (v := getattr(args, k)) is not None]
        args.workers, args.scheduler, args.resume, args.runs, args.metric = args.workers or 1, args.scheduler, None, None, None
        return cmd_sweep(args)
    try:
        base_out = args.out or default_out(loaded.scenario.name)
    except OSError as exc:
        print_error("run-time fault", f"cannot create the output folder: {exc}")
        return FAULT
    if not hasattr(os, "fork") or threading.active_count() > 1:  # forking a threaded process is unsafe
        return _run_one(args, loaded, base_out)
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:
        _run_child(args, loaded, base_out)
    report_process.hand_over()  # the run's process talks to it now
    code = _watch_child(pid, loaded, base_out)
    _WATCHED.append(code)
    return code


#: The exit code of a watched ``hil run`` once it has ended: this process only loaded, forked and waited (the
#: run's process wrote and closed every output), so :func:`entry` ends it without Python's finalization.
_WATCHED: list[int] = []


def cmd_seeds(args, loaded) -> int:
    """``hil run --seeds``: the scenario once a seed, on Dask as a sweep, one merged statistical report."""
    import shlex

    from hil.report.seeds import print_seeds_summary
    from hil.scenario.loader import load
    from hil.sweep.grid import parse_seeds
    from hil.sweep.seeds import run_seeds

    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as exc:
        print_error("error", str(exc))
        return INVALID
    if args.seed is not None:
        print_error("error", "--seed and --seeds exclude each other (--seeds 5 runs seeds 1 to 5)")
        return INVALID
    if loaded.sweep.params or loaded.sweep.seeds > 1:
        print_error("error", f"{args.scenario} is a sweep: its seeds are its sweep's (sweep.seeds); run it with hil sweep")
        return INVALID
    # The clock and layout as document values: every seed's run reads them from its document.
    fixed = [f"{k}={v}" for k in ("clock", "layout") if (v := getattr(args, k)) is not None]
    if fixed:
        loaded = load(args.scenario, rig=args.rig, overrides=(args.set or []) + fixed)
    base = ["hil", "run", args.scenario, *(["--rig", args.rig] if args.rig else []),
            *(a for s in args.set or [] for a in ("--set", s)),
            *(a for k in ("clock", "layout") if getattr(args, k) for a in (f"--{k}", getattr(args, k)))]

    def command(seed: int) -> str:
        return shlex.join([*base, "--seed", str(seed)])

    try:
        out_dir = args.out or default_out(loaded.scenario.name + "-seeds")
    except OSError as exc:
        print_error("run-time fault", f"cannot create the output folder: {exc}")
        return FAULT
    try:
        res = run_seeds(loaded, seeds, out_dir, command=command, workers=args.workers, scheduler=args.scheduler,
                        console=console, progress=not args.quiet)
    except KeyboardInterrupt:
        print_error("interrupted", f"finished seeds are in {out_dir}")
        return INTERRUPTED
    for r in res.runs:
        if r.exit_code in (INVALID, FAULT):
            print_error(f"seed {r.seed}", r.error or "fault")
    print_seeds_summary(res.verdicts, command, console=out)
    out.print(f"{len(res.runs)} seeds {res.sweep.where} in {res.sweep.wall_s:.1f} s; report in "
              f"{os.path.join(out_dir, 'report.md')}", markup=False, soft_wrap=True)
    return res.exit_code


def _run_child(args, loaded, base_out: str) -> None:
    from hil.runner.launch import die_with  # (not procs: an inproc run has no use for Zenoh's lockstep)

    code = FAULT
    try:
        os.setpgid(0, 0)  # Ctrl-C reaches the watching parent, which passes it on once
        die_with(os.getppid())
        code = _run_one(args, loaded, base_out)
    except KeyboardInterrupt:
        code = INTERRUPTED
    except BaseException:
        import traceback

        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def _watch_child(pid: int, loaded, base_out: str) -> int:
    from hil.runner.run import finish_crashed, finished

    def forward(signum, frame):
        try:
            os.kill(pid, signum)
        except ProcessLookupError:
            pass

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, forward)
    code = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
    if code in (PASSED, FAILED, INVALID, FAULT, INTERRUPTED, REALTIME_LOST):
        return code
    how = f"died of {signal.Signals(-code).name}" if code < 0 else f"exited with code {code}"
    why = (f"the run's process {how} (a node aborted, crashed in native code or called os._exit; "
           f"--layout procs keeps such a node in a process of its own)")
    print_error("run-time fault", why)
    if not finished(base_out):
        try:
            finish_crashed(base_out, why, file=loaded.file, base_dir=loaded.base_dir)
        except Exception as exc:  # what could be written is written; the exit code says the rest
            print_error(f"while writing the outputs in {base_out}", f"{type(exc).__name__}: {exc}")
        out.print(f"outputs in {base_out}", markup=False, soft_wrap=True)
    return FAULT


def _run_one(args, loaded, out_dir: str) -> int:
    from hil.report import print_summary
    from hil.runner.run import run

    res = run(loaded, clock=args.clock, layout=args.layout, seed=args.seed, out_dir=out_dir, console=console,
              progress=not args.quiet, live=getattr(args, "live", None))
    if res.exit_code == INVALID:
        print_error("error", res.error)
        return INVALID
    if not args.quiet and (res.results or not res.error):  # (a run that broke before any check has no table)
        print_summary(res.results, console=out)
    if _realtime_overrides(args) and res.plan.clock != "realtime":
        console.print("warning: the real-time flags apply in real time only (--clock realtime)", style="yellow")
    for proc, rt in res.realtime.items():
        console.print(f"real time, {proc}: " + "; ".join(rt.get("settings", [])), markup=False, style="dim", soft_wrap=True)
    if res.exit_code == INTERRUPTED:
        console.print(f"{res.error} (of {res.plan.end_ns / 1e9:g} s planned)", markup=False, style="red", soft_wrap=True)
    elif res.exit_code == REALTIME_LOST:
        print_error("REALTIME_LOST", f"{res.error}; the checks are not judged")
    elif res.error:
        print_error("run-time fault", res.error)
    if res.dropped:
        console.print("[yellow]bus frames dropped[/] (not from this run, or malformed): "
                      + ", ".join(f"{n} {why}" for why, n in sorted(res.dropped.items())))
    from hil.runner.report_process import trouble

    for warning in res.warnings + ([why] if (why := trouble()) else []):
        console.print(f"warning: {warning}", markup=False, style="yellow", soft_wrap=True)
    if res.live:
        console.print(res.live, markup=False, soft_wrap=True)
    speed = f"{res.speed:.1f}x real time, " if res.sim_s > 0 and res.wall_s > 0 else ""
    where = (f"outputs in {out_dir}" if os.path.isdir(out_dir) and os.listdir(out_dir)
             else f"no outputs written ({out_dir} could not be used)")
    out.print(f"{res.plan.scenario.name}: {res.sim_s:g} s simulated in {res.wall_s:.2f} s "
              f"({speed}{res.plan.clock}, {res.plan.layout}); {where}", markup=False, soft_wrap=True)
    from hil.runner.run import acceptance_note

    if (note := acceptance_note(res.plan.scenario)) is not None:
        console.print(note, markup=False, style="dim", soft_wrap=True)
    if res.stats and not args.quiet:
        worst_node = max(res.stats.items(), key=lambda kv: kv[1]["jitter_p99_us"])
        s = worst_node[1]
        out.print(f"real time {'lost' if res.exit_code == REALTIME_LOST else 'held'}: lateness p50 "
                  f"{s['jitter_p50_us']:.0f} µs, p99 {s['jitter_p99_us']:.0f} µs ({worst_node[0]}), late steps "
                  f"{sum(v.get('late', 0) for v in res.stats.values()):.0f}, overruns "
                  f"{sum(v['overruns'] for v in res.stats.values())}, skipped {sum(v['skipped'] for v in res.stats.values())}")
    return res.exit_code


def cmd_sweep(args) -> int:
    """``hil sweep``: every point of the scenario's sweep, in parallel (see hil.sweep), one merged report."""
    from hil.report import SweepRow, print_sweep_summary
    from hil.sweep import ManifestError, run_sweep

    loaded = load_scenario(args)
    out_dir = args.resume or args.out or default_out(loaded.scenario.name + "-sweep")
    try:
        res = run_sweep(loaded, out_dir, workers=args.workers, scheduler=args.scheduler, runs=args.runs,
                        resume=bool(args.resume), metric=args.metric, console=console, progress=not args.quiet)
    except ManifestError as exc:
        print_error("error", str(exc))
        return INVALID
    except KeyboardInterrupt:
        print_error("interrupted", f"finished points are kept; continue with --resume {out_dir}")
        return INTERRUPTED
    print_sweep_summary([SweepRow(params={**r.params, "seed": r.seed}, passed=sum(c.passed for c in r.results),
                                  failed=sum(not c.passed for c in r.results), exit_code=r.exit_code,
                                  run_dir=r.run_dir) for r in res.ordered], console=out)
    for combo, verdicts in res.verdicts.items():  # seeds per combination: each one's statistical verdict
        from hil.checks.montecarlo import overall

        out.print(f"{combo}: {overall(verdicts)} over its seeds (" + ", ".join(f"{v.name} {v.verdict}" for v in verdicts)
                  + ")", markup=False, soft_wrap=True)
    out.print(f"{len(res.points)} points ({res.resumed} resumed, {len(res.lost)} lost) {res.where} in "
              f"{res.wall_s:.1f} s; report in {os.path.join(out_dir, 'report.md')}", markup=False, soft_wrap=True)
    return res.exit_code


def cmd_validate(args) -> int:
    loaded = load_scenario(args)
    scn = loaded.scenario
    out.print(plain(f"{args.scenario}: valid — {len(loaded.active_nodes)} nodes, {len(loaded.links)} wires, "
                    f"{len(scn.timeline)} events, {len(scn.checks)} checks"), soft_wrap=True)
    return PASSED


def cmd_schema(args) -> int:
    from hil.scenario.jsonschema import scenario_json_schema

    text = scenario_json_schema()
    if args.output:
        Path(args.output).write_text(text)
        out.print(plain(f"wrote {args.output}"))
    else:
        print(text)
    return PASSED


def _kinds_table(title: str, column: str, available: dict[str, str], summary, classes: bool):
    """Registered names (node types, device kinds) with their summaries, and their classes when asked."""
    from rich.table import Table

    table = Table(title=title, title_justify="left")
    table.add_column(column, no_wrap=True)
    if classes:
        table.add_column("class", overflow="fold")
    table.add_column("summary")
    for name, target in available.items():
        table.add_row(plain(name), *([plain(target)] if classes else []), summary(name))
    return table


def cmd_list(args) -> int:
    """``hil list``: node types, device kinds and scenarios (the folder's, and the examples hil ships),
    readable at 80 columns: class paths with ``--classes``."""
    from hil import devices, registry

    what = args.what
    if what not in ("all", "nodes", "devices", "scenarios"):
        return _list_type(what, args.param or [])
    if what in ("all", "nodes"):
        def node_summary(name):
            try:
                return plain(_summary(registry.resolve(name)))
            except LookupError as exc:
                return Text(f"unavailable: {exc}", style="red")

        out.print(_kinds_table("node types (hil list TYPE: parameters, ports)", "type", registry.available(),
                               node_summary, args.classes))
    if what in ("all", "devices"):
        out.print(_kinds_table("device kinds (rig.devices)", "kind", devices.available(),
                               lambda name: plain(_summary(devices.kind(name))), args.classes))
    if what in ("all", "scenarios"):
        from hil import examples

        root = Path(args.dir)
        if root.is_dir():
            out.print(_scenario_table(f"scenarios in {root}", sorted(root.rglob("*.yaml")),
                                      lambda p: p.relative_to(root).as_posix()))
        shipped = examples.folder()
        if not root.is_dir() or root.resolve() != shipped.resolve():
            out.print(_scenario_table("examples (hil run example:NAME; hil init DIR copies a starter set)",
                                      [examples.resolve(n) for n in examples.names()],
                                      lambda p: "example:" + p.relative_to(shipped).with_suffix("").as_posix()))
    return PASSED


def _scenario_table(title: str, paths: list[Path], label):
    from rich.table import Table

    from hil.scenario.errors import ScenarioError
    from hil.scenario.loader import load

    table = Table(title=title, title_justify="left")
    table.add_column("scenario", no_wrap=True)
    table.add_column("description", overflow="fold")
    for path in paths:
        text = path.read_text(encoding="utf-8", errors="replace")
        if ("rig:" not in text and "include:" not in text) or "fragments" in path.parts:
            continue  # a rig file (devices only) or a fragment (scenarios include it), not a scenario
        try:
            table.add_row(plain(label(path)), plain(_summary(load(path).scenario.description)))
        except ScenarioError as exc:
            table.add_row(plain(label(path)), Text(f"invalid: {exc.message}", style="red"))
    return table


def cmd_init(args) -> int:
    """``hil init [DIR]``: copy the starter scenarios hil ships into DIR, runnable from there."""
    from hil import examples

    try:
        written = examples.copy_starter(args.dir, force=args.force)
    except FileExistsError as exc:
        print_error("error", str(exc))
        return INVALID
    out.print(plain(f"{len(written)} files in {args.dir}: " + ", ".join(str(p.relative_to(args.dir)) for p in written)),
              soft_wrap=True)
    out.print(plain(f"next: cd {args.dir} && hil run motor_speed_pid.yaml   (README.md says what each shows)"),
              soft_wrap=True)
    return PASSED


def _list_type(type_name: str, param_args: list[str]) -> int:
    """``hil list TYPE``: a node type's parameters, and its ports for the given (or default) parameters."""
    import msgspec
    from rich.table import Table

    from hil import registry
    from hil.scenario.loader import parse_value

    try:
        cls = registry.resolve(type_name)
    except LookupError as exc:
        print_error("error", str(exc))
        return INVALID
    out.print(Text.assemble((type_name, "bold"), f" ({cls.__module__}:{cls.__name__}) — {_summary(cls)}"))
    params = Table(title="parameters", title_justify="left")
    for col in ("name", "type", "default"):
        params.add_column(col)
    info = msgspec.inspect.type_info(cls.Params)
    for f in info.fields:
        default = "(required)" if f.required else repr(f.default if f.default is not msgspec.NODEFAULT else f.default_factory())
        params.add_row(plain(f.name), plain(_type_label(f.type)), plain(default))
    out.print(params)
    values = {}
    for item in param_args:
        key, _, value = item.partition("=")
        values[key.strip()] = parse_value(value)
    try:
        p = msgspec.convert(values, cls.Params)
    except msgspec.ValidationError as exc:
        out.print(plain(f"ports follow from the parameters; give the required ones with --param NAME=VALUE ({exc})"))
        return PASSED
    _print_devices(cls.devices_for(p))
    host = _declare(cls, p)
    if isinstance(host, str):
        out.print(plain(f"ports follow from the parameters and devices: {host}"))
        return PASSED
    ports = Table(title="ports", title_justify="left")
    for col in ("direction", "port", "schema", "unit"):
        ports.add_column(col)
    man = host.node.manifest()
    for direction in ("inputs", "outputs"):
        for name, spec in man[direction].items():
            ports.add_row(direction[:-1], plain(name), plain(spec["schema"]), plain(spec["unit"]))
    out.print(ports)
    return PASSED


def _print_devices(stated: dict[str, str]) -> None:
    """The rig devices a node type states it uses (``Node.devices_for``), if any."""
    from rich.table import Table

    if stated:
        table = Table(title="devices", title_justify="left")
        for col in ("device", "kind"):
            table.add_column(col)
        for name, kind in stated.items():
            table.add_row(plain(name), plain(kind))
        out.print(table)


def _declare(cls, params):
    """The node declared (setup only) with the devices its type states it uses (``Node.devices_for``)
    emulated; an error text if it cannot be."""
    from hil.engine.host import NodeHost
    from hil.engine.system import Member
    from hil.node import NodeContext, NodeError
    from hil.testing import emulated_devices, emulated_rig

    try:
        devices = emulated_devices(emulated_rig((cls, params)))
    except (ValueError, LookupError) as exc:
        return str(exc)
    host = NodeHost(Member("node", lambda: cls("node", params, NodeContext(name="node", devices=devices)), 1))
    try:
        host.setup()
    except NodeError as exc:
        return str(exc)
    return host


def _summary(doc) -> str:
    """A one-line summary: of a description (its first line), or of a class (its docstring's first line, else
    its module docstring's first sentence without the leading "``name``: ")."""
    import inspect
    import re

    if doc is None or isinstance(doc, str):
        lines = (doc or "").strip().splitlines()
        return lines[0].strip() if lines else ""
    own = inspect.getdoc(doc) if doc.__doc__ else None
    if own:
        sentence = own.splitlines()[0].strip()
    else:
        module = sys.modules.get(doc.__module__)
        para = " ".join(((module.__doc__ if module else "") or "").strip().split("\n\n")[0].split())
        sentence = re.split(r"(?<=[.!?])\s", para, maxsplit=1)[0]
    sentence = re.sub(r"^(Device kind )?``[^`]+``:\s*", "", sentence)  # the table names it already
    return sentence[:1].upper() + sentence[1:]


def _type_label(t) -> str:
    import msgspec

    name = type(t).__name__.replace("Type", "").lower()
    if isinstance(t, msgspec.inspect.UnionType):
        return " | ".join(_type_label(x) for x in t.types)
    return name


def cmd_replay(args) -> int:
    from hil.runner.replay import replay

    if args.live is not None:
        from hil.record.playback import serve_recording

        return serve_recording(args.recording, args.live, speed=args.speed or 1.0, console=out)
    return replay(args.recording, speed=args.speed, connect=args.connect, run=args.run, console=out,
                  scenario=args.checks)


def cmd_report(args) -> int:
    """``hil report PAPER [RUN...]``: a seed paper's tables beside the runs (the paper's scenarios are run
    first when no run folder is given)."""
    from hil.report.paper import paper_module, write_paper_report

    folder = args.scenarios or paper_module(args.paper).SCENARIOS
    args.out = args.out or os.path.join("runs", Path(folder).name)
    run_dirs = list(args.runs)
    if not run_dirs:
        scenarios = sorted(Path(folder).glob("*.yaml"))
        if not scenarios:
            print_error("error", f"no scenarios in {folder}")
            return INVALID
        if args.seeds < 1:
            print_error("error", f"--seeds must be at least 1, got {args.seeds}")
            return INVALID
        vary = getattr(paper_module(args.paper), "SEED_PARAMS", {})
        for path in scenarios:
            ran = _run_paper_scenario(args, path, vary.get(path.stem, ({},)))
            if isinstance(ran, int):
                return ran
            run_dirs += ran
    try:
        path = write_paper_report(args.paper, run_dirs, args.out)
    except (ValueError, KeyError) as exc:
        print_error("error", str(exc.args[0] if exc.args else exc))
        return INVALID
    out.print(f"paper report: {path}")
    return PASSED


def _run_paper_scenario(args, path: Path, params) -> list[str] | int:
    """One scenario of ``hil report``: its run folders, or the exit code of a run that broke. A sweep runs its
    points (as ``hil run`` does); a single run runs on seeds 1..N with the paper's parameter values for it."""
    from hil.scenario.loader import load
    from hil.sweep.seeds import run_seed_grid

    out_dir = os.path.join(args.out, path.stem)
    loaded = load(str(path))
    if loaded.sweep.params or loaded.sweep.seeds > 1:
        return _report_sweep(args, path, loaded, out_dir)
    results = run_seed_grid(path, range(1, args.seeds + 1), out_dir, params=params, workers=args.workers)
    broken = next((r for r in results if r.exit_code not in (PASSED, FAILED)), None)
    if broken is not None:
        print_error("error", f"{path} at seed {broken.point.seed}: {broken.error or f'exit code {broken.exit_code}'}")
        return broken.exit_code
    passed = sum(r.exit_code == PASSED for r in results)
    console.print(f"{path}: {passed} of {len(results)} runs passed -> {out_dir}", markup=False)
    return [r.run_dir for r in results]


def _report_sweep(args, path: Path, loaded, out_dir: str) -> list[str] | int:
    """``hil report``'s run of a sweep scenario into ``out_dir``: its run folders, or the exit code of a run
    that broke. A sweep that is one replicate of the paper's experiment (``SWEEP_OVER_SEEDS``) runs once a
    seed, scenario seed K into ``out_dir/seed-K``."""
    from hil.report.paper import paper_module
    from hil.scenario.loader import load
    from hil.sweep import run_sweep

    over = getattr(paper_module(args.paper), "SWEEP_OVER_SEEDS", False)
    folders = []
    for k in range(1, args.seeds + 1) if over else [None]:
        where = out_dir if k is None else os.path.join(out_dir, f"seed-{k}")
        res = run_sweep(loaded if k is None else load(str(path), overrides=[f"seed={k}"]), where,
                        workers=args.workers or 1, console=console, progress=not args.quiet)
        if res.exit_code not in (PASSED, FAILED):
            print_error("error", f"{path}: exit code {res.exit_code}")
            return res.exit_code
        console.print(f"{path}: {'passed' if res.exit_code == PASSED else 'checks failed'} -> {where}", markup=False)
        folders.append(where)
    return folders


def cmd_recover(args) -> int:
    from mcap.exceptions import McapError

    from hil.record.recover import recover

    path = os.path.join(args.recording, "recording.mcap") if os.path.isdir(args.recording) else args.recording
    try:
        done = recover(path, args.output)
    except (OSError, McapError) as exc:
        print_error("error", f"cannot recover {path}: {exc}")
        return FAULT
    state = "was complete" if done.complete else "was cut short"
    out.print(f"{path} {state}: {done.messages} messages written to {args.output or path}")
    return PASSED


def cmd_bus(args) -> int:
    from hil.bus.tools import echo, hz

    fn = echo if args.action == "echo" else hz
    return fn(args.key, connect=args.connect, count=args.count, duration=args.duration, console=out, secret=args.secret)


def cmd_router(args) -> int:
    from hil.bus.tools import router

    try:
        return router(args.listen, config=args.config, console=out)
    except (OSError, ValueError) as exc:
        print_error("error", str(exc))
        return INVALID


def cmd_node(args) -> int:
    from hil.runner.procs import node_main

    return node_main(args)


def build_parser() -> argparse.ArgumentParser:
    """The ``hil`` parser: the core's subcommands, then those the installed packages register (drivers',
    systems', a user's) through the ``hil.commands`` entry-point group."""
    p = argparse.ArgumentParser(prog="hil", description="Hardware-in-the-loop scenarios on a Zenoh bus.")
    compiled.add_version_option(p)
    sub = p.add_subparsers(dest="command", required=True)
    for add in (_add_run, _add_sweep, _add_inspection, _add_recordings, _add_report, _add_bus):
        add(sub)
    _add_registered(sub)
    return p


def _scenario_args(sp) -> None:
    sp.add_argument("scenario", help="scenario YAML file")
    sp.add_argument("--rig", help="rig file: device name -> emulated or a real interface")
    sp.add_argument("--set", action="append", metavar="PATH=VALUE", help="override a value, e.g. rig.nodes.pid.params.kp=0.5")


def _add_run(sub) -> None:
    r = sub.add_parser("run", help="run a scenario; exit 0 only if every check passed")
    _scenario_args(r)
    r.add_argument("--clock", choices=["virtual", "realtime"])
    r.add_argument("--layout", choices=["inproc", "procs"])
    r.add_argument("--seed", type=int)
    r.add_argument("--seeds", metavar="N|A-B|A,B,...", help="run once a seed (50: seeds 1 to 50; 1-50; 3,7,9) and "
                                                          "judge each check over them (its acceptance rule); "
                                                          "exit 5 if too few seeds to decide")
    r.add_argument("--workers", type=int, help="with --seeds: worker processes of the local Dask cluster "
                                                "(default: one per core; 1: in this process)")
    r.add_argument("--scheduler", help="with --seeds: an existing Dask cluster (tcp://HOST:8786 or a scheduler file)")
    rt = r.add_argument_group("real time (the scenario's realtime: section; each reported asked vs got)")
    rt.add_argument("--rt-policy", choices=["fifo", "rr", "other"], help="scheduling policy of the stepping thread")
    rt.add_argument("--rt-priority", type=int, metavar="N", help="SCHED_FIFO/RR priority 1-99 (implies fifo)")
    rt.add_argument("--cpus", metavar="LIST", help="CPUs for the stepping thread of every process, e.g. 1 or 0,1")
    rt.add_argument("--mlock", action="store_true", default=None, help="lock all memory (mlockall)")
    rt.add_argument("--gc", choices=["default", "slack", "off"], help="the garbage collector during the run")
    rt.add_argument("--max-late-steps", metavar="N|P%%", help="late steps a node may have before real time is lost")
    r.add_argument("--out", help="output folder (default runs/<name>-<time>)")
    r.add_argument("--live", nargs="?", const="", metavar="HOST:PORT",
                   help="serve the run to Foxglove over its WebSocket protocol (default 127.0.0.1, a port the OS "
                        "chooses, printed)")
    r.add_argument("-q", "--quiet", action="store_true")
    r.set_defaults(fn=cmd_run)


def _add_sweep(sub) -> None:
    sw = sub.add_parser("sweep", help="run a scenario's sweep in parallel (Dask), one merged report")
    _scenario_args(sw)
    sw.add_argument("--workers", type=int, help="worker processes of the local cluster (default: one per core; "
                                                 "1: in this process, for debugging)")
    sw.add_argument("--scheduler", help="an existing Dask cluster: tcp://HOST:8786 or a scheduler file")
    sw.add_argument("--out", help="output folder (default runs/<name>-sweep-<time>)")
    sw.add_argument("--resume", metavar="DIR", help="continue the interrupted sweep in DIR (finished points stay)")
    sw.add_argument("--runs", metavar="DIR|URL", help="where each point's run folder goes: a folder the workers "
                                                      "share (default OUT/points) or an fsspec URL to upload to")
    sw.add_argument("--metric", help="the check whose value is plotted against the parameters (default: the "
                                     "sweep's metric, or the first check)")
    sw.add_argument("-q", "--quiet", action="store_true")
    sw.set_defaults(fn=cmd_sweep)


def _add_inspection(sub) -> None:
    """validate, schema, list, init: a scenario or what hil knows, without running anything."""
    v = sub.add_parser("validate", help="check a scenario without running it")
    _scenario_args(v)
    v.add_argument("--no-import", action="store_true",
                   help="registered node types only: refuse a 'module:Class' type instead of importing (running) "
                        "its module; for scenarios you do not trust")
    v.set_defaults(fn=cmd_validate)

    s = sub.add_parser("schema", help="export the scenario JSON Schema (for editors)")
    s.add_argument("-o", "--output")
    s.set_defaults(fn=cmd_schema)

    ls = sub.add_parser("list", help="list node types and scenarios, or one node type's parameters and ports")
    ls.add_argument("what", nargs="?", default="all", help="all, nodes, devices, scenarios, or a node type (e.g. pid)")
    ls.add_argument("--param", action="append", metavar="NAME=VALUE", help="a parameter of the node type (hil list TYPE)")
    ls.add_argument("--dir", default="scenarios", help="the folder of scenarios to list (default: scenarios)")
    ls.add_argument("--classes", action="store_true", help="show each type's Python class")
    ls.set_defaults(fn=cmd_list)

    ini = sub.add_parser("init", help="copy hil's starter scenarios (CAN slice, FMU plant, X3D, a sweep, a rig "
                                      "file) into a folder")
    ini.add_argument("dir", nargs="?", default="hil-starter", help="the folder (default: hil-starter)")
    ini.add_argument("--force", action="store_true", help="overwrite files already there")
    ini.set_defaults(fn=cmd_init)


def _add_recordings(sub) -> None:
    rp = sub.add_parser("replay", help="publish a recording on the bus at its recorded pace, or re-run its checks")
    rp.add_argument("recording", help="recording.mcap or a run folder")
    rp.add_argument("--speed", type=float, default=1.0, help="pace factor (0: as fast as possible)")
    rp.add_argument("--connect", action="append", default=[], help="Zenoh endpoint to connect to")
    rp.add_argument("--run", default="replay", help="run id to publish under (hil/<run>/...)")
    rp.add_argument("--checks", metavar="SCENARIO", help="evaluate this scenario's checks on the recording instead")
    rp.add_argument("--live", nargs="?", const="", metavar="HOST:PORT",
                    help="serve the recording to Foxglove with playback control (pause, seek, speed) instead")
    rp.set_defaults(fn=cmd_replay)

    rc = sub.add_parser("recover", help="rewrite a recording cut short (a killed run) so that strict MCAP readers open it")
    rc.add_argument("recording", help="recording.mcap or a run folder")
    rc.add_argument("-o", "--output", help="write here instead of rewriting the file in place")
    rc.set_defaults(fn=cmd_recover)


def _add_report(sub) -> None:
    from hil.report.paper import papers

    known = papers()  # the hil.reports entry points: the systems register their papers
    rep = sub.add_parser("report", help=f"a seed paper's tables beside runs ({', '.join(known) or 'none installed'})")
    rep.add_argument("paper", choices=list(known))
    rep.add_argument("runs", nargs="*", help="run folders (default: run every scenario of --scenarios first)")
    rep.add_argument("--scenarios", help="folder of the scenarios to run (default: the paper's own)")
    rep.add_argument("--out", help="output folder (default: runs/<the scenario folder's name>)")
    rep.add_argument("--seeds", type=int, default=10, help="run each single-run scenario on seeds 1..N (default 10), and a "
                                                         "sweep that is one replicate of the experiment (omni's flower) "
                                                         "once a seed: ours is the mean, its 95 %% interval and the range")
    rep.add_argument("--workers", type=int, help="processes running the seeds (default: one per core; 1: in this process); a sweep runs in this "
                                               "process unless given")
    rep.add_argument("-q", "--quiet", action="store_true")
    rep.set_defaults(fn=cmd_report)


def _add_bus(sub) -> None:
    """bus echo|hz, router, node run: the bus and the processes of a run."""
    b = sub.add_parser("bus", help="live introspection")
    b.add_argument("action", choices=["echo", "hz"])
    b.add_argument("key", help="key expression, e.g. 'hil/**' or 'hil/<run>/pid/u'")
    b.add_argument("--connect", action="append", default=[], help="Zenoh endpoint of a run or router (tcp/127.0.0.1:PORT)")
    b.add_argument("--count", type=int, default=0, help="stop after this many samples")
    b.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds")
    b.add_argument("--secret", help="a multi-process run's secret file (its bus.secret), to be let in")
    b.set_defaults(fn=cmd_bus)

    ro = sub.add_parser("router", help="start a Zenoh router for multi-host rigs")
    ro.add_argument("--listen", action="append", default=[], help="endpoint (default tcp/127.0.0.1:7887)")
    ro.add_argument("--config", help="YAML file shaped like a scenario's bus: section (listen, connect, extra: TLS, "
                                     "user/password, access_control)")
    ro.set_defaults(fn=cmd_router)

    n = sub.add_parser("node", help="host one node of a run in this process (used by --layout procs, or on another machine)")
    n.add_argument("action", choices=["run"])
    n.add_argument("--plan", required=True, help="the run's plan file (written by hil run)")
    n.add_argument("--name", required=True, action="append", help="node name (repeat: several nodes in this process)")
    n.add_argument("--connect", action="append", default=[], help="Zenoh endpoint of the run")
    n.add_argument("--secret", help="the run's secret file (default: bus.secret beside the plan)")
    n.set_defaults(fn=cmd_node)


def _add_registered(sub) -> None:
    """Each ``hil.commands`` entry point's ``register(subparsers)``. One that fails to load, or names a command
    there already is, is skipped with a warning: a broken plugin must not take ``hil`` down with it."""
    from importlib.metadata import entry_points

    for ep in sorted(entry_points(group="hil.commands"), key=lambda e: e.name):
        if ep.name in sub.choices:
            console.print(f"warning: command {ep.name!r} of {ep.value} is skipped: hil has a command of that name",
                          markup=False, style="yellow", soft_wrap=True)
            continue
        try:
            ep.load()(sub)
        except Exception as exc:  # a plugin's module may fail any way at import
            console.print(f"warning: command {ep.name!r} ({ep.value}) is unavailable: {type(exc).__name__}: {exc}",
                          markup=False, style="yellow", soft_wrap=True)


def _terminate(signum, frame) -> None:
    """SIGTERM ends a command as Ctrl-C does: outputs written, node processes stopped, exit 130."""
    raise KeyboardInterrupt("terminated")


def main(argv: list[str] | None = None) -> int:
    from hil.scenario.errors import ScenarioError

    args = build_parser().parse_args(argv)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    try:
        return args.fn(args)
    except ScenarioError as exc:
        print_error("error", str(exc))
        return INVALID
    except KeyboardInterrupt:
        console.print("[red]interrupted[/]")
        return INTERRUPTED


def entry() -> None:
    """The ``hil`` command: :func:`main`, then exit. After a watched ``hil run`` the process ends at once: the
    teardown of its modules and objects (~0.05 s of CPU, the last thing a short run waits for) serves nothing."""
    code = main()
    if _WATCHED:
        import logging

        logging.shutdown()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
