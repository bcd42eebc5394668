"""Huang & Ishibashi 2024 beside our runs: the dual-user force-feedback experiment (``hil report force_feedback``).

Each trial is a run of ``scenarios/force_feedback/experiment.yaml`` (a point of its sweep): the condition
(method, one-way delays d1, d2) comes from the run's resolved ``scenario.yaml`` (the ``teleop.slave``
node's ``method`` and ``delays``), the trial's force from its recording (the slave's ``force`` output,
|F| of arm 2's CAN force sensor every 3.5 ms): the average and the maximum of |F| over the trial.

The statistics are the paper's (§3.1): per condition the mean over trials of both with its 95 % Student-t
confidence interval, two-sample t-tests (scipy's ``ttest_ind``) between conditions. The paper's force
values did not survive (its figures are images), so what is compared is what it states: four relative
findings, evaluated here as checks on our data (:func:`findings`), and the structure of its Fig. 7
(how often two conditions are *not* significantly different, by the difference of their total delay).
The paper's side comes from ``data/force_feedback_huang2024.json``, with its source.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hil.record.reader import RecordingSignals
from hil.report.paper import Row, comparison_table, paper_data, read_scenario, run_folders, write_markdown
from hil.report.plots import save_figure
from hil.report.sweep import confidence_interval
from hil.time.duration import to_ns

NAME = "force_feedback"
#: What ``hil report force_feedback`` runs without run folders (the experiment itself is a 1500-run sweep:
#: run it with ``hil sweep`` and give the report its folder).
SCENARIOS = "scenarios/force_feedback"
DATA = "force_feedback_huang2024"
#: The scenario whose runs are trials of the experiment (others given to the report are left out, named).
SCENARIO = "force_feedback"
SLAVE_TYPE = "teleop.slave"
METHODS = ("conventional", "method1", "method2")
METRICS = ("avg", "max")
ALPHA = 0.05


@dataclass(frozen=True)
class Trial:
    method: str
    d1: int  # one-way delays, ms
    d2: int
    avg: float  # mean |F| over the trial [N]
    max: float  # max |F| [N]
    path: str = ""


@dataclass
class Condition:
    method: str
    d1: int
    d2: int
    avg: np.ndarray = field(repr=False)
    max: np.ndarray = field(repr=False)

    @property
    def total(self) -> int:
        return self.d1 + self.d2

    def mean(self, metric: str) -> float:
        return float(np.mean(getattr(self, metric)))

    def ci(self, metric: str) -> float:
        return confidence_interval(getattr(self, metric))[1]


@dataclass
class Finding:
    id: str
    title: str
    passed: bool
    detail: str
    advisory: bool = False


# -- reading the runs -------------------------------------------------------------------------------
def read_trial(run_dir: str | Path) -> Trial | None:
    """The trial a run folder holds, or None when it is not a run of the experiment."""
    run_dir = Path(run_dir)
    doc = read_scenario(run_dir)
    if doc.get("name") != SCENARIO:
        return None
    slave = next((n for n in doc["rig"]["nodes"] if n.get("type") == SLAVE_TYPE), None)
    if slave is None:
        return None
    params = slave.get("params", {})
    d1, d2 = (round(to_ns(d) / 1e6) for d in params.get("delays", (0, 0)))
    ref = f"{slave['name']}/force"
    _, f = RecordingSignals.from_file(str(run_dir / "recording.mcap"), keep=lambda topic: topic == ref).series(ref)
    if f.size == 0:
        raise ValueError(f"{run_dir}: the recording holds no {ref} samples")
    return Trial(params.get("method", "conventional"), d1, d2, float(np.mean(f)), float(np.max(f)), str(run_dir))


def conditions(trials: Iterable[Trial]) -> dict[tuple[str, int, int], Condition]:
    grouped: dict[tuple[str, int, int], list[Trial]] = {}
    for t in trials:
        grouped.setdefault((t.method, t.d1, t.d2), []).append(t)
    return {k: Condition(*k, avg=np.array([t.avg for t in ts]), max=np.array([t.max for t in ts]))
            for k, ts in sorted(grouped.items())}


# -- statistics -------------------------------------------------------------------------------------
def p_value(a: Condition, b: Condition, metric: str) -> float:
    """Two-sided two-sample Student t-test (equal variances) of a metric between conditions: scipy's
    ``ttest_ind``, from the samples' means and standard deviations (the same p, ten times faster)."""
    from scipy.stats import ttest_ind_from_stats

    x, y = getattr(a, metric), getattr(b, metric)
    if len(x) < 2 or len(y) < 2:
        return math.nan
    sx, sy = float(np.std(x, ddof=1)), float(np.std(y, ddof=1))
    if sx == sy == 0.0:
        return 1.0 if np.mean(x) == np.mean(y) else 0.0
    return float(ttest_ind_from_stats(np.mean(x), sx, len(x), np.mean(y), sy, len(y)).pvalue)


def not_different(a: Condition, b: Condition) -> bool:
    """Fig. 7's yellow cell: at least one of the two p-values above 0.05."""
    return max(p_value(a, b, "avg"), p_value(a, b, "max")) > ALPHA


def yellow_share(conds: Sequence[Condition]) -> dict[int, tuple[int, int]]:
    """|difference of total delay| -> (pairs not significantly different, pairs), over every pair of conditions."""
    out: dict[int, list[int]] = {}
    for a, b in itertools.combinations(conds, 2):
        cell = out.setdefault(abs(a.total - b.total), [0, 0])
        cell[0] += not_different(a, b)
        cell[1] += 1
    return {k: (v[0], v[1]) for k, v in sorted(out.items())}


def _method(conds: dict, method: str) -> dict[tuple[int, int], Condition]:
    return {(c.d1, c.d2): c for (m, _, _), c in conds.items() if m == method}


def _spearman(x: Sequence[float], y: Sequence[float]) -> float:
    from scipy.stats import spearmanr

    return float(spearmanr(x, y).statistic)


# -- the paper's findings as checks -------------------------------------------------------------------
def findings(conds: dict[tuple[str, int, int], Condition]) -> list[Finding]:
    """The paper's relative findings evaluated on our conditions (digest §5.7 S1, S2, S4, S5).

    Each needs its conditions; a finding whose conditions are missing fails, saying which."""
    conv, m1, m2 = (_method(conds, m) for m in METHODS)
    return [_grows_with_delay(conv), _equal_total(conv), _weighting_reduces(conv, m2),
            _method1_weakness(conv, m1), _method1_large_delay(conv, m1), _method2_below_method1(m1, m2)]


def _missing(id_, title, what, advisory=False) -> Finding:
    return Finding(id_, title, False, f"not evaluable: the runs hold no {what}", advisory)


def _grows_with_delay(conv: dict) -> Finding:
    title = "force grows with delay (conventional)"
    if (0, 0) not in conv or len(conv) < 2:
        return _missing("grows_with_delay", title, "conventional (0, 0) and a delayed pair")
    base = conv[(0, 0)]
    far = max((c for k, c in conv.items() if k != (0, 0)), key=lambda c: (c.total, -abs(c.d1 - c.d2)))
    problems, notes = [], []
    for metric in METRICS:
        p = p_value(far, base, metric)
        notes.append(f"{metric} |F| ({far.d1},{far.d2}) {far.mean(metric):.3f} N vs (0,0) {base.mean(metric):.3f} N, p = {p:.2g}")
        if not (far.mean(metric) > base.mean(metric) and p < ALPHA):
            problems.append(f"{metric} |F| at ({far.d1},{far.d2}) is not significantly above (0,0)")
    for d1 in sorted({k[0] for k in conv}):
        row = sorted((k[1], c) for k, c in conv.items() if k[0] == d1)
        if len(row) < 3:
            continue
        for metric in METRICS:
            rho = _spearman([d for d, _ in row], [c.mean(metric) for _, c in row])
            notes.append(f"d1 = {d1}: Spearman rho(d2, {metric}) = {rho:.2f}")
            if d1 <= 100 and not rho >= 0.8:
                problems.append(f"d1 = {d1} ms: {metric} |F| does not rise with d2 (rho {rho:.2f} < 0.8)")
    return Finding("grows_with_delay", title, not problems, "; ".join(problems or notes))


def _equal_total(conv: dict) -> Finding:
    title = "equal total delay gives equal force (conventional)"
    groups: dict[int, list[Condition]] = {}
    for c in conv.values():
        groups.setdefault(c.total, []).append(c)
    pairs = [(a, b) for g in groups.values() for a, b in itertools.combinations(g, 2)]
    if not pairs:
        return _missing("equal_total_equal_force", title, "two conventional pairs with the same total delay")
    same = [not_different(a, b) for a, b in pairs]
    share = sum(same) / len(same)
    spread = max(abs(c.mean("avg") / np.mean([x.mean("avg") for x in g]) - 1.0)
                 for g in groups.values() if len(g) > 1 for c in g)
    different = [f"({a.d1},{a.d2}) vs ({b.d1},{b.d2})" for (a, b), s in zip(pairs, same) if not s]
    passed = share >= 0.9 and spread <= 0.10
    detail = (f"{sum(same)} of {len(same)} equal-total pairs not significantly different (need >= 90 %); "
              f"group means within {spread:.1%} of their group's mean (need <= 10 %)"
              + (f"; different: {', '.join(different)}" if different else ""))
    return Finding("equal_total_equal_force", title, passed, detail)


def _weighting_reduces(conv: dict, m2: dict) -> Finding:
    title = "weighting by delay (method 2) reduces force at large delay differences"
    keys = sorted(k for k in conv if k in m2 and abs(k[1] - k[0]) >= 200)
    if not keys:
        return _missing("weighting_reduces_force", title, "conventional and method 2 runs with |d2 - d1| >= 200 ms")
    lower = [k for k in keys if m2[k].mean("avg") < conv[k].mean("avg")]
    widest = max(keys, key=lambda k: (abs(k[1] - k[0]), k))
    p = p_value(m2[widest], conv[widest], "avg")
    passed = len(lower) >= 0.8 * len(keys) and m2[widest].mean("avg") < conv[widest].mean("avg") and p < ALPHA
    return Finding("weighting_reduces_force", title, passed,
                   f"method 2 below conventional in {len(lower)} of {len(keys)} pairs with |d2 - d1| >= 200 ms "
                   f"(need >= 80 %); at {widest}: {m2[widest].mean('avg'):.3f} vs {conv[widest].mean('avg'):.3f} N, "
                   f"p = {p:.2g} (need < 0.05)")


def _method1_weakness(conv: dict, m1: dict) -> Finding:
    title = "method 1's small-delay weakness: conventional beats it at (0, 100)"
    k = (0, 100)
    if k not in conv or k not in m1:
        return _missing("method1_small_delay_weakness", title, "conventional and method 1 runs at (0, 100)")
    c, m = conv[k].mean("avg"), m1[k].mean("avg")
    return Finding("method1_small_delay_weakness", title, c < m,
                   f"at (0, 100): conventional {c:.3f} N, method 1 {m:.3f} N (p = {p_value(conv[k], m1[k], 'avg'):.2g})")


def _method1_large_delay(conv: dict, m1: dict) -> Finding:
    title = "method 1 beats conventional at large delay (d_lo <= 50 ms, d_hi in 250, 300, 600 ms)"
    keys = sorted(k for k in conv if k in m1 and k[0] <= 50 and k[1] in (250, 300, 600))
    if not keys:
        return _missing("method1_large_delay", title, "such pairs", advisory=True)
    lower = [k for k in keys if m1[k].mean("avg") < conv[k].mean("avg")]
    return Finding("method1_large_delay", title, len(lower) >= 0.6 * len(keys),
                   f"method 1 below conventional in {len(lower)} of {len(keys)} pairs", advisory=True)


def _method2_below_method1(m1: dict, m2: dict) -> Finding:
    title = "method 2 at or below method 1 (paper: Fig. 9 against Fig. 10, no t-test)"
    keys = sorted(k for k in m1 if k in m2 and k[0] <= 50 and k[1] >= 100)
    if not keys:
        return _missing("method2_below_method1", title, "method 1 and method 2 runs with d_lo <= 50, d_hi >= 100 ms",
                        advisory=True)
    lower = [k for k in keys if m2[k].mean("avg") <= m1[k].mean("avg")]
    return Finding("method2_below_method1", title, len(lower) >= 0.75 * len(keys),
                   f"method 2 at or below method 1 in {len(lower)} of {len(keys)} pairs (need >= 75 %)", advisory=True)


# -- the report -------------------------------------------------------------------------------------
def _cell(text: str) -> str:
    """Text for a Markdown table cell: its bars (|F|, |d2 - d1|) escaped."""
    return text.replace("|", "\\|")


def _trial_counts(conds: Sequence[Condition]) -> str:
    counts = sorted({len(c.avg) for c in conds})
    return "-".join(map(str, [counts[0], counts[-1]] if len(counts) > 1 else counts)) if counts else "0"


def plot_force_against_total(conds: dict, metric: str, path: Path) -> Path:
    """Mean |F| per condition against d1 + d2, one series per method, with 95 % CIs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i, method in enumerate(METHODS):
        cs = sorted(_method(conds, method).values(), key=lambda c: (c.total, c.d1))
        if not cs:
            continue
        x = [c.total + (i - 1) * 6 for c in cs]  # side by side at the same total
        ax.errorbar(x, [c.mean(metric) for c in cs], yerr=[c.ci(metric) for c in cs], fmt="o", ms=4, capsize=3,
                    label=method)
    ax.set_xlabel("total one-way delay d1 + d2 [ms]")
    ax.set_ylabel(f"{'average' if metric == 'avg' else 'maximum'} |F| per trial [N], mean and 95 % CI")
    path = save_figure(fig, ax, path)
    plt.close(fig)
    return path


def write_report(run_dirs: Sequence[str | Path], out_dir: str | Path) -> Path:
    """The paper's findings and Fig. 7's structure beside ours, per-condition statistics and plots."""
    out_dir = Path(out_dir)
    paper = paper_data(DATA, __package__)
    trials, skipped = [], []
    for d in run_folders(run_dirs):
        t = read_trial(d)
        (trials if t is not None else skipped).append(t if t is not None else d)
    if not trials:
        raise ValueError(f"no runs of the {SCENARIO!r} scenario among {len(skipped)} run folder(s)")
    conds = conditions(trials)
    found = findings(conds)
    lines = [f"# Huang & Ishibashi 2024 beside our runs: dual-user force feedback under delay", "",
             f"Source: {paper['source']}", "", paper["note"], "",
             f"{len(trials)} trials in {len(conds)} conditions"
             + (f"; {len(skipped)} run folder(s) of other scenarios left out" if skipped else "") + ".", "",
             "## The paper's findings, checked on our runs", "",
             "| Finding | Paper (source) | Ours | Result |", "|---|---|---|---|"]
    stated = {f["id"]: f for f in paper["findings"]}
    for f in found:
        src = stated.get(f.id, {}).get("source", "digest 5.7")
        verdict = ("holds" if f.passed else "does not hold") + (" (advisory)" if f.advisory else "")
        lines.append(f"| {_cell(f.title)} | {src} | {_cell(f.detail)} | {verdict} |")
    conv = [c for (m, _, _), c in conds.items() if m == "conventional"]
    share = yellow_share(conv)
    ys = paper["yellow_share"]
    rows = []
    for delta, yellow, legible in zip(ys["delta_total_ms"], ys["yellow"], ys["legible"]):
        if delta in share:
            ours_yes, ours_n = share[delta]
            rows.append(Row(_cell(f"|Δ total| = {delta} ms"), round(100.0 * yellow / legible, 1),
                            round(100.0 * ours_yes / ours_n, 1), unit="%",
                            note=f"paper {yellow}/{legible} legible pairs, ours {ours_yes}/{ours_n}", diff="points"))
    lines += ["", "## Fig. 7: pairs of conditions not significantly different (conventional)", "",
              f"{ys['source']}. Ours: every pair of our conventional conditions, t-tests on both metrics, with "
              f"{_trial_counts(conv)} trials per condition (the paper: {paper['trials']['value']}; fewer trials "
              "find fewer differences).", ""]
    lines += comparison_table(rows, first="Pairs with a p-value > 0.05") if rows else ["(no pairs)"]
    lines += ["", "## Our conditions", "", "| Method | d1 [ms] | d2 [ms] | trials | average |F| [N] (95 % CI) | "
              "maximum |F| [N] (95 % CI) |", "|---|---|---|---|---|---|"]
    for c in conds.values():
        lines.append(f"| {c.method} | {c.d1} | {c.d2} | {len(c.avg)} | {c.mean('avg'):.3f} ± {c.ci('avg'):.3f} | "
                     f"{c.mean('max'):.3f} ± {c.ci('max'):.3f} |")
    lines += ["", "## Force against total delay", ""]
    for metric in METRICS:
        png = plot_force_against_total(conds, metric, out_dir / "plots" / f"force_{metric}_vs_total_delay.png")
        lines.append(f"![{metric} |F| against total delay](plots/{png.name})")
    path = out_dir / "paper_report.md"
    write_markdown(path, lines)
    return path
