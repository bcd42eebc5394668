"""Key layout: ``hil/<run>/<node>/<port>`` for data; ``hil/<run>/@<kind>/<node>`` for the framework's own traffic."""

from __future__ import annotations

import re

ROOT = "hil"
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")


def check_name(name: str, what: str = "name") -> str:
    """Node and port names become key-expression chunks: no '/', '*', '$', '?', '#' or '@'."""
    if not _NAME.match(name):
        raise ValueError(f"{what} {name!r} must start with a letter or '_' and hold only letters, digits, '_', '-', '.'")
    return name


def data_key(run: str, node: str, port: str) -> str:
    return f"{ROOT}/{run}/{node}/{port}"


def run_data(run: str) -> str:
    """Every data sample of a run (the framework's own @-keys stay out of this)."""
    return f"{ROOT}/{run}/*/*"


def control_key(run: str, kind: str, node: str = "") -> str:
    """Framework traffic: step grants (@step), acknowledgements (@ack), liveliness (@alive), status (@status)."""
    return f"{ROOT}/{run}/@{kind}/{node}" if node else f"{ROOT}/{run}/@{kind}"


def split_data_key(key: str) -> tuple[str, str, str]:
    """``hil/r/n/p`` -> (run, node, port)."""
    parts = str(key).split("/")
    if len(parts) != 4 or parts[0] != ROOT:
        raise ValueError(f"not a hil data key: {key!r}")
    return parts[1], parts[2], parts[3]
