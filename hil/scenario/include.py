"""Scenario fragments: ``include:`` names other YAML files whose contents the scenario builds on.

A fragment is a part of a scenario (devices, nodes, wires, signals, checks ...) kept in a file of its own, such
as the X3D's wiring of plant, autopilot and MAVLink server (``scenarios/fragments/x3d.yaml``). A scenario (or
another fragment) includes one or several, paths relative to its own folder::

    include: fragments/x3d.yaml            # or a list: [fragments/x3d.yaml, fragments/gcs.yaml]

The fragments are merged in order, then the including document over them:

* mappings merge key by key, the includer's value winning (``seed``, ``signals.z_ref``, a node's
  ``params.autopilot.MPC_XY_P``);
* ``rig.nodes`` merge by ``name``: a node the includer names again is merged into the fragment's (its
  ``period``, one parameter), a new name is appended;
* ``rig.devices`` entries are replaced whole (as a rig file replaces them);
* ``wiring``: the includer's wires come after the fragment's, and a wire of the includer to an input that a
  fragment wire feeds replaces that wire (``ctl/thrust -> plant/thrust_cmd`` instead of the autopilot's);
* every other list (``checks``, ``timeline``, ``outputs.plots`` ...) is the fragment's followed by the
  includer's.

Every value remembers the file and path it came from (:class:`Sources`), so an error in a fragment names the
fragment's file, line and path. A cycle of includes, a missing file or a fragment that is not a mapping is a
:class:`~hil.scenario.errors.ScenarioError` at the ``include:`` entry. Relative paths in node parameters
resolve against the top scenario's folder, as if the fragment's text were written there.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hil.scenario.document import Path_, format_path, line_of, load_yaml, to_plain
from hil.scenario.errors import ScenarioError

#: The key that names fragments.
INCLUDE = "include"
#: Fragments may include fragments, this deep.
MAX_DEPTH = 16

#: Where a value came from: (file, its ruamel document for lines, the path in that file).
Where = tuple[str, Any, tuple]
#: A value with the origin of every part of it, by path relative to the value (``()``: the value itself).
Tagged = tuple[Any, dict[tuple, Where]]


class Sources:
    """Where each part of a merged document came from, to name file, line and path in an error."""

    def __init__(self, origins: dict[tuple, Where]):
        self.origins = origins

    def locate(self, path: Path_) -> tuple[str, int | None, str] | None:
        """(file, line, path in that file) of the deepest part of ``path`` the merge recorded."""
        key = tuple(path)
        for n in range(len(key), -1, -1):
            where = self.origins.get(key[:n])
            if where is not None:
                file, raw, src = where
                full = list(src) + list(key[n:])
                return file, line_of(raw, full), format_path(full)
        return None


def expand(raw: Any, file: str) -> tuple[dict[str, Any], Sources | None]:
    """The plain document of ``raw`` (read from ``file``) with its includes merged in; Sources when it had
    any (None: every value is the file's own, at its own path)."""
    doc = to_plain(raw, raw, file)
    if not isinstance(doc, dict) or INCLUDE not in doc:
        return doc, None
    value, origins = _expand(doc, raw, file, (Path(file).resolve(),))
    return value, Sources(origins)


def _expand(doc: dict[str, Any], raw: Any, file: str, stack: tuple[Path, ...]) -> Tagged:
    names = doc.pop(INCLUDE, None)
    own = _tag(doc, (file, raw, ()))
    if names is None:
        return own
    base: Tagged | None = None
    for where, name in _include_list(names, file, raw):
        target = (Path(file).resolve().parent / name).resolve()
        fragment = _read(target, name, stack, file, line_of(raw, where), format_path(where))
        part = _expand(fragment[0], fragment[1], str(target), stack + (target,))
        base = part if base is None else merge(base, part, ())
    return merge(base, own, ()) if base is not None else own


def _include_list(names: Any, file: str, raw: Any) -> list[tuple[Path_, str]]:
    items = [(["include"], names)] if isinstance(names, str) else \
        [(["include", i], n) for i, n in enumerate(names)] if isinstance(names, list) else None
    if not items or any(not isinstance(n, str) or not n for _, n in items):
        raise ScenarioError("include takes a file name or a list of them (relative to this file's folder)",
                            file=file, line=line_of(raw, ["include"]), path="include")
    return items


def _read(target: Path, name: str, stack: tuple[Path, ...], file: str, line: int | None, path: str):
    """A fragment's plain document and its ruamel one; a cycle, a missing file, too deep: errors at the entry."""
    def error(message: str) -> ScenarioError:
        return ScenarioError(message, file=file, line=line, path=path)
    if target in stack:
        chain = " -> ".join(p.name for p in (*stack[stack.index(target):], target))
        raise error(f"include {name!r} is a cycle ({chain})")
    if len(stack) > MAX_DEPTH:
        raise error(f"includes nest deeper than {MAX_DEPTH} files")
    if not target.is_file():
        raise error(f"include {name!r}: no such file ({target})")
    raw = load_yaml(target)
    doc = to_plain(raw, raw, str(target))
    if not isinstance(doc, dict):
        raise error(f"include {name!r}: a fragment is a mapping (rig, wiring, signals, checks ...)")
    return doc, raw


def _tag(value: Any, where: Where) -> Tagged:
    """``value`` with every part of it from ``where`` (its file, at the path it has there)."""
    file, raw, src = where
    origins: dict[tuple, Where] = {(): where}
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for k, v in items:
        for p, w in _tag(v, (file, raw, src + (k,)))[1].items():
            origins[(k, *p)] = w
    return value, origins


def _part(t: Tagged, key: Any) -> Tagged:
    value, origins = t
    return value[key], {p[1:]: w for p, w in origins.items() if p and p[0] == key}


def _build(container: Any, parts: list[tuple[Any, Tagged]], where: Where) -> Tagged:
    """A dict or list of tagged parts, placed at the keys given (a list's in order)."""
    origins: dict[tuple, Where] = {(): where}
    for key, (value, sub) in parts:
        if isinstance(container, dict):
            container[key] = value
        else:
            container.append(value)
        for p, w in sub.items():
            origins[(key, *p)] = w
    return container, origins


def merge(base: Tagged, over: Tagged, path: tuple) -> Tagged:
    """``over`` merged onto ``base`` at ``path`` of the document (the rules in the module's docstring)."""
    a, b = base[0], over[0]
    if isinstance(a, dict) and isinstance(b, dict):
        parts = []
        for k in a:
            if k in b and not (path == ("rig", "devices")):
                parts.append((k, merge(_part(base, k), _part(over, k), path + (k,))))
            else:
                parts.append((k, _part(over if k in b else base, k)))
        parts += [(k, _part(over, k)) for k in b if k not in a]
        return _build({}, parts, over[1][()])
    if isinstance(a, list) and isinstance(b, list):
        if path == ("rig", "nodes"):
            return _merge_nodes(base, over)
        keep = range(len(a))
        if path == ("wiring",):
            fed = {_destination(w) for w in b} - {None}
            keep = [i for i in keep if _destination(a[i]) not in fed]
        parts = [_part(base, i) for i in keep] + [_part(over, i) for i in range(len(b))]
        return _build([], list(enumerate(parts)), over[1][()])
    return over


def _merge_nodes(base: Tagged, over: Tagged) -> Tagged:
    """Nodes by name: the includer's node of a fragment's name merged into it, new names appended."""
    a, b = base[0], over[0]
    by_name = {n.get("name"): i for i, n in enumerate(b) if isinstance(n, dict) and n.get("name") is not None}
    used, parts = set(), []
    for i, node in enumerate(a):
        j = by_name.get(node.get("name")) if isinstance(node, dict) else None
        if j is None:
            parts.append(_part(base, i))
        else:
            used.add(j)
            parts.append(merge(_part(base, i), _part(over, j), ("rig", "nodes", i)))
    parts += [_part(over, j) for j in range(len(b)) if j not in used]
    return _build([], list(enumerate(parts)), over[1][()])


def _destination(wire: Any) -> str | None:
    """The input a wire feeds (``a/b -> c/d`` or ``{from: a/b, to: c/d}``), None if it is not a wire."""
    if isinstance(wire, str) and "->" in wire:
        return wire.partition("->")[2].strip()
    if isinstance(wire, dict) and isinstance(wire.get("to"), str):
        return wire["to"].strip()
    return None
