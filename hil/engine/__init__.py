"""The engine: the one stepping loop every layout and clock runs (:mod:`.loop`), the nodes under it
(:mod:`.host`), its clocks (:mod:`.clock`), and its transports (:mod:`.transport`, the protocol) — local
(:mod:`.local`) and, between processes, the runner's (:mod:`.leader`) and a node process's
(:mod:`.follower`) over Zenoh (:mod:`.remote`). What it runs is a :class:`~hil.engine.system.System`."""

from hil.engine.loop import Engine
from hil.engine.system import Member, Pacing, System, Wire

__all__ = ["Engine", "Member", "Pacing", "System", "Wire"]
