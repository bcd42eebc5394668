"""The FMU driver's subcommands, registered through the ``hil.commands`` entry-point group (pyproject.toml):
``hil fmu info PATH`` (:mod:`.info`) and ``hil import ssp SYSTEM.ssp -o scenario.yaml`` (:mod:`.ssp`).

Each ``register_*`` takes the ``hil`` parser's subparsers and adds its subcommand, whose ``fn(args)``
returns the exit code. A driver sits below the CLI, so it prints with rich itself rather than through
``hil.cli``.
"""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.text import Text

#: hil's exit code for invalid input (``hil.runner.run.INVALID``; a driver does not import the runner).
INVALID = 2

_out = Console(highlight=False)
_err = Console(stderr=True, highlight=False)


def _error(text: str) -> None:
    """``error: text`` on stderr, verbatim (no markup) and unwrapped, as every hil command prints one."""
    _err.print(Text.assemble(("error:", "red"), " ", text), soft_wrap=True)


def register_fmu(sub: argparse._SubParsersAction) -> None:
    f = sub.add_parser("fmu", help="FMU tools")
    f.add_argument("action", choices=["info"])
    f.add_argument("path")
    f.set_defaults(fn=cmd_fmu)


def cmd_fmu(args) -> int:
    from .info import info

    return info(args.path, console=_out)


def register_import(sub: argparse._SubParsersAction) -> None:
    im = sub.add_parser("import", help="a system from another tool as a scenario: ssp (SSP 1.0, FMUs)")
    im.add_argument("format", choices=["ssp"])
    im.add_argument("path", help="the .ssp file")
    im.add_argument("-o", "--out", required=True, help="the scenario YAML to write (its FMUs go beside it)")
    im.add_argument("--period", default="1ms", help="every node's period (default 1ms)")
    im.set_defaults(fn=cmd_import)


def cmd_import(args) -> int:
    """``hil import ssp SYSTEM.ssp -o scenario.yaml``: exit 0, or 2 with ``file:line: what`` for what hil
    cannot express (:mod:`.ssp`)."""
    import zipfile

    from .ssp import SspError, import_ssp

    try:
        doc = import_ssp(args.path, args.out, period=args.period)
    except SspError as exc:
        _error(str(exc))
        return INVALID
    except (OSError, zipfile.BadZipFile) as exc:
        _error(f"{args.path}: {exc}")
        return INVALID
    _out.print(Text(f"{args.out}: {len(doc['rig']['nodes'])} fmu node(s), {len(doc['wiring'])} wire(s), "
                    f"duration {doc['duration']}"))
    return 0
