"""``hil replay``: publish a recording on the bus at its recorded pace, or re-evaluate checks on it."""

from __future__ import annotations

import os
import time

from rich.console import Console

from hil.bus import keys
from hil.bus.header import Header
from hil.bus.session import BusConfig, open_session
from hil.record.reader import iter_messages


def _recording(path: str) -> str:
    return os.path.join(path, "recording.mcap") if os.path.isdir(path) else path


def replay(path: str, *, speed: float, connect: list[str], run: str, console: Console, scenario: str | None = None) -> int:
    path = _recording(path)
    if not os.path.exists(path):
        console.print(f"no recording at {path}")
        return 2
    if scenario is not None:
        from hil.checks import ColumnStore, evaluate
        from hil.checks.spec import signal_refs
        from hil.report import print_summary
        from hil.scenario.loader import load
        from hil.time.duration import to_ns

        loaded = load(scenario)
        checks = list(loaded.scenario.checks)
        store = ColumnStore(signal_refs(checks), to_ns(loaded.scenario.duration)).feed(
            (topic, t_ns, payload) for topic, _, t_ns, _, payload in iter_messages(path))
        results = evaluate(checks, store)
        print_summary(results, console=console)
        return 0 if all(r.passed for r in results) else 1
    cfg = BusConfig(mode="peer" if not connect else "client", connect=connect)
    n = 0
    with open_session(cfg) as session:
        pubs = {}
        wall0 = time.monotonic()
        for topic, _, t_ns, seq, payload in iter_messages(path):
            node, _, port = topic.partition("/")
            pub = pubs.get(topic) or pubs.setdefault(topic, session.declare_publisher(keys.data_key(run, node, port)))
            if speed > 0:
                delay = wall0 + t_ns / 1e9 / speed - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            pub.put(payload, attachment=Header(t_ns, seq, node).pack())
            n += 1
    console.print(f"replayed {n} samples from {path} on hil/{run}/**")
    return 0
