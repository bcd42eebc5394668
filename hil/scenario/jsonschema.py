"""The scenario's JSON Schema, for editors (YAML language servers read it): node parameters and device
kinds' configurations included."""

from __future__ import annotations

import json

import msgspec

from hil import devices, registry
from hil.scenario.schema import Scenario


def scenario_json_schema() -> str:
    doc = msgspec.json.schema(Scenario)
    # Each node type's params become a conditional schema on rig.nodes[*]: if type == X then params: X.Params.
    branches = []
    for name in registry.available():
        try:
            cls = registry.resolve(name)
        except LookupError:
            continue
        (params_schema,), defs = msgspec.json.schema_components([cls.Params], ref_template="#/$defs/{name}")
        doc.setdefault("$defs", {}).update(defs)
        branches.append({"if": {"properties": {"type": {"const": name}}},
                         "then": {"properties": {"params": params_schema}}})
    node_def = doc["$defs"].get("NodeSpec")
    if node_def is not None:
        node_def["allOf"] = branches
    # A rig device is one of the kinds' configurations (each names its kind by its own required key).
    kinds = []
    for name in devices.available():
        try:
            kind = devices.kind(name)
        except LookupError:
            continue
        (config_schema,), defs = msgspec.json.schema_components([kind.Config], ref_template="#/$defs/{name}")
        doc["$defs"].update(defs)
        kinds.append(config_schema)
    # include: fragments merged in before the document is typed (hil/scenario/include.py)
    scenario_def = doc["$defs"].get("Scenario")
    if scenario_def is not None:
        scenario_def["properties"]["include"] = {
            "description": "scenario fragments merged under this document (paths relative to its folder)",
            "anyOf": [{"type": "string"}, {"type": "array", "items": {"type": "string"}}]}
    rig_def = doc["$defs"].get("Rig")
    if rig_def is not None and kinds:
        rig_def["properties"]["devices"] = {"type": "object", "additionalProperties": {"anyOf": kinds}}
    return json.dumps(doc, indent=2, sort_keys=True)
