"""Scenario and rig schema, loader and validation."""

from hil.scenario.errors import ScenarioError
from hil.scenario.loader import Loaded, load, validate

__all__ = ["Loaded", "ScenarioError", "load", "validate"]
