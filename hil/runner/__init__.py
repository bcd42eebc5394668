"""Builds a rig from a scenario, launches its nodes, drives time, applies events and faults."""

from hil.runner.run import FAILED, FAULT, INTERRUPTED, INVALID, PASSED, REALTIME_LOST, RunResult, new_run_id, run

__all__ = ["FAILED", "FAULT", "INTERRUPTED", "INVALID", "PASSED", "REALTIME_LOST", "RunResult", "new_run_id", "run"]
