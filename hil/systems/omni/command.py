"""``hil calibrate RUNS|SCENARIO`` (Palacín et al. 2022's calibration of the omni base), registered through the
``hil.commands`` entry-point group (pyproject.toml): :func:`register` adds the subcommand to ``hil``'s parser.

A system sits above the framework, the CLI included: it prints and loads scenarios with ``hil.cli``'s
helpers, as every ``hil`` command does.
"""

from __future__ import annotations

import argparse
import os

from hil.runner.run import FAILED, INVALID, PASSED


def register(sub: argparse._SubParsersAction) -> None:
    ca = sub.add_parser("calibrate", help="fit the omni base's kinematics on recorded flower runs (Palacin et al. 2022)")
    ca.add_argument("runs", help="a sweep folder of flower runs, or a scenario whose sweep runs first "
                                 "(scenarios/omni_calibration/flower.yaml)")
    ca.add_argument("--strategies", default="STA,STB,STC,STD,STE", help="training subsets (default: all five)")
    ca.add_argument("--methods", default="de,ls", help="de (differential evolution, for the paper's GA), "
                                                       "ls (bounded least squares, for its Fmin)")
    ca.add_argument("--train-reps", type=int, help="repetitions per trajectory that train (default: half; the rest validate)")
    ca.add_argument("--reps", help="training repetitions per fit, e.g. 1,5 (default: 1 and every training one)")
    ca.add_argument("--seed", type=int, default=0, help="seed of the differential evolution")
    ca.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", help="override in the scenario")
    ca.add_argument("--workers", type=int, help="the sweep's worker processes (1: in this process; default: one per core)")
    ca.add_argument("--out", help="where calibration.md/.json go (default: the runs folder)")
    ca.add_argument("-q", "--quiet", action="store_true")
    ca.set_defaults(fn=cmd_calibrate)


def cmd_calibrate(args) -> int:
    """``hil calibrate RUNS|SCENARIO``: fit the omni base's nine kinematic parameters on the paper's training
    subsets of recorded flower runs, validate on the held-out ones, print and write the table. Given a
    scenario, its sweep runs first (into OUT/runs)."""
    from hil import cli

    from . import runs as report
    from .calibration import calibrate
    from .kinematics import STRATEGIES

    source = args.runs
    if source.endswith((".yaml", ".yml")) and os.path.isfile(source):
        from hil.sweep import run_sweep

        args.scenario = source
        loaded = cli.load_scenario(args)
        out_dir = args.out or cli.default_out(loaded.scenario.name + "-calibration")
        source = os.path.join(out_dir, "runs")
        res = run_sweep(loaded, source, workers=args.workers, console=cli.console, progress=not args.quiet)
        if res.exit_code not in (PASSED, FAILED):
            cli.print_error("error", f"the sweep of {args.scenario} did not finish every run (exit {res.exit_code})")
            return res.exit_code
    out_dir = args.out or source
    strategies = [s.strip() for s in args.strategies.split(",") if s.strip()]
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = [s for s in strategies if s not in STRATEGIES] + [m for m in methods if m not in ("de", "ls")]
    if unknown:
        cli.print_error("error", f"unknown strategy or method {', '.join(unknown)} (strategies: {', '.join(STRATEGIES)}; "
                                 "methods: de, ls)")
        return INVALID
    try:
        runs, minv, planted = report.read_runs(source)
        reps = [int(z) for z in args.reps.split(",")] if args.reps else None
        table = calibrate(runs, minv, strategies=strategies, methods=methods, train_reps=args.train_reps,
                          reps=reps, seed=args.seed, planted=planted)
    except (OSError, ValueError) as exc:
        cli.print_error("error", str(exc))
        return INVALID
    md, js = report.write(table, runs, out_dir)
    if not args.quiet:
        cli.out.print("\n".join(report.table_markdown(table)), markup=False, soft_wrap=True)
    cli.out.print(f"{len(runs)} runs; table in {md} and {js}", markup=False, soft_wrap=True)
    return PASSED
