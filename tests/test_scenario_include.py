"""Scenario fragments (``include:``): merged by the documented rules, errors in a fragment name the fragment's
file, line and path, cycles and missing files are clear errors with exit code 2."""

from hil.scenario import ScenarioError, load
from tests.conftest import hil_cli

import pytest

FRAGMENT = """\
rig:
  devices:
    bus: {can: virtual}
  nodes:
    - {name: a, type: "tests.nodes:Counter", period: 1ms, params: {gain: 2.0}}
    - name: b
      type: "tests.nodes:Counter"
      period: 2ms
wiring:
  - a/out -> b/inp
signals:
  r: {initial: 1.0}
checks:
  - {name: a counts, kind: bounds, signal: a/out, min: 0}
"""

TOP = """\
name: t
duration: 10ms
include: parts/frag.yaml
rig:
  nodes:
    - {name: b, period: 4ms}
    - {name: c, type: "tests.nodes:Counter", period: 1ms}
signals:
  r: {initial: 3.0}
checks:
  - {name: c counts, kind: bounds, signal: c/out, min: 0}
"""


def _write(tmp_path, top=TOP, fragment=FRAGMENT, name="frag.yaml"):
    (tmp_path / "parts").mkdir(exist_ok=True)
    (tmp_path / "parts" / name).write_text(fragment)
    path = tmp_path / "s.yaml"
    path.write_text(top)
    return path


def _error(path):
    with pytest.raises(ScenarioError) as exc:
        load(path)
    return exc.value


def test_a_fragment_merges_nodes_by_name_and_the_includer_wins(tmp_path):
    loaded = load(_write(tmp_path))
    nodes = {n.name: n for n in loaded.scenario.rig.nodes}
    assert list(nodes) == ["a", "b", "c"]  # the fragment's in order, then the includer's new one
    assert loaded.node_params["a"].gain == 2.0 and nodes["a"].period == "1ms"
    assert nodes["b"].period == "4ms" and nodes["b"].type == "tests.nodes:Counter"  # merged into the fragment's
    assert loaded.scenario.signals["r"].initial == 3.0
    assert [c.name for c in loaded.scenario.checks] == ["a counts", "c counts"]
    assert "include" not in loaded.document  # the resolved scenario is the merged document
    assert loaded.document["rig"]["devices"] == {"bus": {"can": "virtual"}}


def test_a_wire_of_the_includer_replaces_the_fragments_wire_to_the_same_input(tmp_path):
    top = TOP + "wiring:\n  - c/out -> b/inp\n  - c/out -> a/inp\n"
    loaded = load(_write(tmp_path, top))
    assert [(w.source, w.to) for w in loaded.links] == [("c/out", "b/inp"), ("c/out", "a/inp")]


def test_an_error_in_a_fragment_names_the_fragments_file_line_and_path(tmp_path):
    path = _write(tmp_path, fragment=FRAGMENT.replace("period: 1ms, params", "period: 1 parsec, params"))
    err = _error(path)
    frag = tmp_path / "parts" / "frag.yaml"
    assert (err.file, err.line, err.path) == (str(frag.resolve()), 5, "rig.nodes[0].period")
    # a value the includer set is the includer's: its file and line
    err = _error(_write(tmp_path, TOP.replace("{name: b, period: 4ms}", "{name: b, period: 4 parsecs}")))
    assert (err.file, err.line, err.path) == (str(path), 6, "rig.nodes[0].period")
    # a wire of the fragment to a node that is not there
    err = _error(_write(tmp_path, fragment=FRAGMENT.replace("a/out -> b/inp", "a/out -> z/inp")))
    assert (err.file, err.line, err.path) == (str(frag.resolve()), 10, "wiring[0]")


def test_a_fragment_may_include_another_one_relative_to_its_own_folder(tmp_path):
    (tmp_path / "parts" / "more").mkdir(parents=True)
    (tmp_path / "parts" / "more" / "d.yaml").write_text(
        'rig:\n  nodes:\n    - {name: d, type: "tests.nodes:Counter", period: oops}\n')
    err = _error(_write(tmp_path, fragment="include: [more/d.yaml]\n" + FRAGMENT))
    assert (err.file, err.line, err.path) == (str((tmp_path / "parts" / "more" / "d.yaml").resolve()), 3,
                                              "rig.nodes[0].period")


def test_include_cycles_missing_files_and_bad_entries_are_errors_at_the_include(tmp_path):
    err = _error(_write(tmp_path, fragment="include: ../s.yaml\n" + FRAGMENT))
    assert "cycle (s.yaml -> frag.yaml -> s.yaml)" in err.message and err.line == 1 and err.path == "include"
    err = _error(_write(tmp_path, TOP.replace("parts/frag.yaml", "[parts/frag.yaml, parts/nope.yaml]")))
    assert "include 'parts/nope.yaml': no such file" in err.message and (err.line, err.path) == (3, "include[1]")
    err = _error(_write(tmp_path, TOP.replace("parts/frag.yaml", "{a: 1}")))
    assert "include takes a file name or a list" in err.message and err.line == 3
    err = _error(_write(tmp_path, fragment="- just a list\n"))
    assert "a fragment is a mapping" in err.message


def test_the_cli_says_so_with_exit_code_2(tmp_path):
    path = _write(tmp_path, TOP.replace("parts/frag.yaml", "parts/missing.yaml"))
    proc = hil_cli("validate", path)
    assert proc.returncode == 2, proc.stderr
    assert f"{path}:3: include: include 'parts/missing.yaml': no such file" in proc.stderr
    assert "Traceback" not in proc.stderr
    path = _write(tmp_path, fragment="include: ../s.yaml\n" + FRAGMENT)
    proc = hil_cli("validate", path)
    assert proc.returncode == 2 and "is a cycle" in proc.stderr and "Traceback" not in proc.stderr


def test_the_json_schema_lets_an_editor_accept_include():
    import json

    from hil.scenario.jsonschema import scenario_json_schema

    include = json.loads(scenario_json_schema())["$defs"]["Scenario"]["properties"]["include"]
    assert {"type": "string"} in include["anyOf"]


def test_a_device_entry_of_the_includer_replaces_the_fragments_whole(tmp_path):
    from hil.scenario.document import load_yaml
    from hil.scenario.include import expand

    path = _write(tmp_path, TOP.replace("rig:\n", "rig:\n  devices:\n    bus: {can: socketcan, channel: can1}\n"))
    doc, sources = expand(load_yaml(path), str(path))
    assert doc["rig"]["devices"] == {"bus": {"can": "socketcan", "channel": "can1"}}  # not merged key by key
    assert sources.locate(["rig", "devices", "bus", "channel"])[:2] == (str(path), 6)
    assert sources.locate(["rig", "nodes", 0, "params", "gain"])[1:] == (5, "rig.nodes[0].params.gain")
