"""What the engine asks of a transport: where samples go, and what a step must wait for.

Three implementations: :class:`~hil.engine.local.LocalTransport` (every node in this process),
:class:`~hil.engine.leader.ZenohLeader` (the runner's process of a run spread over processes: it records,
judges stalls and speaks on ``@ctl``) and :class:`~hil.engine.follower.ZenohFollower` (a node process). The
engine knows none of them: it calls the hooks below, and per host only the step hooks the transport hands
it (``hooks``), so a local virtual run pays no call it does not need.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple, Protocol

from hil.engine.host import NodeHost


class StepHooks(NamedTuple):
    """What a transport does around one host's step; None: nothing (the engine skips the call)."""

    #: ``before(t_ns)``: block until everything the step at ``t_ns`` may see from other processes is here.
    before: Callable[[int], None] | None = None
    #: ``elsewhere(device, t_ns)``: messages sent on ``device`` before ``t_ns`` by nodes in other processes.
    elsewhere: Callable[[str, int], int] | None = None
    #: ``after(t_ns)``: the step at ``t_ns`` is done (acknowledge it).
    after: Callable[[int], None] | None = None


#: A transport with nothing to do around a step (every node in this process).
NO_HOOKS = StepHooks()


class Transport(Protocol):
    def wire(self, hosts: list[NodeHost]) -> None:
        """Connect every output of these hosts (this process's nodes) to wherever its samples go."""

    def hooks(self, host: NodeHost) -> StepHooks:
        """What to do around ``host``'s steps (asked once, before the first)."""

    def started(self, hosts: list[NodeHost]) -> None:
        """Every local node has started."""

    def after_tick(self, t_ns: int) -> None:
        """Every step due at ``t_ns`` has run."""

    def finish(self, end_ns: int, stats: dict[str, Any], realtime: dict[str, list[str]] | None = None) -> None:
        """After the last tick (``stats``: the clock's per-node statistics; ``realtime``: this process's OS
        settings as applied, ``{"settings": [...], "warnings": [...]}``)."""

    def stopping(self) -> None:
        """The run is over: samples published in ``stop()`` are not recorded, in any layout."""

    def close(self) -> None:
        """Release what the transport holds (Zenoh publishers, subscribers)."""
