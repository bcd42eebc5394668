"""PNG plots of checked signals: the signal, its references overlaid, check windows shaded.

Uses matplotlib's Figure and the Agg canvas directly (no pyplot), so a library call never switches the
user's backend or leaks figures. PNGs carry no software/date metadata, so the same data gives the same
bytes run after run. matplotlib is imported on first draw, not with this module: ``hil run``'s process reads
the specs and hands the drawing to its report process (``hil.runner.report_process``), which imported it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hil.checks import Bounds, Check, Latency, Nees, Nis, SignalStore, canonical_ref
from hil.checks.spec import _Referenced
from hil.checks.store import ArrayStore

if TYPE_CHECKING:
    from matplotlib.figure import Figure


@dataclass(frozen=True)
class PlotSpec:
    """One figure. Windows are ``(start_ns, end_ns or None for the end of the run)``."""

    signal: str
    refs: tuple[str, ...] = ()
    targets: tuple[float, ...] = ()
    limits: tuple[float, ...] = ()
    windows: tuple[tuple[int, int | None], ...] = ()
    title: str | None = None
    markers: tuple[float, ...] = field(default=(), compare=False)  # run times (s) to mark, e.g. failures


def plot_specs(checks: list[Check]) -> list[PlotSpec]:
    """One PlotSpec per checked signal, in order of first appearance, merging what its checks name."""
    acc: dict[str, dict[str, list]] = {}
    for c in checks:
        if isinstance(c, Nees):  # a covariance, not a curve: the result's message says it all
            continue
        signal = f"{c.signal}.nis" if isinstance(c, Nis) else c.signal
        d = acc.setdefault(canonical_ref(signal), {"refs": [], "targets": [], "limits": [], "windows": []})
        if isinstance(c, _Referenced):
            (d["refs"].append(canonical_ref(c.ref)) if c.ref else d["targets"].append(float(c.target)))
        if isinstance(c, Latency):
            d["refs"].append(canonical_ref(c.source))
        if isinstance(c, Bounds):
            d["limits"] += [v for v in (c.min, c.max) if v is not None]
        if c.window is not None:
            d["windows"].append(c.window_ns())
    return [
        PlotSpec(sig, **{k: tuple(dict.fromkeys(v)) for k, v in d.items()})  # dedupe, keep order
        for sig, d in acc.items()
    ]


def file_name(ref: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", canonical_ref(ref)).strip("_") + ".png"


def plot_signal(spec: PlotSpec, store: SignalStore, path: Path) -> Path:
    """Draw ``spec`` into ``path`` (PNG). Raises KeyError if the signal is not recorded."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    t, v = store.series(canonical_ref(spec.signal))
    fig = Figure(figsize=(8, 3.6), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    # Samples are held values, so draw them as steps rather than lines that invent in-between values.
    ax.step(np.asarray(t) / 1e9, v, where="post", lw=1.2, label=canonical_ref(spec.signal))
    for ref in spec.refs:
        try:
            tr, vr = store.series(ref)
        except KeyError:
            continue  # the check result already says the reference is missing
        ax.step(np.asarray(tr) / 1e9, vr, where="post", lw=1.0, ls="--", label=ref)
    for y in spec.targets:
        ax.axhline(y, color="tab:green", lw=0.9, ls=":", label=f"target {y:g}")
    for y in spec.limits:
        ax.axhline(y, color="tab:red", lw=0.9, ls="--")
    for start, end in spec.windows:
        ax.axvspan(start / 1e9, (store.end_ns if end is None else end) / 1e9, color="tab:gray", alpha=0.12, lw=0)
    for x in spec.markers:
        ax.axvline(x, color="tab:red", lw=0.8)
    ax.set_title(spec.title or canonical_ref(spec.signal))
    ax.set_xlabel("time [s]")
    return save_figure(fig, ax, path)


def save_figure(fig: Figure, ax, path: Path) -> Path:
    """Grid, legend and a PNG written byte-identically run after run (no software stamp): every report plot ends here."""
    from matplotlib.layout_engine import TightLayoutEngine

    ax.grid(True, alpha=0.3)
    # Outside the axes: never hides data, and "best" placement is slow on long recordings.
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    # The tight layout computed once, as fig.tight_layout() does, but without leaving the figure a layout
    # engine: savefig would lay it out a second time (a whole draw, ~a fifth of a plot) for the same pixels.
    TightLayoutEngine().execute(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png", metadata={"Software": None})
    return path


@dataclass(frozen=True)
class Drawing:
    """One figure to draw: its spec, the series it shows (a store of those alone, so that it can be handed to
    another process) and the PNG's path."""

    spec: PlotSpec
    store: ArrayStore
    path: Path


def drawing(spec: PlotSpec, store: SignalStore, path: Path) -> Drawing:
    """``spec``'s figure of ``store`` into ``path``. Raises KeyError (the store's message) if its signal is not
    recorded; a reference that is not is left out, as :func:`plot_signal` leaves it."""
    signals = {spec.signal: store.series(canonical_ref(spec.signal))}
    for ref in spec.refs:
        try:
            signals[ref] = store.series(ref)
        except KeyError:
            continue
    return Drawing(spec, ArrayStore(signals, store.end_ns), path)


def draw(drawings: list[Drawing]) -> list[str | None]:
    """Each figure drawn, in this process: None where it was, else why not (the exception, one line). A full
    disk or an unwritable folder (OSError) is the run's fault, raised; any other failure is the figure's."""
    why: list[str | None] = []
    for d in drawings:
        try:
            plot_signal(d.spec, d.store, d.path)
            why.append(None)
        except OSError:
            raise
        except Exception as exc:
            why.append(f"{type(exc).__name__}: {exc}".splitlines()[0])
    return why
