"""One node under the framework's hand: built from the plan, its parameter changes and inputs applied
before each step, its out-of-bus traffic synchronised. The same code hosts a node in the runner's process
and in its own (``hil node run``).
"""

from __future__ import annotations

from typing import Any

from hil.node import Node, NodeContext, NodeError, StallError
from hil.runner.plan import NodePlan, Plan
from hil.time.duration import format_ns


class NodeHost:
    def __init__(self, plan: Plan, node_plan: NodePlan, out_dir: str | None):
        self.plan, self.spec = plan, node_plan
        ctx = NodeContext(
            name=node_plan.name, run_id=plan.run_id, seed=plan.seed, clock=plan.clock, layout=plan.layout,
            period_ns=node_plan.period_ns,
            out_dir=out_dir, devices={d: plan.devices[d] for d in node_plan.devices},
            base_dir=plan.loaded.base_dir, stall_timeout_s=plan.scenario.stall_timeout,
        )
        self.node: Node = self._guard("construct", 0, lambda: node_plan.cls(node_plan.name, node_plan.params, ctx))
        self._params = list(plan.params.get(node_plan.name, []))
        self.label = f"node {node_plan.name!r}"

    @property
    def name(self) -> str:
        return self.spec.name

    def _guard(self, what: str, t_ns: int, fn) -> Any:
        try:
            return fn()
        except NodeError:
            raise
        except KeyboardInterrupt:
            raise
        except Exception as exc:
            raise NodeError(f"node {self.spec.name!r} ({self.spec.type}) failed in {what} at t={format_ns(t_ns)}: "
                            f"{type(exc).__name__}: {exc}") from exc

    def setup(self) -> None:
        self._guard("setup", 0, self.node.setup)

    def start(self, t_ns: int) -> None:
        self.node.now_ns = t_ns
        self._guard("start", t_ns, lambda: self.node.start(t_ns))

    def prepare(self, t_ns: int, others_sent: dict[str, int] | None) -> None:
        """Before the step at ``t_ns``: due parameter changes, visible inputs, out-of-bus traffic."""
        node = self.node
        while self._params and self._params[0][0] <= t_ns:
            _, name, value = self._params.pop(0)
            self._guard(f"set_param({name}={value!r})", t_ns, lambda: node.set_param(name, value))
        for port in node.inputs.values():
            if port._pending or port.fresh:  # nothing arrived and nothing to clear: skip
                port._advance(t_ns)
        if others_sent is not None:
            for ex in node.exchanges:
                try:
                    ex.sync(others_sent.get(ex.device, 0), self.plan.scenario.stall_timeout, t_ns)
                except StallError as exc:
                    raise StallError(f"node {self.spec.name!r} stalled at t={format_ns(t_ns)}: {exc}") from None

    def step(self, t_ns: int) -> None:
        node = self.node
        node.now_ns = t_ns
        try:  # _guard's work, inlined: this runs every step of every node
            node.step(t_ns)
        except (NodeError, KeyboardInterrupt):
            raise
        except Exception as exc:
            raise NodeError(f"node {self.spec.name!r} ({self.spec.type}) failed in step at t={format_ns(t_ns)}: "
                            f"{type(exc).__name__}: {exc}") from exc

    def stop(self) -> None:
        try:
            self.node.stop()
        except Exception:  # stop must not hide the run's own outcome
            pass

    def sent(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for ex in self.node.exchanges:
            out[ex.device] = out.get(ex.device, 0) + ex.sent
        return out
