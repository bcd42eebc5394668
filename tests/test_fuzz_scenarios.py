"""Fuzzed scenarios: whatever the file holds, loading it gives a Loaded or a ScenarioError naming file and
line (exit 2), never another exception, never a hang, in bounded memory; the error prints as one plain line.

Hypothesis runs a fixed, derandomized budget here (``HIL_FUZZ_EXAMPLES`` raises it for a long local
session). The crashers found by hand are kept below as explicit regression cases.
"""

from __future__ import annotations

import contextlib
import copy
import io
import os
import signal
import tempfile
import tracemalloc
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from rich.console import Console
from ruamel.yaml import YAML

from hil import cli
from hil.runner.run import run
from hil.scenario import Loaded, ScenarioError, load
from hil.scenario.loader import validate
from tests.conftest import hil_cli

BUDGET = int(os.environ.get("HIL_FUZZ_EXAMPLES", "60"))
FUZZ = settings(max_examples=BUDGET, derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

#: A scenario that touches every part of the schema: signals, each event kind, faults, checks, sweep.
BASE = {
    "name": "fuzz", "description": "every part of the schema", "seed": 1, "duration": "0.05s",
    "clock": "virtual", "layout": "inproc", "stall_timeout": 5.0, "timeline_period": "1ms",
    "realtime": {"speed": 1.0, "overrun": "skip", "deadline": "1ms", "spin": "0ms"},
    "rig": {"devices": {"can0": {"can": "emulated", "bitrate": 500000}, "x3d": {"mavlink": "emulated"}},
            "nodes": [
        {"name": "plant", "type": "tests.nodes:FirstOrder", "period": "1ms", "offset": 0,
         "params": {"tau": 0.05, "k": 1.0}},
        {"name": "pid", "type": "pid", "period": "1ms", "params": {"kp": 1.0, "ki": 5.0, "u_min": -5, "u_max": 5}},
    ]},
    "wiring": ["timeline/ref -> pid/setpoint", "plant/y -> pid/measurement",
               {"from": "pid/u", "to": "plant/u", "latency": "1ms"}],
    "signals": {"ref": {"initial": 0.0, "unit": ""}},
    "timeline": [
        {"at": "5ms", "set": {"ref": 1.0}},
        {"at": "10ms", "ramp": {"ref": 0.5}, "over": "5ms"},
        {"at": "20ms", "trajectory": {"ref": {"to": 1.0, "max_velocity": 5, "max_acceleration": 50, "max_jerk": 1000}}},
        {"at": "25ms", "param": {"pid.kp": 2.0}},
        {"at": "30ms", "fault": {"on": "pid/measurement", "kind": "noise", "std": 0.01}, "until": "40ms"},
    ],
    "checks": [
        {"kind": "settling_time", "signal": "plant/y", "ref": "timeline/ref", "window": ["5ms", "10ms"], "max": "5ms"},
        {"kind": "overshoot", "signal": "plant/y", "target": 1.0, "max": "20%"},
        {"kind": "bounds", "signal": "pid/u", "min": -5, "max": 5},
        {"kind": "within", "signal": "plant/y", "target": 1.0, "tolerance": 0.5, "by": "45ms"},
        {"kind": "latency", "signal": "plant/y", "from": "timeline/ref", "threshold": "10%", "max": "20ms"},
    ],
    "outputs": {"record": ["*"], "plots": ["pid/u"], "junit": True, "report": True},
    "sweep": {"rig.nodes.pid.params.kp": [1.0, 2.0]},
}

#: Values that broke something once (see issue 10) or are known to be sharp, mixed into every strategy.
SHARP = ["[/]", "[bold]x", ":100:", "1e999", "-1e999", 1e999, float("nan"), -1.0, 0, 0.0, 10**30, -(10**30),
         "../../x", "/lead", "a*b", "a$b", "a#b", "a?b", ":", "..:X", "a:", ":B", "tests.nodes:Nope",
         "\x07", "\x00", "\u202e", "", " ", "1e30 s", "nan", "inf", "-5ms", "1 parsec", True, None, [], {},
         "tcp/127.0.0.1:99999", "garbage", "udp/[::1]:0", 2**64, "2%", "-2%", "1e999%"]

_text = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=20)
_scalar = st.one_of(st.sampled_from(SHARP), st.floats(), st.integers(), _text, st.booleans(), st.none())
hostile = st.recursive(_scalar, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                        st.dictionaries(_text, inner, max_size=4)), max_leaves=8)


def _paths(node, prefix=()):
    """Every place in a document: mapping values and list items, at every depth."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


PATHS = [p for p in _paths(BASE) if p]
_DIR = Path(tempfile.mkdtemp(prefix="hil-fuzz-"))


def _yaml_text(doc) -> str:
    buf = io.StringIO()
    YAML(typ="safe", pure=True).dump(doc, buf)
    return buf.getvalue()


def _write(data: bytes | str, name: str = "s.yaml") -> Path:
    path = _DIR / name
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


@contextlib.contextmanager
def _no_hang(seconds: float = 30.0):
    """A hang fails the example (the alarm interrupts Python code) instead of stalling the suite."""
    def alarm(signum, frame):
        raise TimeoutError(f"no answer within {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _rendered(err: ScenarioError) -> str:
    """The error as `hil` prints it (plain, unwrapped), through the CLI's own function."""
    buf = io.StringIO()
    old = cli.console
    cli.console = Console(file=buf, width=40, highlight=False)  # narrow: a wrap would show
    try:
        cli.print_error("error", str(err))
    finally:
        cli.console = old
    return buf.getvalue()


def _outcome(path: Path) -> Loaded | ScenarioError:
    """Load ``path``: a Loaded, or the ScenarioError (checked to name the file and print as one line)."""
    with _no_hang():
        try:
            return load(path)
        except ScenarioError as err:
            text = _rendered(err)
            assert text == f"error: {err}\n", text  # verbatim, on one line
            assert str(err).startswith(str(path)), str(err)
            return err


def _get(doc, path):
    for part in path:
        doc = doc[part]
    return doc


def _set(doc, path, value):
    node = doc
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value


# --- hypothesis ----------------------------------------------------------------------------------


@FUZZ
@given(where=st.sampled_from(PATHS), value=hostile)
def test_any_value_at_any_place_is_loaded_or_named(where, value):
    doc = copy.deepcopy(BASE)
    _set(doc, where, value)
    _outcome(_write(_yaml_text(doc)))


@FUZZ
@given(doc=st.dictionaries(st.sampled_from(list(BASE) + ["extra"]) | _text, hostile, max_size=8))
def test_any_document_is_loaded_or_named(doc):
    _outcome(_write(_yaml_text(doc)))


@settings(FUZZ, max_examples=max(BUDGET // 3, 10))  # tracemalloc makes each example slow
@given(fanout=st.integers(1, 12), levels=st.integers(1, 12), recursive=st.booleans(), at=st.sampled_from(PATHS))
def test_aliases_are_bounded(fanout, levels, recursive, at):
    """An alias at any place, up to a bomb of 12**12 values: refused fast, in bounded memory."""
    lines = ['x0: &a0 ["lol"]']
    lines += [f"x{i}: &a{i} [{', '.join([f'*a{i - 1}'] * fanout)}]" for i in range(1, levels)]
    if recursive:
        lines.append("loop: &me [*me]")
    doc = copy.deepcopy(BASE)
    _set(doc, at, "BOMB_HERE")
    body = _yaml_text(doc).replace("BOMB_HERE", f"*a{levels - 1}", 1)
    tracemalloc.start()
    try:
        result = _outcome(_write("\n".join(lines) + "\n" + body))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert isinstance(result, ScenarioError)  # `x0` is an unknown field at best
    assert peak < 100 * 2**20, f"{peak / 2**20:.0f} MiB to refuse a scenario"


_ENCODINGS = ["utf-8", "utf-8-sig", "utf-16", "utf-32", "latin-1", "cp1252", "utf-16-le"]


@FUZZ
@given(encoding=st.sampled_from(_ENCODINGS), noise=st.lists(st.tuples(st.integers(0, 4000), st.binary(max_size=6)),
                                                              max_size=4), accent=st.booleans())
def test_any_bytes_are_loaded_or_named(encoding, noise, accent):
    """The scenario in other encodings and with bytes spliced in (binary, control characters, bad UTF-8)."""
    doc = copy.deepcopy(BASE)
    if accent:
        doc["description"] = "régulateur à gain — µs ✓"
    data = bytearray(_yaml_text(doc).encode(encoding, errors="replace"))
    for at, chunk in noise:
        data[at % (len(data) + 1):at % (len(data) + 1)] = chunk
    result = _outcome(_write(bytes(data)))
    if not noise and encoding.startswith("utf") and encoding != "utf-16-le":
        assert isinstance(result, Loaded), result  # YAML's encodings, with their byte-order marks


#: Leaves of the base scenario a run may meet other values at (not its length, clock or layout).
RUN_LEAVES = [p for p in PATHS if p[0] not in ("duration", "clock", "layout", "realtime", "sweep", "name")
              and not isinstance(_get(BASE, p), (dict, list))]
RAN: list[int] = []


_DURATIONS = ["0", "0ms", "1ns", "1us", "1ms", "3ms", "0.5ms", "10ms", "49ms", "50ms", "1s", 0.001, 0, 1]
_NUMBERS = st.one_of(st.floats(-1e6, 1e6), st.integers(-1000, 1000),
                     st.sampled_from([0, -1, 1e300, -1e300, 1e-300, float("nan"), float("inf")]))


def _near(original):
    """Values of the kind a place holds (so that many validate and run), with sharp ones among them."""
    if isinstance(original, bool):
        return st.booleans()
    if isinstance(original, (int, float)):
        return _NUMBERS
    return st.one_of(st.sampled_from(_DURATIONS), st.sampled_from([v for v in SHARP if isinstance(v, str)]))


@settings(max_examples=max(BUDGET // 4, 4), derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(where=st.sampled_from(RUN_LEAVES), data=st.data())
def test_what_validates_runs_without_a_traceback(where, data, tmp_path_factory):
    """A fuzzed scenario that validates ends a run with one of the exit codes, never an exception, with
    its outputs written."""
    doc = copy.deepcopy(BASE)
    _set(doc, where, data.draw(_near(_get(BASE, where)), label="value"))
    doc.pop("sweep")
    try:
        loaded = validate(doc)
    except ScenarioError:
        return
    RAN.append(1)
    with _no_hang(60):
        res = run(loaded, out_dir=str(tmp_path_factory.mktemp("run")))
    assert res.exit_code in (0, 1, 3), res


def test_the_run_fuzz_ran_runs():
    """The fuzzed runs above were not all refused by validation (the suite would prove nothing)."""
    assert len(RAN) >= max(BUDGET // 16, 2), len(RAN)


# --- the crashers of issue 10, kept -----------------------------------------------------------------

GOOD = _yaml_text({k: v for k, v in BASE.items() if k != "sweep"})

CRASHERS = {
    "non-utf8": (b"name: t\xff\xfe\nduration: 1s\nrig: {}\n", 1, "UTF-8"),
    "binary": (bytes(range(256)) * 2, 2, "UTF-8"),  # the first bad byte, 0x80, is on line 2
    "1e999 duration": (GOOD.replace("duration: 0.05s", "duration: 1e999"), None, "finite"),
    "1e30 duration": (GOOD.replace("duration: 0.05s", "duration: 1e30"), None, "at most a year"),
    "deep nesting": ("name: t\nduration: 1s\nrig: {}\nx: " + "[" * 5000 + "]" * 5000 + "\n", 4, "nested deeper"),
    "recursive alias": ("name: t\nduration: 1s\nrig: {nodes: &n [{name: a, type: pid, params: *n}]}\n", 3, "itself"),
    "control character": ("name: t\x07\nduration: 1s\nrig: {}\n", 1, "U+0007"),
    "billion laughs": ("a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n"
                       + "".join(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]\n" for i in range(1, 10))
                       + "name: t\nduration: 1s\nrig: {}\n", None, "expands to more than"),
    "markup in a value": ('name: "[/]"\nduration: 1s\nrig: {}\n', 1, "scenario name '[/]'"),
    "emoji code in a value": ('name: t\nduration: 1s\nrig: {nodes: [{name: a, type: "x:100:"}]}\n', 3, "x:100:"),
    "type ':'": ('name: t\nduration: 1s\nrig: {nodes: [{name: a, type: ":"}]}\n', 3, "package.module:Class"),
    "type '..:X'": ('name: t\nduration: 1s\nrig: {nodes: [{name: a, type: "..:X"}]}\n', 3, "package.module:Class"),
    "python tag": ("name: !!python/object:os.system t\nduration: 1s\nrig: {}\n", 1, "tag"),
    "bad int tag": ("name: t\nduration: !!int abc\nrig: {}\n", None, "YAML"),
    "name escaping runs/": (GOOD.replace("name: fuzz", "name: ../../x"), None, "scenario name"),
    "name with a wildcard": (GOOD.replace("name: fuzz", "name: 'a*'"), None, "scenario name"),
    "stall_timeout 0": (GOOD.replace("stall_timeout: 5.0", "stall_timeout: 0"), None, "stall_timeout"),
    "stall_timeout nan": (GOOD.replace("stall_timeout: 5.0", "stall_timeout: .nan"), None, "stall_timeout"),
    "bus port out of range": (GOOD + "bus: {listen: ['tcp/127.0.0.1:99999']}\n", None, "0..65535"),
    "bus endpoint garbage": (GOOD + "bus: {connect: [garbage]}\n", None, "Zenoh"),
    "bus mode": (GOOD + "bus: {mode: x}\n", None, "mode"),
    "param value": (GOOD.replace("pid.kp: 2.0", "pid.kp: fast"), None, "timeline[3].param.pid.kp"),
    "fault probability": (GOOD.replace("kind: noise", "kind: drop, probability: 2"), None, "probability"),
    "fault delay": (GOOD.replace("kind: noise", "kind: delay, delay: forever"), None, "duration"),
    "trajectory limit": (GOOD.replace("max_jerk: 1000", "max_jerk: -1"), None, "max_jerk"),
    "NaN setpoint": (GOOD.replace("ref: 1.0", "ref: .nan", 1), None, "finite"),
    "NaN check limit": (GOOD.replace("min: -5", "min: .nan"), None, "finite"),
    "negative seed": (GOOD.replace("seed: 1", "seed: -1"), None, "seed"),
    "huge sweep": (GOOD + "sweep: {" + ", ".join(f"'rig.nodes.pid.params.kp{i}': [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]"
                                                for i in range(5)) + "}\n", None, "combinations"),
    "bad sweep value": (GOOD + "sweep: {rig.nodes.pid.params.kp: [1.0, fast]}\n", None, "sweep value 'fast'"),
}


@pytest.mark.parametrize("name", list(CRASHERS))
def test_crasher_is_a_named_error(name):
    data, line, words = CRASHERS[name]
    path = _write(data, name="crasher.yaml")
    result = _outcome(path)
    assert isinstance(result, ScenarioError), f"{name}: loaded"
    if line is not None:
        assert result.line == line, str(result)
    assert words in str(result), str(result)


def test_core_tags_are_plain_values():
    """YAML's own tags (`!!str 5`, `!!float 1`) are plain values; others are refused at their line."""
    loaded = _outcome(_write("name: !!str t\nduration: !!float 1\nrig: {nodes: [{name: a, type: pid, period: 1ms}]}\n"))
    assert isinstance(loaded, Loaded) and loaded.scenario.name == "t"
    err = _outcome(_write("name: t\nduration: 1s\nrig: {}\nx: !!set {a}\n"))
    assert isinstance(err, ScenarioError) and err.line == 4 and "!!set" in err.message


@pytest.mark.parametrize("name", ["non-utf8", "markup in a value"])
def test_cli_prints_crashers_plainly_with_exit_2(name, tmp_path):
    path = tmp_path / "s.yaml"
    data = CRASHERS[name][0]
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    for command in ("validate", "run"):
        proc = hil_cli(command, path, "--out", tmp_path / "out") if command == "run" else hil_cli(command, path)
        assert proc.returncode == 2, proc.stderr
        assert "Traceback" not in proc.stderr + proc.stdout
        line = proc.stderr.strip()
        assert "\n" not in line and line.startswith(f"error: {path}:"), proc.stderr  # one plain line


def test_no_import_refuses_a_module_path_but_keeps_registered_types(tmp_path):
    """`hil validate --no-import` never imports a `module:Class` type (its module would run)."""
    (tmp_path / "evil.py").write_text("import pathlib\npathlib.Path(__file__).with_name('ran').touch()\n")
    path = tmp_path / "s.yaml"
    path.write_text("name: t\nduration: 1s\nrig: {nodes: [{name: a, type: 'evil:X', period: 1ms}]}\n")
    proc = hil_cli("validate", "--no-import", path)
    assert proc.returncode == 2 and "--no-import" in proc.stderr and ":3: rig.nodes[0].type" in proc.stderr
    assert not (tmp_path / "ran").exists()
    proc = hil_cli("validate", path)  # without the flag the module is imported (and documented so)
    assert (tmp_path / "ran").exists()
    good = tmp_path / "good.yaml"
    good.write_text("name: t\nduration: 1s\nrig: {nodes: [{name: a, type: pid, period: 1ms}]}\n")
    assert hil_cli("validate", "--no-import", good).returncode == 0
    # A registered type that imports a user module of its own (a Kalman filter's model factory) neither.
    (tmp_path / "ran").unlink()
    model = tmp_path / "model.yaml"
    model.write_text("name: t\nduration: 1s\nrig: {nodes: [{name: kf, type: kf, period: 10ms,\n"
                     "  params: {model: 'evil:make', R: {position: 0.01}}}]}\n")
    proc = hil_cli("validate", "--no-import", model)
    assert proc.returncode == 2 and "--no-import" in proc.stderr and not (tmp_path / "ran").exists()
