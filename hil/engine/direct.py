"""Direct links between the node processes of a run on one host: the runner's router off the path of
the frames between them.

In lockstep across two processes a step waits for one frame each way; through the runner's router each
frame is two hops (in and out of the router's process: its receiving thread, its sending thread), directly
one. Measured (``bench/bench_hop.py``, docs/PERFORMANCE.md): a raw Zenoh round trip between two processes,
the way a run makes it, 356 µs through a router and 216 µs over a direct link in one sitting.

How: each node process is a Zenoh *peer* (not a client) that listens on a loopback port of its own (the
runner picks one per process and writes them in the plan, as it picks its own) and connects to the runner
and to each process it exchanges frames with (``linked``; of each pair, the one whose name sorts later
connects, retrying every 10-100 ms until the other listens), presenting and checking the run's secret on
those links as on the router's. No gossip: only the pairs that exchange frames are linked. The runner
still hears every frame (its subscriber on ``@ack/*`` is on its own link to each peer): it records, judges
stalls and names lost processes as before.

A Zenoh router does not route between two of its peers (measured, eclipse-zenoh 1.10: 0 of 5 puts got
through without the direct link): a frame published before the link to its consumer is up, with the
consumer's subscriptions declared over it, would be lost. So a node process, once it has declared its
subscriptions, declares one on ``@reach/<its process>`` and waits until it sees that subscription of every
process it exchanges frames with (``linked``) -- declarations travel in order over one link, so their frame
subscriptions are known then too -- and only then declares its liveliness token, which the runner waits for
before it says go.

Only where every node process is one the runner started on this host, on its own loopback router with
the scenario's Zenoh settings left at their defaults (``usable``): a node on another host, a rig's own
router, TLS or access control keep every node process a client of the router, as before.

**Opt-in** (``HIL_NODE_LINKS=direct``; the default is ``unix`` where the platform has Unix-domain sockets,
``hil.engine.sockets``, else ``router``): measured on the CAN slice in two process groups
under load 4-6 it moved Zenoh's work from the runner (its Zenoh threads -40 %) to the node processes (each
producer writes its frame on two links; their Zenoh threads +10-30 µs a step) without a wall-time gain
that shows above the load's noise (docs/PERFORMANCE.md, issue 25's section); the hop it saves is worth
measuring again on a quiet machine.
"""

from __future__ import annotations

import os
import socket
import time
from typing import Any

import zenoh

from hil.bus import keys
from hil.bus.session import free_tcp_endpoint, is_local_endpoint
from hil.engine.remote import _proc_key
from hil.engine.system import System

#: ``direct``: the node processes linked directly; ``unix``: their frames over Unix-domain sockets
#: (``hil.engine.sockets``); ``router``: every one a client of the router, its frames through it.
LINKS_ENV = "HIL_NODE_LINKS"
#: Sockets where the platform has them: the CAN slice in two groups 0.29-0.52x the router's time a step, half
#: the CPU (docs/PERFORMANCE.md, "Same-host socket links for frames"); where ``usable`` says no, the router.
DEFAULT_LINKS = "unix" if hasattr(socket, "AF_UNIX") else "router"
#: A node process's Zenoh settings besides its endpoints: no gossip (its links are the ones it is given), no
#: wait at open for scouting (Zenoh's 0.5 s for a peer), and a link to a process that does not listen yet
#: retried soon (they start together).
PEER_SETTINGS = {"scouting/gossip/enabled": False, "scouting/delay": 0,
                 "connect/retry": {"period_init_ms": 10, "period_max_ms": 100, "period_increase_factor": 1.5}}


def usable(endpoint: str, connect: list[str], extra: dict[str, Any], external: set[str], mode: str = "direct") -> bool:
    """Whether the runner's node processes link directly: its router on loopback TCP, no router of the
    rig's own, no Zenoh settings of the scenario's (TLS, access control, authentication), no node run by
    hand elsewhere, and asked for (``HIL_NODE_LINKS=direct``; ``mode="unix"``: over sockets,
    ``hil.engine.sockets``, the default)."""
    return (os.environ.get(LINKS_ENV, DEFAULT_LINKS) == mode and endpoint.startswith("tcp/")
            and is_local_endpoint(endpoint) and not connect and not extra and not external)


def endpoints(system: System, processes: list[str]) -> dict[str, str]:
    """Process -> the loopback endpoint it listens on, for those that exchange frames with another (the
    runner's choice, written in the plan)."""
    return {p: free_tcp_endpoint() for p in processes if linked(system, p)}


def connects(system: System, process: str, links: dict[str, str]) -> list[str]:
    """The endpoints ``process`` connects to: of each linked pair, the later name connects to the earlier."""
    return [links[p] for p in sorted(linked(system, process)) if p < process and p in links]


def linked(system: System, process: str) -> set[str]:
    """The node processes ``process`` exchanges frames with: it feeds one of their nodes, one of theirs
    feeds it, or they share a device (the runner's process is not one: every peer links to it)."""
    proc = {m.name: m.process for m in system.members}
    out = set()
    for w in system.wires:
        a, b = proc[w.node], proc[w.source_node]
        if process in (a, b) and a != b:
            out.add(b if a == process else a)
    mine = {dev for m in system.members if m.process == process for dev in m.exchanges}
    out |= {m.process for m in system.members if m.process != process and mine.intersection(m.exchanges)}
    return {p for p in out if not p.startswith("@")}


def reach_key(run_id: str, process: str) -> str:
    return keys.control_key(run_id, "reach", _proc_key(process))


class Reach:
    """This process's ``@reach`` subscription, and the wait until every linked process's is seen."""

    def __init__(self, session: zenoh.Session, system: System, process: str):
        self.session, self.run_id = session, system.run_id
        self.others = sorted(linked(system, process))
        # (kept for the whole run: a linked process may still be waiting to see it)
        self._sub = session.declare_subscriber(reach_key(self.run_id, process), lambda sample: None)

    def wait(self, timeout_s: float) -> list[str]:
        """Wait until the subscription of every linked process is known here (over a direct link); the
        processes still not reached after ``timeout_s`` (empty: all are)."""
        pubs = {p: self.session.declare_publisher(reach_key(self.run_id, p)) for p in self.others}
        deadline = time.monotonic() + timeout_s
        try:
            while True:
                missing = [p for p, pub in pubs.items() if not pub.matching_status.matching]
                if not missing or time.monotonic() > deadline:
                    return missing
                time.sleep(0.002)
        finally:
            for pub in pubs.values():
                pub.undeclare()
