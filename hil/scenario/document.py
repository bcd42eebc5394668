"""A YAML document that remembers where each value came from, so errors can name file and line.

Reading is bounded before anything is built: the file's size, its nesting depth and the number of values
its aliases expand to are checked on the parser's event stream, so an alias bomb or a 10,000-deep list
is an error with a line, not a hang, a RecursionError or the OOM killer.
"""

from __future__ import annotations

import codecs
import datetime
import re
from pathlib import Path
from typing import Any

from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap, CommentedSeq, TaggedScalar
from ruamel.yaml.error import MarkedYAMLError, YAMLError
from ruamel.yaml.events import AliasEvent, CollectionEndEvent, CollectionStartEvent, NodeEvent

from hil.scenario.errors import ScenarioError

Path_ = list[str | int]

#: Bounds on what a scenario may be: generous for any real rig, small enough to fail fast on a bomb.
MAX_BYTES = 8 * 1024 * 1024
MAX_DEPTH = 64
MAX_VALUES = 200_000  # every scalar and collection, aliases counted at every use

#: The tags a scenario may carry: YAML's core schema (no !!binary, !!set, !!python/..., or !local tags).
_CORE_TAGS = {f"tag:yaml.org,2002:{t}" for t in ("str", "int", "float", "bool", "null", "seq", "map")}
_BOMS = ((codecs.BOM_UTF32_LE, "utf-32"), (codecs.BOM_UTF32_BE, "utf-32"), (codecs.BOM_UTF8, "utf-8-sig"),
         (codecs.BOM_UTF16_LE, "utf-16"), (codecs.BOM_UTF16_BE, "utf-16"))


def decode_text(data: bytes, file: str) -> str:
    """UTF-8 (YAML's default), or UTF-16/32 when the file starts with their byte-order mark."""
    encoding = next((enc for bom, enc in _BOMS if data.startswith(bom)), "utf-8")
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1 if encoding == "utf-8" else None
        raise ScenarioError(f"not {encoding.upper().replace('-SIG', '')} text: byte 0x{data[exc.start]:02x} "
                            f"at offset {exc.start} cannot be decoded (save the file as UTF-8)",
                            file=file, line=line) from None


def _check_events(yaml: YAML, text: str, file: str) -> None:
    """Depth, alias expansion, recursion and tags, from the event stream (the parser is iterative)."""
    sizes: dict[str, int] = {}  # anchor -> how many values it stands for
    open_: list[tuple[str | None, int]] = []  # the collections being read: (anchor, values so far)
    total = 0
    for ev in yaml.parse(text):
        line = ev.start_mark.line + 1 if ev.start_mark is not None else None
        if isinstance(ev, AliasEvent):
            if ev.anchor not in sizes:
                what = "refers to itself" if any(a == ev.anchor for a, _ in open_) else "is not defined before it"
                raise ScenarioError(f"alias *{ev.anchor} {what}", file=file, line=line)
            count = sizes[ev.anchor]
        elif isinstance(ev, CollectionEndEvent):
            anchor, count = open_.pop()
            if anchor is not None:
                sizes[anchor] = count
        elif isinstance(ev, NodeEvent):
            tag = getattr(ev, "tag", None)
            if tag is not None and tag not in _CORE_TAGS and tag != "!":
                shown = "!!" + tag[len("tag:yaml.org,2002:"):] if tag.startswith("tag:yaml.org,2002:") else tag
                raise ScenarioError(f"YAML tag {shown} is not supported in a scenario (plain values only)",
                                    file=file, line=line)
            if isinstance(ev, CollectionStartEvent):
                if len(open_) >= MAX_DEPTH:
                    raise ScenarioError(f"nested deeper than {MAX_DEPTH} levels", file=file, line=line)
                open_.append((ev.anchor, 1))
                continue
            count = 1
            if ev.anchor is not None:
                sizes[ev.anchor] = 1
        else:
            continue
        total += count
        if total > MAX_VALUES:
            raise ScenarioError(f"the document expands to more than {MAX_VALUES:,} values (aliases count at "
                                "every use)", file=file, line=line)
        if open_:
            anchor, n = open_[-1]
            open_[-1] = (anchor, n + count)


def load_yaml(path: str | Path) -> Any:
    """Round-trip YAML (positions kept). Every way the file can be bad becomes a ScenarioError with its line."""
    path = Path(path)
    file = str(path)
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario: {exc.strerror}", file=file) from None
    if len(data) > MAX_BYTES:
        raise ScenarioError(f"larger than {MAX_BYTES // (1024 * 1024)} MiB: not a scenario", file=file)
    text = decode_text(data, file)
    yaml = YAML(typ="rt")
    try:
        _check_events(yaml, text, file)
        return YAML(typ="rt").load(text)
    except ScenarioError:
        raise
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else None
        raise ScenarioError(f"YAML syntax error: {exc.problem or exc.context}", file=file, line=line) from None
    except YAMLError as exc:  # the reader's: a control character or other unprintable one
        position = getattr(exc, "position", None)
        line = text[:position].count("\n") + 1 if isinstance(position, int) else None
        name = getattr(exc, "name", None)
        char = getattr(exc, "character", None)
        problem = (f"character U+{char:04X} is not allowed in YAML (control characters are not text)"
                   if name is not None and isinstance(char, int) else str(exc).splitlines()[0])
        raise ScenarioError(f"YAML error: {problem}", file=file, line=line) from None
    except (ValueError, TypeError, OverflowError) as exc:  # a constructor's (e.g. `!!int abc`)
        raise ScenarioError(f"YAML error: {exc}", file=file) from None


def to_plain(node: Any, doc: Any = None, file: str | None = None, path: Path_ | None = None) -> Any:
    """ruamel containers and scalars -> plain dicts, lists, str, int, float, bool, None.

    A key that is not a scalar, or a value of another type (a date written as ``2024-01-01`` becomes its
    text), is a ScenarioError at its path when ``doc`` (the ruamel document, for lines) is given."""
    path = [] if path is None else path
    if isinstance(node, dict):
        out = {}
        for k, v in node.items():
            if isinstance(k, (dict, list, tuple, set)) or k is None:
                raise _bad(f"a mapping key must be a plain name, got {type(k).__name__} {k!r}"[:200], doc, file, path)
            key = _text(str(k), doc, file, path)
            out[key] = to_plain(v, doc, file, path + [key])
        return out
    if isinstance(node, (list, tuple)):
        return [to_plain(v, doc, file, path + [i]) for i, v in enumerate(node)]
    if isinstance(node, bool) or node is None:
        return node
    if isinstance(node, int):
        return int(node)
    if isinstance(node, float):
        return float(node)
    if isinstance(node, str):
        return _text(str(node), doc, file, path)
    if isinstance(node, (datetime.date, datetime.datetime)):
        return node.isoformat()
    if isinstance(node, TaggedScalar) and str(getattr(node.tag, "value", node.tag)) == "tag:yaml.org,2002:str":
        return str(node.value)  # `!!str 5`: round-trip YAML keeps the tag; the value is the text
    raise _bad(f"a {type(node).__name__} is not a scenario value (write plain YAML)", doc, file, path)


_SURROGATE = re.compile("[\ud800-\udfff]")


def _text(text: str, doc: Any, file: str | None, path: Path_) -> str:
    """Text as it came, unless it holds a lone surrogate (YAML's ``"\ud800"`` escape): that is no character
    and cannot be written anywhere as UTF-8."""
    if not text.isascii() and (m := _SURROGATE.search(text)):
        raise _bad(f"text holds U+{ord(m.group()):04X}, a lone surrogate (half of a UTF-16 pair), which is not "
                   "a character", doc, file, path)
    return text


def _bad(message: str, doc: Any, file: str | None, path: Path_) -> ScenarioError:
    return ScenarioError(message, file=file, line=line_of(doc, path) if doc is not None else None,
                         path=format_path(path) or None)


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
