"""A run's live view: its recorded channels advertised on a Foxglove WebSocket server as the run starts."""

from __future__ import annotations

from typing import Any

from hil.record.live import LiveServer
from hil.record.writer import Recorder
from hil.scenario.plan import Plan


def start_live(plan: Plan, recorder: Recorder, address: str | None, console: Any) -> LiveServer:
    """The server on the recorder's context, every recorded channel advertised; ``address`` from
    ``--live`` ("" or None: the scenario's ``live.address``, else loopback on a port the OS chooses). Waits
    for a client's subscription when the scenario says ``live.wait``."""
    opts = plan.scenario.live
    server = LiveServer(recorder.context, address or (opts.address if opts is not None else None),
                        name=f"hil {plan.scenario.name} ({plan.run_id})")
    recorder.advertise({t: s for t, s in plan.schemas().items() if plan.records(t)})
    wait = opts.wait if opts is not None else 0.0
    console.print(f"live view: {server.url} (Foxglove: Open connection -> Foxglove WebSocket)"
                  + (f"; waiting up to {wait:g} s for a client" if wait else ""), markup=False, soft_wrap=True)
    if wait and not server.wait_for_subscriber(wait):
        console.print(f"live view: no client subscribed within {wait:g} s; running", markup=False)
    return server
