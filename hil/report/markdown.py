"""report.md: run summary, metrics table, details and plots. Nothing in it depends on the wall clock
except what the caller passes in ``summary``, so the same run gives the same file."""

from __future__ import annotations

from os import PathLike
from pathlib import Path

from hil.checks import CheckResult, SignalStore, canonical_ref, fmt_value

from .plots import PlotSpec, drawing, file_name
from .render import HERE, Renderer


def _cell(text: str) -> str:
    """A Markdown table cell: pipes escaped, newlines flattened."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return lines


def _specs(plots: list[PlotSpec | str] | None, results: list[CheckResult]) -> list[PlotSpec]:
    if plots is None:  # one figure per checked signal, without references (plot_specs(checks) adds them)
        plots = list(dict.fromkeys(canonical_ref(r.signal) for r in results))
    specs = [PlotSpec(p) if isinstance(p, str) else p for p in plots]
    # Mark where failed checks decided, on their signal's figure.
    out = []
    for s in specs:
        marks = tuple(r.at_s for r in results
                      if not r.passed and r.at_s is not None and canonical_ref(r.signal) == canonical_ref(s.signal))
        out.append(PlotSpec(s.signal, s.refs, s.targets, s.limits, s.windows, s.title, s.markers + marks))
    return out


def write_report(
    out_dir: str | PathLike[str],
    *,
    title: str,
    summary: dict[str, str],
    results: list[CheckResult],
    store: SignalStore,
    plots: list[PlotSpec | str] | None = None,
    extra_sections: dict[str, str] | None = None,
    error: str | None = None,
    lead: tuple[str | None, str] | None = None,
    interrupted: bool = False,
    renderer: Renderer = HERE,
) -> Path:
    """Write ``out_dir/report.md``, ``out_dir/plots/*.png`` and ``out_dir/report.html``; returns report.md's path.

    ``plots``: PlotSpecs (see ``plot_specs(checks)``) or signal references; None plots each checked
    signal. ``error`` is a run-time fault, shown at the top -- or, ``interrupted``, where the user stopped it.
    ``lead``: (a verdict that comes first instead of the checks', markdown shown right after it) -- a
    real-time run's pacing. ``renderer``: who draws the figures and the page (this process by default).
    A figure that cannot be drawn is listed as not plotted, saying why.
    """
    out = Path(out_dir)
    verdict = _headline(results, error, interrupted)
    if lead is not None and lead[0]:
        verdict = lead[0]
    lines = [f"# {title}", "", verdict, ""] + ([lead[1].rstrip(), ""] if lead is not None else []) + ["## Summary", ""]
    lines += _table(["Item", "Value"], [[k, v] for k, v in summary.items()])
    lines += ["", "## Checks", ""] + _checks_section(results)
    lines += ["", "## Plots", ""] + _plots_section(out, _specs(plots, results), store, renderer)
    for heading, body in (extra_sections or {}).items():
        lines += [f"## {heading}", "", body.rstrip(), ""]
    path = out / "report.md"
    out.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines).rstrip() + "\n", encoding="utf-8")
    renderer.page(path)  # report.html beside it, rendered from it
    return path


def _headline(results: list[CheckResult], error: str | None, interrupted: bool) -> str:
    """The report's verdict line."""
    failed = [r for r in results if not r.passed]
    if error and interrupted:
        return f"**Result: INTERRUPTED** — {error}; the checks were not evaluated."
    if error:
        return f"**Result: ERROR** — run-time fault: {error}"
    if failed:
        return f"**Result: FAILED** — {len(failed)} of {len(results)} checks failed."
    return f"**Result: PASSED** — all {len(results)} checks passed."


def _checks_section(results: list[CheckResult]) -> list[str]:
    """The checks' table and each one's details."""
    if not results:
        return ["No checks."]
    lines = _table(["Check", "Signal", "Value", "Limit", "Result"],
                   [[r.name, r.signal, fmt_value(r.value, r.unit) + (f" ({r.definition})" if r.definition else ""),
                     r.limit, _verdict(r)] for r in results])
    lines += ["", "### Details", ""]
    lines += [f"- {_verdict(r)} `{r.name}`: {r.message}" for r in results]
    return lines


def _plots_section(out: Path, specs: list[PlotSpec], store: SignalStore, renderer: Renderer) -> list[str]:
    """Each figure drawn into ``out/plots`` and linked (or why it could not be)."""
    entries: list[tuple[str, str, str | None]] = []  # label, file name, why not (None: to draw)
    drawings = []
    used: set[str] = set()
    for spec in specs:
        name = file_name(spec.signal)
        n = 2
        while name in used:  # two figures of one signal (e.g. different windows) get distinct files
            name, n = file_name(spec.signal)[:-4] + f"-{n}.png", n + 1
        used.add(name)
        label = spec.title or canonical_ref(spec.signal)
        try:
            drawings.append(drawing(spec, store, out / "plots" / name))
        except KeyError as exc:
            entries.append((label, name, str(exc.args[0] if exc.args else exc)))
            continue
        entries.append((label, name, None))
    why_not = iter(renderer.draw(drawings) if drawings else [])
    lines: list[str] = []
    for label, name, why in entries:
        why = why if why is not None else next(why_not)
        if why is not None:
            lines += [f"- {label}: not plotted ({why})", ""]
            continue
        lines += [f"### {label}", "", f"![{label}](plots/{name})", ""]
    return lines


def _verdict(r: CheckResult) -> str:
    return r.verdict if r.passed else f"**{r.verdict}**"
