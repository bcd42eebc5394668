"""The report's "Node logs" section: the lines nodes logged on their ``log`` channels (an FMU's own log with
``fmi_logging``, a driver's notes), in time order, as a Markdown table."""

from __future__ import annotations


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def log_section(lines: list[tuple[int, str, str, str]], total: int) -> str:
    """``lines`` as ``(t_ns, node, level, text)``; ``total`` counts those not kept too (the recording has all)."""
    rows = ["| t | node | level | text |", "|---|---|---|---|"]
    for t_ns, node, level, text in sorted(lines, key=lambda r: r[0]):
        rows.append(f"| {t_ns / 1e9:.9g} s | {_cell(node)} | {_cell(level)} | {_cell(text)} |")
    if total > len(lines):
        rows.append(f"\n{total - len(lines)} more line(s) in the recording (the `<node>/log` channels).")
    return "\n".join(rows)
