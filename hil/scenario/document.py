"""A YAML document that remembers where each value came from, so errors can name file and line."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap, CommentedSeq
from ruamel.yaml.error import MarkedYAMLError

from hil.scenario.errors import ScenarioError

Path_ = list[str | int]


def load_yaml(path: str | Path) -> Any:
    """Round-trip YAML (positions kept). A syntax error becomes a ScenarioError with its line."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario: {exc.strerror}", file=str(path)) from None
    try:
        return YAML(typ="rt").load(text)
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else None
        raise ScenarioError(f"YAML syntax error: {exc.problem or exc.context}", file=str(path), line=line) from None


def to_plain(node: Any) -> Any:
    """ruamel containers and scalars -> plain dicts, lists, str, int, float, bool."""
    if isinstance(node, dict):
        return {str(k): to_plain(v) for k, v in node.items()}
    if isinstance(node, list):
        return [to_plain(v) for v in node]
    if isinstance(node, bool) or node is None:
        return node
    if isinstance(node, int):
        return int(node)
    if isinstance(node, float):
        return float(node)
    if isinstance(node, str):
        return str(node)
    return node


def line_of(doc: Any, path: Path_) -> int | None:
    """The 1-based line of the deepest part of ``path`` that the document holds."""
    line, node = None, doc
    for part in path:
        try:
            if isinstance(node, CommentedMap) and part in node:
                line = node.lc.value(part)[0] + 1 if not isinstance(node[part], (dict, list)) else node.lc.key(part)[0] + 1
                node = node[part]
            elif isinstance(node, CommentedSeq) and isinstance(part, int) and 0 <= part < len(node):
                line = node.lc.item(part)[0] + 1
                node = node[part]
            else:
                break
        except (KeyError, AttributeError, TypeError, IndexError):
            break
    if line is None and hasattr(doc, "lc"):
        line = doc.lc.line + 1
    return line


def format_path(path: Path_) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


_MSGSPEC_PATH = re.compile(r" - at `\$(.*)`$")
_SEGMENT = re.compile(r"\.([^.\[\]]+)|\[(\d+)\]")


def split_msgspec_error(message: str) -> tuple[str, Path_]:
    """``"Expected `int`, got `str` - at `$.rig.nodes[2].period`"`` -> (text, ['rig', 'nodes', 2, 'period'])."""
    m = _MSGSPEC_PATH.search(message)
    if not m:
        return message, []
    parts: Path_ = [g1 if g1 else int(g2) for g1, g2 in _SEGMENT.findall(m.group(1))]
    return message[: m.start()], parts
