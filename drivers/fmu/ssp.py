"""``hil import ssp SYSTEM.ssp -o scenario.yaml``: an SSP 1.0 system of FMUs as a hil scenario.

An ``.ssp`` is a zip: ``SystemStructure.ssd`` (the system: its components, connections and parameter
bindings), the FMUs it names (``resources/*.fmu``) and parameter files (``*.ssv`` values, ``*.ssm``
mappings). The import writes the scenario and, beside it, the FMUs (``<scenario stem>_fmus/``), so the
scenario runs as it is and can be edited like any other:

* each ``Component`` (an FMU) is an ``fmu`` node; a nested ``System`` is flattened, its elements named
  ``<system>_<element>`` (the SSD path is in the node's description); ``implementation`` picks the FMU's
  interface (``CoSimulation`` -> cs, ``ModelExchange`` -> me, ``ScheduledExecution`` -> se);
* each ``Connection`` from a component's output to a component's input becomes a wire, through any number
  of system connectors; a connector's unit must be its FMU variable's unit, and the two ends of a
  connection the same unit (hil does not convert units: a connection between two units is an error);
* ``ParameterBinding`` values (inline ``ssv:ParameterSet`` or an ``.ssv`` file, with an optional
  ``prefix`` and an ``ssm`` mapping, whose ``LinearTransformation`` of a Real is applied) become the
  node's ``parameters`` (variables of causality parameter) or ``start_values`` (the others); a binding
  of a system names ``<element>.<connector>``;
* the ``DefaultExperiment`` gives the ``duration`` (stop - start) and the FMUs' ``start_time``; every node
  steps at ``--period`` (default 1 ms).

What hil cannot express is an :class:`SspError` naming the file, the line and the element: a component
that is no FMU (a nested .ssp/.ssd by reference), a signal dictionary, a transformation on a connection,
a unit conversion, an unknown connector, a parameter the FMU does not have.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from typing import Any

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSM = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
FMU_TYPE = "application/x-fmu-sharedlibrary"
_INTERFACES = {"CoSimulation": "cs", "ModelExchange": "me", "ScheduledExecution": "se", "any": None, None: None}
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")


class SspError(Exception):
    """``file:line: what`` -- an SSP hil cannot import, or a broken one."""

    def __init__(self, file: str, line: int | None, message: str):
        self.file, self.line, self.what = file, line, message
        super().__init__(f"{file}:{line}: {message}" if line else f"{file}: {message}")


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


@dataclass
class _Component:
    node: str                  # the hil node name
    path: str                  # its SSD path, system names and its own joined by "."
    fmu: str                   # member name in the .ssp
    interface: str | None
    line: int
    connectors: dict[str, tuple[str, str | None, int]] = field(default_factory=dict)  # name -> (kind, unit, line)
    values: dict[str, Any] = field(default_factory=dict)


class _Importer:
    def __init__(self, path: str):
        self.path = path
        self.zf = zipfile.ZipFile(path)
        self.components: dict[str, _Component] = {}   # by SSD path
        self.sources: dict[tuple[str, str], tuple[str, str]] = {}   # (owner, connector) <- (owner, connector)
        self.system_paths: set[str] = set()
        self.conn_lines: dict[tuple[str, str], int] = {}

    # -- reading -----------------------------------------------------------------------------------------
    def _xml(self, member: str) -> Any:
        from lxml import etree

        try:
            data = self.zf.read(member)
        except KeyError:
            raise SspError(self.path, None, f"{member} is not in the archive (it has: "
                                            f"{', '.join(sorted(self.zf.namelist()))})") from None
        try:
            return etree.fromstring(data)
        except etree.XMLSyntaxError as exc:
            raise SspError(f"{self.path}!{member}", exc.lineno, f"not well-formed XML: {exc.msg}") from None

    def err(self, el: Any, message: str, member: str = "SystemStructure.ssd") -> SspError:
        return SspError(f"{self.path}!{member}", getattr(el, "sourceline", None), message)

    def run(self) -> dict[str, Any]:
        root = self._xml("SystemStructure.ssd")
        if root.tag != _q(SSD, "SystemStructureDescription"):
            raise self.err(root, f"the root element is {root.tag}, not ssd:SystemStructureDescription (SSP 1.0)")
        self.name = root.get("name") or os.path.splitext(os.path.basename(self.path))[0]
        system = root.find(_q(SSD, "System"))
        if system is None:
            raise self.err(root, "no ssd:System")
        self._system(system, "", "")
        exp = root.find(_q(SSD, "DefaultExperiment"))
        self.start = float(exp.get("startTime", "0")) if exp is not None else 0.0
        self.stop = float(exp.get("stopTime")) if exp is not None and exp.get("stopTime") else None
        return self._check()

    def _system(self, system: Any, prefix: str, rel: str) -> None:
        """``prefix``: the SSD path of the enclosing system and a dot; ``rel``: the same without the root's name
        (the node names)."""
        name = system.get("name", "")
        spath = f"{prefix}{name}" if prefix or name else name
        self.system_paths.add(spath)
        for el in system:
            tag = el.tag if isinstance(el.tag, str) else ""
            if tag == _q(SSD, "SignalDictionaries") or tag == _q(SSD, "SignalDictionaryReference"):
                raise self.err(el, "signal dictionaries are not supported by hil's import")
        elements = system.find(_q(SSD, "Elements"))
        for el in (elements if elements is not None else ()):
            if not isinstance(el.tag, str):
                continue
            if el.tag == _q(SSD, "Component"):
                self._component(el, spath, rel)
            elif el.tag == _q(SSD, "System"):
                self._system(el, f"{spath}.", f"{rel}{el.get('name', '')}.")
            elif el.tag == _q(SSD, "SignalDictionaryReference"):
                raise self.err(el, "signal dictionaries are not supported by hil's import")
            else:
                raise self.err(el, f"element {el.tag.split('}')[-1]} is not supported by hil's import")
        conns = system.find(_q(SSD, "Connections"))
        for c in (conns if conns is not None else ()):
            if not isinstance(c.tag, str):
                continue
            for t in c:
                if isinstance(t.tag, str) and t.tag.startswith(f"{{{SSC}}}") and t.tag.endswith("Transformation"):
                    raise self.err(t, f"connection {self._label(c)}: {t.tag.split('}')[-1]} is not supported "
                                      "(hil wires carry values unchanged)")
            start = f"{spath}.{c.get('startElement')}" if c.get("startElement") else spath
            end = f"{spath}.{c.get('endElement')}" if c.get("endElement") else spath
            key = (end, c.get("endConnector", ""))
            if key in self.sources:
                raise self.err(c, f"connection {self._label(c)}: {key[1]!r} of {key[0]!r} is fed twice")
            self.sources[key] = (start, c.get("startConnector", ""))
            self.conn_lines[key] = c.sourceline
        for binding in system.iterfind(f"{_q(SSD, 'ParameterBindings')}/{_q(SSD, 'ParameterBinding')}"):
            for name, value, line in self._binding(binding):
                owner, _, conn = name.rpartition(".")
                comp = self.components.get(f"{spath}.{owner}") if owner else None
                if comp is None:
                    raise self.err(binding, f"system {spath!r}: parameter {name!r} names no component of it "
                                            "(write <component>.<connector>)")
                comp.values[conn] = value

    @staticmethod
    def _label(c: Any) -> str:
        return (f"{c.get('startElement') or '(system)'}.{c.get('startConnector')} -> "
                f"{c.get('endElement') or '(system)'}.{c.get('endConnector')}")

    def _component(self, el: Any, spath: str, rel: str) -> None:
        name = el.get("name", "")
        kind = el.get("type", FMU_TYPE)
        if kind != FMU_TYPE:
            raise self.err(el, f"component {name!r} is of type {kind!r}: hil imports FMUs ({FMU_TYPE})")
        source = el.get("source", "")
        if source.startswith(("http:", "https:", "file:", "/")) or ".." in source.split("/"):
            raise self.err(el, f"component {name!r}: source {source!r} is not a file inside the .ssp")
        if source not in self.zf.namelist():
            raise self.err(el, f"component {name!r}: {source!r} is not in the archive")
        impl = el.get("implementation")
        if impl not in _INTERFACES:
            raise self.err(el, f"component {name!r}: unknown implementation {impl!r}")
        path = f"{spath}.{name}" if spath else name
        node = f"{rel}{name}".replace(".", "_")
        if any(c.node == node for c in self.components.values()):
            raise self.err(el, f"component {path!r} would be node {node!r}, which another component already is")
        comp = self.components[path] = _Component(node, path, source, _INTERFACES[impl], el.sourceline)
        for c in el.iterfind(f"{_q(SSD, 'Connectors')}/{_q(SSD, 'Connector')}"):
            unit = None
            for t in c:
                if isinstance(t.tag, str) and t.tag.startswith(f"{{{SSC}}}") and t.tag.split("}")[-1] in _TYPES:
                    unit = t.get("unit")
            comp.connectors[c.get("name", "")] = (c.get("kind", ""), unit, c.sourceline)
        for binding in el.iterfind(f"{_q(SSD, 'ParameterBindings')}/{_q(SSD, 'ParameterBinding')}"):
            for pname, value, line in self._binding(binding):
                comp.values[pname] = value

    # -- parameters ----------------------------------------------------------------------------------------
    def _binding(self, binding: Any) -> list[tuple[str, Any, int]]:
        member = "SystemStructure.ssd"
        src = binding.get("source")
        if src:
            if binding.get("type", "application/x-ssp-parameter-set") != "application/x-ssp-parameter-set":
                raise self.err(binding, f"parameter binding of type {binding.get('type')!r} is not supported")
            member = src
            pset = self._xml(src)
        else:
            pset = binding.find(f"{_q(SSD, 'ParameterValues')}/{_q(SSV, 'ParameterSet')}")
            if pset is None:
                return []
        if pset.tag != _q(SSV, "ParameterSet"):
            raise self.err(pset, f"{member}: the root element is not ssv:ParameterSet", member)
        prefix = binding.get("prefix", "")
        mapping = self._mapping(binding)
        out = []
        for p in pset.iterfind(f"{_q(SSV, 'Parameters')}/{_q(SSV, 'Parameter')}"):
            name = p.get("name", "")
            value, kind = None, None
            for t in p:
                if isinstance(t.tag, str) and t.tag.startswith(f"{{{SSV}}}"):
                    kind = t.tag.split("}")[-1]
                    value = _value(kind, t.get("value"))
            if kind is None:
                raise self.err(p, f"parameter {name!r} has no value", member)
            if kind == "Binary":
                raise self.err(p, f"parameter {name!r}: Binary values are not supported", member)
            if prefix:
                if not name.startswith(prefix):
                    continue  # (a binding with a prefix takes only the parameters that start with it)
                name = name[len(prefix):]
            if name in mapping:
                name, factor, offset = mapping[name]
                if (factor, offset) != (1.0, 0.0):
                    if kind != "Real":
                        raise self.err(p, f"parameter {name!r}: a linear transformation of a {kind}", member)
                    value = value * factor + offset
            out.append((name, value, p.sourceline))
        return out

    def _mapping(self, binding: Any) -> dict[str, tuple[str, float, float]]:
        pm = binding.find(_q(SSD, "ParameterMapping"))
        if pm is None:
            return {}
        member = "SystemStructure.ssd"
        if pm.get("source"):
            member = pm.get("source")
            root = self._xml(member)
        else:
            root = pm.find(_q(SSM, "ParameterMapping"))
            if root is None:
                return {}
        out = {}
        for e in root.iterfind(_q(SSM, "MappingEntry")):
            factor, offset = 1.0, 0.0
            for t in e:
                if not isinstance(t.tag, str):
                    continue
                tname = t.tag.split("}")[-1]
                if tname == "LinearTransformation":
                    factor, offset = float(t.get("factor", "1")), float(t.get("offset", "0"))
                elif tname.endswith("Transformation"):
                    raise self.err(t, f"mapping {e.get('source')} -> {e.get('target')}: {tname} is not supported", member)
            out[e.get("source", "")] = (e.get("target", ""), factor, offset)
        return out

    # -- the scenario ---------------------------------------------------------------------------------------
    def _check(self) -> dict[str, Any]:
        from hil.drivers.plant.model import load_model_description, read_variables

        self.variables: dict[str, dict] = {}
        tmp = tempfile.mkdtemp(prefix="hil-ssp-")
        try:  # each FMU's model description, from a copy removed whatever happens
            for path, comp in self.components.items():
                local = self.zf.extract(comp.fmu, tmp)
                try:
                    self.variables[path] = read_variables(load_model_description(local))
                except Exception as exc:
                    raise SspError(f"{self.path}!SystemStructure.ssd", comp.line, f"component {path!r}: {exc}") from None
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        for path, comp in self.components.items():
            variables = self.variables[path]
            for cname, (kind, unit, line) in comp.connectors.items():
                v = variables.get(cname)
                if v is None:
                    raise SspError(f"{self.path}!SystemStructure.ssd", line, f"component {path!r}: connector {cname!r} "
                                   f"is no variable of {comp.fmu}")
                if unit and v.unit and unit != v.unit:
                    raise SspError(f"{self.path}!SystemStructure.ssd", line, f"component {path!r}: connector {cname!r} "
                                   f"has unit {unit!r}, its FMU variable {v.unit!r}")
            for pname in comp.values:
                if pname not in variables:
                    raise SspError(f"{self.path}!SystemStructure.ssd", comp.line, f"component {path!r}: parameter "
                                   f"{pname!r} is no variable of {comp.fmu}")
        wires = []
        for (owner, conn), _ in sorted(self.sources.items()):
            if owner not in self.components:
                continue  # a system connector: followed from the components' inputs
            src = self._source(owner, conn)
            if src is None:
                continue  # fed by a system input that nothing outside feeds: it keeps its start value
            s_comp, s_conn = self.components[src[0]], src[1]
            d_comp = self.components[owner]
            line = self.conn_lines[(owner, conn)]
            for c, cn in ((s_comp, s_conn), (d_comp, conn)):
                if cn not in self.variables[c.path]:
                    raise SspError(f"{self.path}!SystemStructure.ssd", line, f"connection: {c.path!r} has no "
                                   f"variable {cn!r}")
            su = s_comp.connectors.get(s_conn, ("", None, 0))[1] or self.variables[s_comp.path][s_conn].unit
            du = d_comp.connectors.get(conn, ("", None, 0))[1] or self.variables[d_comp.path][conn].unit
            if su and du and su != du:
                raise SspError(f"{self.path}!SystemStructure.ssd", line, f"connection {s_comp.path}.{s_conn} -> "
                               f"{d_comp.path}.{conn}: unit {su!r} to {du!r}; hil does not convert units")
            wires.append(f"{s_comp.node}/{s_conn} -> {d_comp.node}/{conn}")
        return {"wires": wires}

    def _source(self, owner: str, conn: str) -> tuple[str, str] | None:
        seen = set()
        key = (owner, conn)
        while True:
            src = self.sources.get(key)
            if src is None:
                return None
            if src in seen:
                raise SspError(f"{self.path}!SystemStructure.ssd", self.conn_lines[key], "connections form a loop")
            seen.add(src)
            if src[0] in self.components:
                return src
            key = src  # a system connector: what feeds it


def _value(kind: str, text: str | None) -> Any:
    if text is None:
        return None
    if kind == "Real":
        return float(text)
    if kind in ("Integer", "Enumeration"):
        return int(text)
    if kind == "Boolean":
        return text.strip().lower() in ("true", "1")
    return text


def import_ssp(path: str, out: str, *, period: str = "1ms") -> dict[str, Any]:
    """Write the scenario of the SSP at ``path`` to ``out`` (YAML) and its FMUs beside it; return the document."""
    imp = _Importer(path)
    result = imp.run()
    out_dir = os.path.dirname(os.path.abspath(out))
    fmu_dir = os.path.splitext(os.path.basename(out))[0] + "_fmus"
    nodes = []
    for p, comp in imp.components.items():
        variables = imp.variables[p]
        parameters = {k: v for k, v in comp.values.items() if variables[k].causality == "parameter"}
        starts = {k: v for k, v in comp.values.items() if variables[k].causality != "parameter"}
        params: dict[str, Any] = {"fmu": f"{fmu_dir}/{comp.fmu}"}
        if comp.interface:
            params["interface"] = comp.interface
        if parameters:
            params["parameters"] = parameters
        if starts:
            params["start_values"] = starts
        if imp.start:
            params["start_time"] = imp.start
        nodes.append({"name": comp.node, "type": "fmu", "period": period, "params": params})
    if imp.stop is None:
        raise SspError(f"{path}!SystemStructure.ssd", None, "no DefaultExperiment stopTime: give the scenario a duration")
    doc = {"name": imp.name, "description": f"imported from {os.path.basename(path)} (SSP 1.0)",
           "duration": f"{imp.stop - imp.start:g}s", "rig": {"nodes": nodes}, "wiring": result["wires"]}
    for member in sorted({c.fmu for c in imp.components.values()}):  # (the .ssp's own layout, under fmu_dir)
        target = os.path.join(out_dir, fmu_dir, *member.split("/"))
        os.makedirs(os.path.dirname(target), exist_ok=True)
        with imp.zf.open(member) as src, open(target, "wb") as dst:
            shutil.copyfileobj(src, dst)
    from ruamel.yaml import YAML

    yaml = YAML()
    yaml.default_flow_style = False
    with open(out, "w") as f:
        f.write(f"# Imported from {os.path.basename(path)} by `hil import ssp`; the FMUs are in {fmu_dir}/.\n")
        for comp in imp.components.values():
            f.write(f"# node {comp.node}: SSP component {comp.path} ({comp.fmu})\n")
        yaml.dump(doc, f)
    return doc


def scenario_file(path: str) -> str:
    """``hil run SYSTEM.ssp`` (entry point ``hil.scenario_formats``): the SSP imported as by ``hil import ssp``
    into a cache folder named after the archive's SHA-256 (``$HIL_SSP_CACHE``, else
    ``$XDG_CACHE_HOME/hil/ssp``, default ``~/.cache/hil/ssp``), once; returns the scenario's path there."""
    try:
        with open(path, "rb") as f:
            digest = hashlib.file_digest(f, "sha256").hexdigest()[:16]
    except FileNotFoundError:
        raise SspError(path, None, "no such file") from None
    root = os.environ.get("HIL_SSP_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "hil", "ssp")
    folder = os.path.join(root, digest)
    out = os.path.join(folder, os.path.splitext(os.path.basename(path))[0] + ".yaml")
    if os.path.isfile(out):
        return out
    os.makedirs(root, exist_ok=True)
    work = tempfile.mkdtemp(prefix=f".{digest}-", dir=root)  # (renamed into place whole: no half import is seen)
    try:
        try:
            import_ssp(path, os.path.join(work, os.path.basename(out)))
        except zipfile.BadZipFile as exc:
            raise SspError(path, None, f"not a readable SSP archive ({exc})") from None
        try:
            os.rename(work, folder)
        except OSError:  # another process imported it first: theirs is the same
            pass
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return out
