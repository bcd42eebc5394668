"""A run's live view: its recorded channels advertised on a Foxglove WebSocket server as the run starts."""

from __future__ import annotations

import os
from typing import Any

from hil.record.live import LiveError, LiveServer
from hil.record.writer import Recorder
from hil.scenario.plan import Plan


def start_live(plan: Plan, recorder: Recorder, address: str | None, console: Any) -> LiveServer:
    """The server on the recorder's context, every recorded channel advertised; ``address`` from
    ``--live`` ("" or None: the scenario's ``live.address``, else loopback on a port the OS chooses). Waits
    for a client's subscription when the scenario says ``live.wait``."""
    opts = plan.scenario.live
    server = LiveServer(recorder.context, address or (opts.address if opts is not None else None),
                        name=f"hil {plan.scenario.name} ({plan.run_id})", tls=_tls(plan, opts))
    recorder.advertise({t: s for t, s in plan.schemas().items() if plan.records(t)})
    wait = opts.wait if opts is not None else 0.0
    console.print(f"live view: {server.url} (Foxglove: Open connection -> Foxglove WebSocket)"
                  + (f"; waiting up to {wait:g} s for a client" if wait else ""), markup=False, soft_wrap=True)
    if not server.loopback and not server.tls:
        console.print(f"warning: the live view listens on {server.host} without TLS: whoever reaches the port "
                      "sees the run (live.tls_cert / live.tls_key serve wss://)", markup=False, style="yellow")
    if wait and not server.wait_for_subscriber(wait):
        console.print(f"live view: no client subscribed within {wait:g} s; running", markup=False)
    return server


def _tls(plan: Plan, opts) -> tuple[bytes, bytes] | None:
    """The scenario's certificate and key (paths relative to it), read now; None without them."""
    if opts is None or (opts.tls_cert is None and opts.tls_key is None):
        return None
    if opts.tls_cert is None or opts.tls_key is None:
        raise LiveError("live view: tls_cert and tls_key go together")
    out = []
    for path in (opts.tls_cert, opts.tls_key):
        full = os.path.join(plan.loaded.base_dir, os.path.expanduser(path))
        try:
            with open(full, "rb") as f:
                out.append(f.read())
        except OSError as exc:
            raise LiveError(f"live view: cannot read {full}: {exc.strerror}") from None
    return out[0], out[1]
