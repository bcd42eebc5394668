"""An ``fmu`` node's parameters checked against its FMU's model description, before anything is opened.

Each check raises :class:`NodeError` with the parameter's place (``where``), so ``hil validate`` names the
scenario line: the interface, clocks and interface together, parameters and start values (name, causality,
type, size, range), the variables chosen as ports, and a ``step_size`` that must divide the period.
"""

from __future__ import annotations

from typing import Any

from hil.drivers.plant.model import Variable, interfaces, value_problem
from hil.node import NodeError
from hil.time.duration import format_ns, to_ns

_INTERFACES = {"cs": "co-simulation (cs)", "me": "model exchange (me)", "se": "scheduled execution (se)"}


class FmuParamsCheck:
    """The checks of one node: ``node`` its name, ``file`` the FMU, ``variables`` its model variables."""

    def __init__(self, node: str, file: str, variables: dict[str, Variable]):
        self.node, self.file, self.variables = node, file, variables

    def error(self, text: str, where: list) -> NodeError:
        return NodeError(f"node {self.node!r}: {text}", where=where)

    def names(self, causality: str) -> list[str]:
        return [n for n, v in self.variables.items() if v.causality == causality]

    def unknown(self, n: str, where: list) -> NodeError:
        return self.error(f"{self.file} has no variable {n!r} (inputs: {', '.join(self.names('input')) or 'none'}; "
                          f"outputs: {', '.join(self.names('output')) or 'none'}; "
                          f"parameters: {', '.join(self.names('parameter')) or 'none'})", where)

    def interface(self, md: Any, asked: str | None, clocks: dict[str, Any]) -> str:
        """The interface to run (``asked``, or the first of cs, me, se the FMU has), checked with its clocks."""
        has = interfaces(md)
        want = asked or next((k for k in ("cs", "me", "se") if k in has), None)
        where = ["params", "interface"] if asked else []
        if want not in has:
            raise self.error(f"{self.file} has no {_INTERFACES.get(want, 'co-simulation or model exchange')} interface "
                             f"(it has {', '.join(_INTERFACES[k] for k in has) or 'none'}; "
                             "hil runs co-simulation, model exchange and scheduled execution)", where)
        if want == "se" and not any(c.causality == "input" for c in clocks.values()):
            raise self.error(f"{self.file} offers scheduled execution but has no input clock "
                             "(nothing would activate its model partitions)", where)
        if clocks and want == "me":
            raise self.error(f"{self.file} has clocks; hil drives them in co-simulation and scheduled execution, "
                             "not in model exchange", ["params", "interface"])
        return want

    def start_values(self, params: Any) -> None:
        """``parameters`` and ``start_values``: known names, parameters that are parameters, values that fit."""
        for field in ("parameters", "start_values"):
            for n, value in getattr(params, field).items():
                v = self.variables.get(n)
                if v is None:
                    raise self.unknown(n, ["params", field, n])
                if field == "parameters" and v.causality != "parameter":
                    raise self.error(f"{n!r} is not a parameter of {self.file} (it is {v.causality}; put it in "
                                     "start_values)", ["params", field, n])
                problem = value_problem(v, value)
                if problem:
                    raise self.error(f"{field} {n!r}: {problem}", ["params", field, n])

    def ports(self, params: Any) -> tuple[list[str], list[str]]:
        """The variables that become input and output ports (default: every numeric input / output)."""
        variables = self.variables

        def numeric(causality: str) -> list[str]:
            return [n for n in self.names(causality) if variables[n].kind not in ("str", "bin")
                    and variables[n].type != "Clock"]

        ins = params.inputs if params.inputs is not None else numeric("input")
        outs = params.outputs if params.outputs is not None else numeric("output")
        for field, listed in (("inputs", ins), ("outputs", outs)):
            for n in listed:
                v = variables.get(n)
                if v is None:
                    raise self.unknown(n, ["params", field])
                if v.kind in ("str", "bin"):
                    raise self.error(f"{n!r} is a {v.type} variable; ports carry numbers (set it with start_values "
                                     "or from the timeline)", ["params", field])
                if v.type == "Clock":
                    raise self.error(f"{n!r} is a clock: it has a port of its own (leave it out of {field})",
                                     ["params", field])
        for n in ins:
            v = variables[n]
            if not v.settable_in_run:
                raise self.error(f"{n!r} cannot be an input port (it is {v.causality}, {v.variability})",
                                 ["params", "inputs"])
        return list(ins), list(outs)

    def step_size(self, step_size: Any, period_ns: int) -> None:
        if step_size is not None and period_ns > 0:
            h = to_ns(step_size)
            if h <= 0 or period_ns % h:
                raise self.error(f"step_size {step_size} does not divide the node's period ({format_ns(period_ns)}): "
                                 "the FMU is stepped a whole number of times a period", ["params", "step_size"])
