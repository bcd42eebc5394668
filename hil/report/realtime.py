"""The real-time part of a run's report, shown first: whether the pacing held its budget, each node's
lateness (p50, p99, p99.9, max against its own release), its response against the deadline, its late
steps against the budget, and what each process asked the OS for and got."""

from __future__ import annotations


def realtime_lead(stats: dict[str, dict[str, float]], settings: dict[str, dict[str, list[str]]], *, lost: bool,
                  why: str) -> tuple[str | None, str]:
    """(the verdict line when real time was lost, else None; the section's markdown)."""
    headline = None
    lines = ["## Real time", ""]
    if lost:
        headline = f"**Result: REAL TIME LOST** — {why}. The checks are not judged (real time lost)."
    elif stats:
        lines += ["Real time held: every node within its budget (late steps: "
                  + ", ".join(f"{n} {s.get('late', 0):.0f}" for n, s in stats.items()) + ").", ""]
    if stats:
        lines += ["| node | steps | late | skipped | past deadline | lateness p50 µs | p99 µs | p99.9 µs | max µs "
                  "| response p99 µs | deadline µs |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for name, s in stats.items():
            lines.append(f"| {name} | {s['steps']:.0f} | {s.get('late', s['skipped']):.0f} | {s['skipped']:.0f} | "
                         f"{s['overruns']:.0f} | {s['jitter_p50_us']:.1f} | {s['jitter_p99_us']:.1f} | "
                         f"{s['jitter_p999_us']:.1f} | {s['jitter_max_us']:.1f} | {s.get('response_p99_us', 0):.1f} | "
                         f"{s.get('deadline_us', 0):g} |")
        lines += ["", "Lateness: a step's start against its release (the tick's time plus the steps this thread ran "
                  "before it in that tick); response: its end against the tick's time. A step is late when it was "
                  "skipped, started later than the budget's lateness, or ended after its deadline.", ""]
    for proc, r in settings.items():
        lines.append(f"- {proc}: " + "; ".join(r.get("settings", [])))
        lines += [f"  - warning: {w}" for w in r.get("warnings", [])]
    if not settings:
        lines.append("- OS settings: none asked (realtime.policy, priority, cpus, mlock, gc)")
    return headline, "\n".join(lines)
