"""One node under the framework's hand: built and declared, its devices opened and closed, its parameter
changes, inputs and out-of-bus traffic applied before each step, every failure named after it."""

from __future__ import annotations

from typing import Any, Callable

import msgspec

from hil.bus.schemas import Log
from hil.engine.system import Member
from hil.node import Node, NodeError, StallError
from hil.time.duration import format_ns


def _describe(exc: BaseException) -> str:
    if isinstance(exc, SystemExit):
        return f"it called sys.exit({exc.code!r})"
    return f"{type(exc).__name__}: {exc}"


class NodeHost:
    def __init__(self, member: Member, stall_timeout_s: float = 10.0):
        self.member = member
        self.name = member.name
        self.label = f"node {member.name!r}"
        self.stall_timeout_s = stall_timeout_s
        self.node: Node = self._guard("construct", 0, member.make)
        self._type = type(self.node).__name__
        self._params = list(member.params)
        self._opened: list[tuple[str, Any]] = []
        self._inputs: tuple = ()  # the node's input ports (declared by now: taken at start)

    def _guard(self, what: str, t_ns: int, fn: Callable[[], Any]) -> Any:
        try:
            return fn()
        except (NodeError, KeyboardInterrupt):
            raise
        except (Exception, SystemExit) as exc:  # sys.exit() in a node is its failure, not the run's exit code
            raise NodeError(f"node {self.name!r} ({getattr(self, '_type', '?')}) failed in {what} at "
                            f"t={format_ns(t_ns)}: {_describe(exc)}") from exc

    # -- lifecycle ----------------------------------------------------------------------------------
    def setup(self) -> None:
        """Declarations only. Every node has a ``log`` output, so its ports are known before it runs."""
        self._guard("setup", 0, self.node.setup)
        if "log" not in self.node.outputs:
            self.node.output("log", Log)

    def open(self) -> None:
        """Open the declared devices, then the node's own resources; a failure closes what was opened."""
        node = self.node
        try:
            for name, handle in node.devices.items():
                plugin = node.ctx.devices[name].plugin
                self._open_device(name, plugin, handle)
                self._opened.append((name, handle))
            self._guard("open", 0, node.open)
        except BaseException:
            self.close()
            raise

    def _open_device(self, name: str, plugin: Any, handle: Any) -> None:
        """Every kind's failed open reads alike, whether or not its handle is on the device base (which says
        it so itself): ``node 'x' failed opening device 'y': ...``."""
        try:
            plugin.open(handle)
        except (NodeError, KeyboardInterrupt):
            raise
        except (Exception, SystemExit) as exc:
            raise NodeError(f"node {self.name!r} failed opening device {name!r}: {_describe(exc)}") from exc

    def start(self, t_ns: int) -> None:
        self._inputs = tuple(self.node.inputs.values())
        self.node.now_ns = t_ns
        self._guard("start", t_ns, lambda: self.node.start(t_ns))

    def prepare(self, t_ns: int, others_sent: dict[str, int] | None) -> None:
        """Before the step at ``t_ns``: due parameter changes, visible inputs, out-of-bus traffic."""
        if self._params and self._params[0][0] <= t_ns:
            self._set_params(t_ns)
        try:
            for port in self._inputs:
                if port._pending or port.fresh:  # nothing arrived and nothing to clear: skip
                    port._advance(t_ns)
        except msgspec.ValidationError as exc:  # a payload that does not fit the schema (from another process)
            raise NodeError(f"node {self.name!r}: a sample on input {port.name!r} at t={format_ns(t_ns)} "
                            f"does not fit {port.schema.__name__}: {exc}") from None
        if others_sent is not None:
            for ex in self.node.exchanges:
                try:
                    ex.sync(others_sent.get(ex.device, 0), self.stall_timeout_s, t_ns)
                except StallError as exc:
                    raise StallError(f"node {self.name!r} stalled at t={format_ns(t_ns)}: {exc}") from None

    def _set_params(self, t_ns: int) -> None:
        """The parameter changes due at ``t_ns``."""
        while self._params and self._params[0][0] <= t_ns:
            _, name, value = self._params.pop(0)
            self._guard(f"set_param({name}={value!r})", t_ns, lambda: self.node.set_param(name, value))

    def step(self, t_ns: int) -> None:
        """The node's step at ``t_ns`` (the engine runs this inline, every step of every node)."""
        node = self.node
        node.now_ns = t_ns
        try:  # _guard's work, inlined
            node.step(t_ns)
        except (NodeError, KeyboardInterrupt):
            raise
        except (Exception, SystemExit) as exc:
            raise self.step_error(t_ns, exc) from exc

    def step_error(self, t_ns: int, exc: BaseException) -> NodeError:
        """What a failure of the node's step at ``t_ns`` raises."""
        return NodeError(f"node {self.name!r} ({self._type}) failed in step at t={format_ns(t_ns)}: {_describe(exc)}")

    def stop(self) -> None:
        """The node's stop, then its devices closed whatever happened; a failure in stop raises NodeError."""
        try:
            self._guard("stop", self.node.now_ns, self.node.stop)
        finally:
            self.close()

    def close(self) -> None:
        while self._opened:
            name, handle = self._opened.pop()
            try:
                self.node.ctx.devices[name].plugin.close(handle)
            except Exception:
                pass

    def sent(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for ex in self.node.exchanges:
            out[ex.device] = out.get(ex.device, 0) + ex.sent
        return out
