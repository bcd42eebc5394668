"""Load a scenario: YAML -> overrides (rig file, ``--set``) -> typed Scenario -> semantic checks.

Every mistake becomes a :class:`ScenarioError` naming file, line and the path in the document.
"""

from __future__ import annotations

import contextlib
import copy
import itertools
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Mapping
from typing import Any

import msgspec
from ruamel.yaml import YAML

from hil import devices as device_kinds
from hil import registry
from hil.bus.keys import check_name
from hil.devices import ResolvedDevice, RunInfo
from hil.engine.host import NodeHost
from hil.engine.watchdog import Watchdog
from hil.engine.system import Member
from hil.node import NodeContext, NodeError
from hil.scenario.document import Path_, format_path, line_of, load_yaml, split_msgspec_error, to_plain
from hil.scenario.errors import ScenarioError
from hil.scenario.formats import scenario_file
from hil.scenario.include import Sources, expand
from hil.scenario.schema import Link, NodeSpec, Scenario, Signal, Sweep
from hil.scenario.timeline import EventError, build_profiles
from hil.time.duration import to_ns
from hil.time.realtime import parse_share

TIMELINE = "timeline"  # the reserved name of the node that publishes the timeline's signals


@dataclass
class Loaded:
    """A validated scenario and what it came from."""

    scenario: Scenario
    file: str
    base_dir: str
    document: dict[str, Any]  # plain, after overrides: what the run writes as the resolved scenario
    links: list[Link]
    node_classes: dict[str, type]
    node_params: dict[str, Any]
    raw: Any = None
    #: Device name -> (kind, typed configuration of that kind).
    device_configs: dict[str, tuple[str, Any]] = None  # type: ignore[assignment]
    #: Node name -> its ports and devices as declared in setup (``Node.manifest()``), the timeline's too.
    manifests: dict[str, dict[str, Any]] = None  # type: ignore[assignment]
    #: The ``sweep:`` section in its full form (empty params when there is none).
    sweep: Sweep = None  # type: ignore[assignment]
    #: Where each value came from when the scenario includes fragments (None: all from ``file``).
    sources: Sources | None = None

    def emulated(self, device: str) -> bool:
        kind, config = self.device_configs[device]
        return device_kinds.kind(kind).emulated(config)

    def make_timeline(self, ctx: NodeContext | None = None):
        from hil.scenario.timeline import Timeline

        return Timeline(self.scenario, ctx=ctx)

    def error(self, message: str, path: Path_) -> ScenarioError:
        """A ScenarioError at a place in this scenario's document (file and line when known)."""
        return _Validator(self.file, self.raw if self.raw is not None else self.document,
                          self.sources).error(message, path)

    @property
    def active_nodes(self) -> list[NodeSpec]:
        """The nodes that run: an emulator only while its device is emulated."""
        return [n for n in self.scenario.rig.nodes if n.emulates is None or self.emulated(n.emulates)]


def parse_value(text: str) -> Any:
    """A ``--set`` value as YAML: ``5`` -> 5, ``0.5`` -> 0.5, ``[1, 2]`` -> list, ``10ms`` -> '10ms'."""
    try:
        return to_plain(YAML(typ="safe").load(text))
    except ScenarioError as exc:
        raise ScenarioError(f"value {text!r}: {exc.message}") from None
    except Exception as exc:  # any way the YAML parser rejects the text
        raise ScenarioError(f"value {text!r} is not YAML: {str(exc).splitlines()[0]}") from None


def _walk(doc: Any, parts: list[str], create: bool = True) -> tuple[Any, Any]:
    """The container and key a dotted path points at; list items by index or by their ``name``."""
    node = doc
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if part.isdigit():
                key: Any = int(part)
            else:
                matches = [j for j, item in enumerate(node) if isinstance(item, dict) and item.get("name") == part]
                if not matches:
                    raise KeyError(part)
                key = matches[0]
        else:
            key = part
            if not isinstance(node, dict):
                raise KeyError(part)
            if key not in node and not last:
                if not create:
                    raise KeyError(part)
                node[key] = {}
        if last:
            return node, key
        node = node[key]
    raise KeyError("")


def apply_override(doc: dict, path: str, value: Any) -> None:
    parts = path.replace("[", ".").replace("]", "").split(".")
    try:
        container, key = _walk(doc, parts)
        container[key] = value
    except (KeyError, IndexError, TypeError):
        raise ScenarioError(f"--set {path}: no such place in the scenario", path=path) from None


def parse_wire(text: str) -> Link:
    src, arrow, dst = text.partition("->")
    if not arrow:
        raise ValueError(f"a wire is 'node/output -> node/input', got {text!r}")
    return Link(source=src.strip(), to=dst.strip())


def split_port(ref: str) -> tuple[str, str]:
    node, sep, port = ref.partition("/")
    if not sep or not node or not port:
        raise ValueError(f"expected 'node/port', got {ref!r}")
    return node, port


class _Validator:
    def __init__(self, file: str, raw: Any, sources: Sources | None = None):
        self.file, self.raw, self.sources = file, raw, sources

    def error(self, message: str, path: Path_, prefix: Path_ = ()) -> ScenarioError:
        path = list(prefix) + list(path)
        found = self.sources.locate(path) if self.sources is not None else None
        if found is not None:  # a value from an included fragment: its file, line and path there
            file, line, where = found
            return ScenarioError(message, file=file, line=line, path=where)
        return ScenarioError(message, file=self.file, line=line_of(self.raw, path), path=format_path(path))

    def convert(self, data: Any, typ: Any, prefix: Path_) -> Any:
        try:
            return msgspec.convert(data, typ)
        except msgspec.ValidationError as exc:
            text, sub = split_msgspec_error(str(exc))
            raise self.error(*_field_named(text, data, sub), prefix) from None


def _field_named(text: str, data: Any, path: Path_) -> tuple[str, Path_]:
    """A struct's own check says ``"field.key: problem"``: point the path at that field, so the error
    shows its line."""
    node = data
    for part in path:
        try:
            node = node[part]
        except (KeyError, IndexError, TypeError):
            return text, path
    head, sep, rest = text.partition(": ")
    parts = head.split(".") if sep else []
    found: Path_ = []
    for part in parts:
        if not (isinstance(node, dict) and part in node):
            break
        found.append(part)
        node = node[part]
    if not found or len(found) != len(parts):
        return text, path
    return rest, path + found


def load(path: str | Path, *, rig: str | Path | None = None, overrides: list[str] = (),
         allow_import: bool = True) -> Loaded:
    """Load and validate a scenario file, with an optional rig file and ``PATH=VALUE`` overrides.

    ``allow_import=False``: node types must be registered ones; a ``module:Class`` type (or a module a
    node's parameters name, through ``registry.import_module``) is refused rather than imported (importing
    runs the module's code: ``hil validate --no-import`` for untrusted files). A file in another format
    (``.ssp``) is converted to a scenario first (``formats.py``)."""
    path = scenario_file(path)
    file = str(path)
    raw = load_yaml(path)
    if not isinstance(raw, dict):
        raise ScenarioError("a scenario is a mapping with name, duration, rig, ...", file=file, line=1)
    doc, sources = expand(raw, file)  # fragments (include:) merged in, each value's origin kept
    if rig is not None:
        rig_raw = load_yaml(rig)
        rig_doc = to_plain(rig_raw, rig_raw, str(rig))
        under = isinstance(rig_doc, dict) and "devices" in rig_doc
        devices = rig_doc.get("devices") if under else rig_doc
        if not isinstance(devices, dict):
            raise ScenarioError("a rig file maps device names to devices (optionally under 'devices:')", file=str(rig))
        rig_v = _Validator(str(rig), rig_raw)
        for name, dev in devices.items():  # mistakes in the rig file are reported against the rig file
            _device_config(rig_v, dev, (["devices"] if under else []) + [name])
        doc.setdefault("rig", {}).setdefault("devices", {}).update(devices)
    for item in overrides:
        key, eq, value = item.partition("=")
        if not eq:
            raise ScenarioError(f"--set takes PATH=VALUE, got {item!r}")
        apply_override(doc, key.strip(), parse_value(value))
    return validate(doc, file=file, raw=raw, allow_import=allow_import, sources=sources)


def _device_config(v: "_Validator", entry: Any, where: Path_) -> tuple[str, Any]:
    """A rig entry as its kind's typed configuration (errors name file, line and path)."""
    try:
        name = device_kinds.kind_of(entry)
        kind = device_kinds.kind(name)
    except (ValueError, LookupError) as exc:
        raise v.error(str(exc), where) from None
    return name, v.convert(entry, kind.Config, where)


def resolve_devices(loaded: "Loaded", run: RunInfo, settings: Mapping[str, dict] | None = None) -> dict[str, ResolvedDevice]:
    """Every device of the rig as nodes see it in this run and layout (each kind resolves its own). In the
    procs layout a device whose users all share one process is resolved as in one process (an emulated
    CAN bus then stays a python-can virtual bus instead of crossing loopback UDP). ``settings``: what the
    runner resolved (by device name), which every node process of the run must see the same."""
    users: dict[str, set[str]] = {}
    if run.layout != "inproc" and loaded.manifests:
        for spec in loaded.active_nodes:
            for dev in loaded.manifests.get(spec.name, {}).get("devices", {}):
                users.setdefault(dev, set()).add("@external/" + spec.name if spec.external else spec.process or spec.name)
    out = {}
    for name, (kind_name, config) in loaded.device_configs.items():
        kind = device_kinds.kind(kind_name)
        here = RunInfo(run.run_id, "inproc", run.validating) if len(users.get(name, ())) == 1 else run
        resolved = settings[name] if settings and name in settings else _resolve(loaded, kind, name, config, here)
        out[name] = ResolvedDevice(name, kind_name, kind.emulated(config), resolved, kind)
    return out


def _resolve(loaded: "Loaded", kind: device_kinds.DeviceKind, name: str, config: Any, run: RunInfo) -> dict[str, Any]:
    """A kind's resolution of one device, guarded like a node's hooks: whatever it raises (a bad address, a
    name that does not resolve) is a scenario error at the device's entry, naming file and line."""
    try:
        return kind.resolve(name, config, run)
    except Exception as exc:
        why = str(exc) if isinstance(exc, (ValueError, LookupError, OSError)) else f"{type(exc).__name__}: {exc}"
        v = _Validator(loaded.file, loaded.raw if loaded.raw is not None else loaded.document, loaded.sources)
        raise v.error(f"device {name!r} ({kind.name}): {why}", ["rig", "devices", name]) from None


#: The run that validation declares nodes for: one process, nothing opened.
VALIDATION_RUN = RunInfo("validate", "inproc", validating=True)


#: At most this many runs in one sweep (its values crossed or zipped, times its seeds).
MAX_SWEEP_POINTS = 10_000


def validate(doc: dict[str, Any], *, file: str = "<scenario>", raw: Any = None, allow_import: bool = True,
             sweep: bool = True, manifests: dict[str, dict[str, Any]] | None = None,
             sources: Sources | None = None) -> Loaded:
    """A plain scenario document checked and typed. ``sweep``: also check every sweep value on its own.
    ``allow_import=False``: no user module is imported (node types, model factories: see ``load``).
    ``manifests``: every node's as an earlier validation of this document declared them (a node process
    of a run: the plan carries them), so that no node is declared here. ``sources``: where the values of a
    document with fragments came from (``include.expand``), for errors."""
    with contextlib.nullcontext() if allow_import else registry.no_user_imports():
        return _validate(doc, file, raw, sweep, manifests, sources)


def _validate(doc: dict[str, Any], file: str, raw: Any, sweep: bool,
              manifests: dict[str, dict[str, Any]] | None = None, sources: Sources | None = None) -> Loaded:
    v = _Validator(file, raw if raw is not None else doc, sources)
    base_dir = str(Path(file).resolve().parent) if file != "<scenario>" else "."
    scn, device_configs = _typed(v, doc)
    _check_settings(v, scn)
    classes, params = _check_nodes(v, scn, base_dir)
    loaded = Loaded(scn, file, base_dir, doc, [], classes, params, raw, device_configs, {}, sources=sources)
    validation_devices = resolve_devices(loaded, VALIDATION_RUN)
    links, fed = _check_links(v, scn)
    _check_timeline(v, loaded, validation_devices, fed)
    if scn.acceptance is not None and scn.acceptance.metric is not None:
        raise v.error("a scenario-wide acceptance states a pass rate (pass_rate: 0.95); a bound on a metric "
                      "belongs to its check (checks[i].acceptance)", ["acceptance", "metric"])
    loaded.sweep = _sweep(v, scn, doc, file, raw, sweep)

    loaded.links = links
    if manifests is None:
        _declare(v, loaded, validation_devices)
    else:
        loaded.manifests = dict(manifests)
    _check_wiring(v, loaded)
    return loaded


def _typed(v: _Validator, doc: dict[str, Any]) -> tuple[Scenario, dict[str, tuple[str, Any]]]:
    """The document as a Scenario, and each rig device as its kind's typed configuration."""
    # msgspec names a bad mapping value only as `[...]`: check named entries one by one to name them.
    signals = doc.get("signals") if isinstance(doc, dict) else None
    if isinstance(signals, dict):
        for name, value in signals.items():
            v.convert(value, Signal, ["signals", name])
    rig = doc.get("rig") if isinstance(doc, dict) else None
    raw_devices = rig.get("devices") if isinstance(rig, dict) else None
    device_configs: dict[str, tuple[str, Any]] = {}
    if isinstance(raw_devices, dict):
        for name, value in raw_devices.items():
            device_configs[str(name)] = _device_config(v, value, ["rig", "devices", name])
    return v.convert(doc, Scenario, []), device_configs


def _check_settings(v: _Validator, scn: Scenario) -> None:
    """The scenario's name, durations, real-time and bus settings, and signal names."""
    _check(v, lambda: check_name(scn.name, "scenario name"), ["name"])  # a key part and a folder name
    for field in ("duration", "timeline_period"):
        value = getattr(scn, field)
        if value is not None and _duration(v, value, [field], positive=True) < MIN_PERIOD_NS and field != "duration":
            raise v.error(f"{field} {value} is shorter than {MIN_PERIOD_NS // 1000} µs, the shortest step hil's "
                          "clocks take", [field])
    if scn.realtime.deadline is not None:
        _duration(v, scn.realtime.deadline, ["realtime", "deadline"], positive=True)
    if scn.realtime.spin is not None:
        _duration(v, scn.realtime.spin, ["realtime", "spin"])
    _check_realtime(v, scn)
    _check_bus(v, scn)
    for name in scn.signals:  # each becomes an output of the timeline
        _check(v, lambda: check_name(name, "signal name"), ["signals", name])


def _check_nodes(v: _Validator, scn: Scenario, base_dir: str) -> tuple[dict[str, type], dict[str, Any]]:
    """Every node's name, type, parameters (typed), period, offset and emulated device."""
    classes: dict[str, type] = {}
    params: dict[str, Any] = {}
    # One resolution a type, not a node: each is an import with the scenario's folder put on sys.path
    # (realpaths, stats), 40 % of validating a 256-node ring of four types.
    types: dict[str, type] = {}
    for i, spec in enumerate(scn.rig.nodes):
        where: Path_ = ["rig", "nodes", i]
        if spec.name in classes or spec.name == TIMELINE:
            raise v.error(f"node name {spec.name!r} is {'reserved' if spec.name == TIMELINE else 'used twice'}", where + ["name"])
        _check(v, lambda: check_name(spec.name, "node name"), where + ["name"])
        if spec.process is not None:
            _check(v, lambda: check_name(spec.process, "process name"), where + ["process"])
        cls = types.get(spec.type)
        if cls is None:
            try:
                cls = types[spec.type] = registry.resolve(spec.type, search_path=[base_dir])
            except LookupError as exc:
                raise v.error(str(exc), where + ["type"]) from None
        classes[spec.name] = cls
        params[spec.name] = v.convert(spec.params, cls.Params, where + ["params"])
        _check_timing(v, spec, cls, where)
        if spec.emulates is not None and spec.emulates not in scn.rig.devices:
            raise v.error(f"emulates unknown device {spec.emulates!r} (devices: {', '.join(scn.rig.devices) or 'none'})", where + ["emulates"])
    return classes, params


def _check_timing(v: _Validator, spec: NodeSpec, cls: type, where: Path_) -> None:
    """A node's period (its own or its type's default: one there must be, and not too short) and offset."""
    period = spec.period if spec.period is not None else cls.period
    if period is None:
        raise v.error(f"node type {spec.type!r} has no default period: give one, e.g. period: 1ms", where + ["period"])
    if _duration(v, period, where + ["period"], positive=True) < MIN_PERIOD_NS:
        raise v.error(f"period {period} is shorter than {MIN_PERIOD_NS // 1000} µs, the shortest step hil's clocks "
                      "take (a step costs microseconds of CPU: this one would need "
                      f"{1e9 / to_ns(period):.0e} steps per simulated second)", where + ["period"])
    _duration(v, spec.offset, where + ["offset"])


def _check_links(v: _Validator, scn: Scenario) -> tuple[list[Link], dict[str, int]]:
    """Wiring: one source per input; ports named node/port of known nodes (the timeline's: its signals).
    The links, and each fed input's wiring index."""
    links: list[Link] = []
    fed: dict[str, int] = {}
    known = {n.name for n in scn.rig.nodes} | {TIMELINE}
    for i, wire in enumerate(scn.wiring):
        try:
            link = parse_wire(wire) if isinstance(wire, str) else wire
            for end in (link.source, link.to):
                node, _ = split_port(end)
                if node not in known:
                    raise ValueError(f"unknown node {node!r} in {end!r}")
            if split_port(link.source)[0] == TIMELINE and split_port(link.source)[1] not in scn.signals:
                raise ValueError(f"no signal {split_port(link.source)[1]!r} (signals: {', '.join(scn.signals) or 'none'})")
        except ValueError as exc:
            raise v.error(str(exc), ["wiring", i]) from None
        _duration(v, link.latency, ["wiring", i] + ([] if isinstance(wire, str) else ["latency"]))
        if link.to in fed:
            raise v.error(f"input {link.to} is already fed by wiring[{fed[link.to]}]; an input has one source", ["wiring", i])
        fed[link.to] = i
        links.append(link)
    return links, fed


def _check_timeline(v: _Validator, loaded: Loaded, devices: dict[str, ResolvedDevice], fed: dict[str, int]) -> None:
    """Every event does one thing, to something that exists, at valid times; every trajectory plans."""
    scn = loaded.scenario
    actions = ("set", "ramp", "trajectory", "param", "fault")
    for i, ev in enumerate(scn.timeline):
        where = ["timeline", i]
        _duration(v, ev.at, where + ["at"])
        given = [a for a in actions if getattr(ev, a) is not None]
        if len(given) != 1:
            raise v.error(f"an event does exactly one of {', '.join(actions)} (this one: {', '.join(given) or 'none'})", where)
        kind = given[0]
        if kind in ("set", "ramp", "trajectory"):
            for sig in getattr(ev, kind):
                if sig not in scn.signals:
                    raise v.error(f"no signal {sig!r} (signals: {', '.join(scn.signals) or 'none'})", where + [kind, sig])
        if kind == "ramp" and ev.over is None:
            raise v.error("a ramp needs 'over: <duration>'", where)
        if ev.over is not None:
            _duration(v, ev.over, where + ["over"], positive=True)
        if kind == "param":
            for key, value in ev.param.items():
                _check_param_event(v, loaded, devices, key, value, where + ["param", key])
        if kind == "fault" and ev.fault.on not in fed:
            raise v.error(f"fault on {ev.fault.on!r}: no wire feeds that input", where + ["fault", "on"])
        if ev.until is not None and _duration(v, ev.until, where + ["until"]) <= to_ns(ev.at):
            raise v.error("'until' must come after 'at'", where + ["until"])
    try:  # every trajectory planned now, so the timeline node cannot fail to build in a run
        build_profiles(scn)
    except EventError as exc:
        raise v.error(str(exc), ["timeline", exc.index]) from None


def _check_param_event(v: _Validator, loaded: Loaded, devices: dict[str, ResolvedDevice], key: str, value: Any,
                       where: Path_) -> None:
    """A timeline ``param:`` change ``node.param: value``: the node may change it, to that value."""
    classes, params = loaded.node_classes, loaded.node_params
    node, _, pname = key.partition(".")
    if node not in classes:
        raise v.error(f"unknown node {node!r} (write node.param)", where)
    ctx = NodeContext(name=node, base_dir=loaded.base_dir, devices=devices)
    problem = classes[node].param_problem(pname, params[node], ctx)
    if problem:
        raise v.error(f"node {node!r}: {problem}", where)
    found = classes[node].param_value_problem(pname, value, params[node], ctx)
    if found:  # (what the value holds: an FMU's parameters by name, say)
        raise v.error(f"node {node!r}: {found[0]}", where + list(found[1]))
    if pname in classes[node].Params.__struct_fields__:  # the value, as its schema would take it
        changed = {**msgspec.structs.asdict(params[node]), pname: value}
        try:
            msgspec.convert(changed, classes[node].Params)
        except msgspec.ValidationError as exc:
            raise v.error(f"node {node!r}: {split_msgspec_error(str(exc))[0]}", where) from None


def _declare(v: _Validator, loaded: Loaded, devices: dict[str, ResolvedDevice]) -> None:
    """Every running node's ports and devices, from its parameters alone: its setup opens nothing."""
    scn = loaded.scenario
    timeline = NodeHost(Member(TIMELINE, loaded.make_timeline, 1))
    timeline.setup()
    loaded.manifests[TIMELINE] = timeline.node.manifest()
    active = {n.name for n in loaded.active_nodes}
    # A node's constructor or setup that never returns is named, as at run time (not a hung validation).
    patience = scn.stall_timeout if scn.stall_timeout > 0 else 10.0
    with Watchdog(patience) as dog:
        for i, spec in enumerate(scn.rig.nodes):
            if spec.name not in active:
                continue
            cls, p = loaded.node_classes[spec.name], loaded.node_params[spec.name]
            period = spec.period if spec.period is not None else cls.period
            ctx = NodeContext(name=spec.name, base_dir=loaded.base_dir, devices=devices,
                              stall_timeout_s=scn.stall_timeout, period_ns=to_ns(period) if period is not None else 0)
            what = f"node {spec.name!r} in setup"
            try:
                host = dog.call(what, lambda: NodeHost(Member(spec.name, lambda: cls(spec.name, p, ctx), 1)))
                dog.call(what, host.setup)
            except NodeError as exc:
                raise v.error(str(exc), ["rig", "nodes", i] + getattr(exc, "where", [])) from None
            loaded.manifests[spec.name] = host.node.manifest()


def _check_wiring(v: _Validator, loaded: Loaded) -> None:
    """Every wire joins a declared output to a declared input of the same schema and unit."""
    manifests = loaded.manifests
    for index, link in enumerate(loaded.links):
        s_node, s_port = split_port(link.source)
        d_node, d_port = split_port(link.to)
        if s_node not in manifests or d_node not in manifests:
            continue  # a swapped-out emulator: its wires vanish with it
        outputs, inputs = manifests[s_node]["outputs"], manifests[d_node]["inputs"]
        problem = None
        if s_port not in outputs:
            problem = f"{s_node} has no output {s_port!r} (outputs: {', '.join(outputs) or 'none'})"
        elif d_port not in inputs:
            problem = f"{d_node} has no input {d_port!r} (inputs: {', '.join(inputs) or 'none'})"
        elif outputs[s_port]["schema"] != inputs[d_port]["schema"]:
            problem = (f"{link.source} carries {outputs[s_port]['schema']} but {link.to} takes "
                       f"{inputs[d_port]['schema']}")
        elif outputs[s_port]["unit"] and inputs[d_port]["unit"] and outputs[s_port]["unit"] != inputs[d_port]["unit"]:
            problem = (f"{link.source} is in {outputs[s_port]['unit']!r} but {link.to} takes "
                       f"{inputs[d_port]['unit']!r}")
        if problem:
            raise v.error(problem, ["wiring", index])


def _check(v: _Validator, fn, where: Path_) -> None:
    """``fn()``, its ValueError an error at ``where``."""
    try:
        fn()
    except ValueError as exc:
        raise v.error(str(exc), where) from None


def _check_realtime(v: _Validator, scn: Scenario) -> None:
    """The real-time budget and OS settings: shares and durations well formed, nodes and groups that exist."""
    rt = scn.realtime
    where = ["realtime"]
    for w, spec, lateness in [(where, rt.max_late_steps, rt.max_lateness)] + [
            (where + ["nodes", name], b.max_late_steps, b.max_lateness) for name, b in rt.nodes.items()]:
        if isinstance(spec, int) and spec < 0:
            raise v.error(f"must be zero or more, got {spec!r}", w + ["max_late_steps"])
        if isinstance(spec, str):
            _check(v, lambda: parse_share(spec), w + ["max_late_steps"])
        if lateness is not None:
            _duration(v, lateness, w + ["max_lateness"])
    nodes = {n.name for n in scn.rig.nodes} | {TIMELINE}
    for name in rt.nodes:
        if name not in nodes:
            raise v.error(f"no node named {name!r} (nodes: {', '.join(sorted(nodes))})", where + ["nodes", name])
    if rt.step_budget is not None:
        _duration(v, rt.step_budget, where + ["step_budget"], positive=True)
    if rt.priority is not None and rt.policy == "other":
        raise v.error("a priority needs policy fifo or rr (SCHED_OTHER has none)", where + ["priority"])
    groups = {n.process or n.name for n in scn.rig.nodes} | {"runner", "default"}
    cpus = rt.cpus if isinstance(rt.cpus, dict) else {None: rt.cpus} if rt.cpus is not None else {}
    for group, cs in cpus.items():
        w = where + ["cpus"] + ([group] if group is not None else [])
        if group is not None and group not in groups:
            raise v.error(f"no process group named {group!r} (groups: {', '.join(sorted(groups))})", w)
        if not cs or any(c < 0 for c in cs):
            raise v.error(f"a non-empty list of CPU numbers (0, 1, ...), got {cs!r}", w)


def _check_bus(v: _Validator, scn: Scenario) -> None:
    """The bus settings as Zenoh will take them (endpoints, options), ports in range."""
    from hil.bus.session import make_config

    for field in ("listen", "connect"):
        for i, endpoint in enumerate(getattr(scn.bus, field)):
            address = endpoint.partition("#")[0].partition("?")[0]
            _, _, port = address.rpartition(":")
            if address.split("/", 1)[0] in ("tcp", "udp", "tls", "quic", "ws") and not (
                    port.isdigit() and 0 <= int(port) <= 65535):
                raise v.error(f"endpoint {endpoint!r}: expected PROTOCOL/HOST:PORT with a port 0..65535",
                              ["bus", field, i])
    try:
        make_config(scn.bus)
    except Exception as exc:  # zenoh.ZError or ValueError: the text names the bad part
        text = str(exc)
        inner = text.split('msg: "', 1)[1].split('"', 1)[0] if 'msg: "' in text else text.split(" at /", 1)[0]
        raise v.error(f"bus configuration rejected by Zenoh: {inner}", ["bus"]) from None


#: The shortest period a node (or the timeline) may have: a step costs microseconds, so a shorter one cannot
#: keep up in real time and, in virtual time, stalls the run for hours of CPU per simulated second.
MIN_PERIOD_NS = 1_000


def _duration(v: _Validator, value: Any, where: Path_, positive: bool = False) -> int:
    try:
        ns = to_ns(value)
    except ValueError as exc:
        raise v.error(str(exc), where) from None
    if ns < 0 or (positive and ns == 0):
        raise v.error(f"must be {'positive' if positive else 'zero or more'}, got {value!r}", where)
    return ns


def _sweep(v: _Validator, scn: Scenario, doc: dict[str, Any], file: str, raw: Any, each: bool) -> Sweep:
    """The ``sweep:`` section in full form: every path a place, the point count not absurd, and (``each``)
    every value valid there on its own."""
    full = bool(scn.sweep.keys() & set(Sweep.__struct_fields__))
    params, where = (scn.sweep.get("params"), ["sweep", "params"]) if full else (scn.sweep, ["sweep"])
    for path, values in (params.items() if isinstance(params, dict) else ()):  # msgspec would say `$[...]`
        if not isinstance(values, list):
            raise v.error(f"a swept path takes a list of values, got {values!r}", where + [path])
    spec = v.convert(scn.sweep, Sweep, ["sweep"]) if full else Sweep(params=scn.sweep)
    if spec.mode == "zip" and len({len(vals) for vals in spec.params.values()}) > 1:
        lengths = ", ".join(f"{p}: {len(vals)}" for p, vals in spec.params.items())
        raise v.error(f"zipped paths need as many values each ({lengths})", ["sweep", "params"])
    if spec.seeds < 1:
        raise v.error(f"seeds must be 1 or more, got {spec.seeds}", ["sweep", "seeds"])
    names = [c.label() for c in scn.checks]
    if spec.metric is not None and spec.metric not in names:
        raise v.error(f"no check named {spec.metric!r} (checks: {', '.join(map(repr, names)) or 'none'})",
                      ["sweep", "metric"])
    points = spec.seeds
    for path, values in spec.params.items():
        points = max(points, spec.seeds * len(values)) if spec.mode == "zip" else points * max(len(values), 1)
        if points > MAX_SWEEP_POINTS:
            raise v.error(f"the sweep has more than {MAX_SWEEP_POINTS:,} combinations (of values, times seeds)",
                          where + [path])
    if not each:
        return spec
    for path, values in spec.params.items():
        try:
            _walk(copy.deepcopy(doc), path.replace("[", ".").replace("]", "").split("."), create=True)
        except (KeyError, IndexError, TypeError):
            raise v.error(f"sweep path {path!r} is not a place in the scenario", where + [path]) from None
        if path == "seed":  # nothing a scenario declares depends on its seed: each value is checked as a seed
            seed_type = next(f.type for f in msgspec.structs.fields(Scenario) if f.name == "seed")
            for j, value in enumerate(values):
                try:
                    msgspec.convert(value, seed_type)
                except msgspec.ValidationError as exc:
                    raise v.error(f"sweep value {value!r} for seed: {split_msgspec_error(str(exc))[0]}",
                                  where + [path, j]) from None
            continue
        for j, value in enumerate(values):
            changed = copy.deepcopy(doc)
            apply_override(changed, path, value)
            try:
                _validate(changed, file, raw, sweep=False, sources=v.sources)
            except ScenarioError as exc:
                raise v.error(f"sweep value {value!r} for {path}: {exc.path + ': ' if exc.path else ''}"
                              f"{exc.message}", where + [path, j]) from None
    return spec


def sweep_points(loaded: Loaded) -> list[dict[str, Any]]:
    """The parameter combinations of a sweep, in a stable order: [{path: value, ...}, ...] (one empty dict
    when there is none); crossed or zipped as the sweep says."""
    params = loaded.sweep.params
    keys = list(params)
    combos = zip(*params.values()) if loaded.sweep.mode == "zip" else itertools.product(*params.values())
    return [dict(zip(keys, combo)) for combo in combos] or [{}]
