"""Check specifications: what a scenario's ``checks:`` list may say, validated by msgspec.

Load with ``msgspec.convert(data, list[Check])``; a wrong type or unknown field fails with a path such as
``$.checks[2].max``, and a value that parses but makes no sense (a bad duration, ``min`` without
``max``...) fails with the field named in the message and the entry's path.

Conventions, shared by every kind:

* ``signal`` is ``"node/port"`` or ``"node/port.field"``; the field defaults to ``value``.
* Times (``window``, ``by``, time limits) are durations: a number of seconds or ``"300ms"``. They are
  absolute run times (t = 0 at the start of the run), not relative to the window.
* ``window: [start, end]`` bounds the samples a check looks at (inclusive); without it, the whole run.
* Fractions (``tolerance`` of a settling band, ``overshoot.max``) are ``"5%"`` or ``0.05``: a bare number
  is always a fraction, never a percent.
* Amounts that may be absolute or relative (``steady_state_error.max``, ``within.tolerance``,
  ``latency.threshold``) are a bare number in the signal's unit, or ``"5%"`` relative to the step size
  (or, for ``within``, to the target).
* ``max`` may be left out on a metric: the metric is then measured and reported, and always passes.
* ``acceptance`` states what the check must show over many seeds (``hil run --seeds N``): see
  hil.checks.acceptance; a ``metric`` rule's ``max`` is written as the check's own ``max``.
* Step responses on a noisy signal (``settling_time``, ``overshoot``, ``steady_state_error``) are measured
  on the signal's centred moving median over ``filter`` (default 20 ms; ``filter: none`` for the raw
  samples): one noise sample, or any run of fewer than half the window's samples, cannot move them.
"""

from __future__ import annotations

import math

import msgspec

from hil.time.duration import Duration, to_ns

from .acceptance import Acceptance
from .values import AbsOrRel, Fraction, split_abs_rel, to_fraction


def canonical_ref(ref: str) -> str:
    """``"node/port"`` -> ``"node/port.value"``; ``"node/port.field"`` unchanged."""
    _port, _, field = ref.rpartition("/")[2].partition(".")
    return ref if field else ref + ".value"


def signal_refs(checks) -> list[str]:
    """Every signal a list of checks reads (each check says which: ``Check.signals``)."""
    return [r for c in checks for r in c.signals()]


def _check_ref(ref: str, what: str) -> None:
    head, sep, tail = ref.rpartition("/")
    if not sep or not head or not tail or tail.startswith(".") or tail.endswith("."):
        raise ValueError(f"{what}: expected a signal such as 'node/port' or 'node/port.field', got {ref!r}")


def _check_duration(value: Duration, what: str) -> int:
    try:
        ns = to_ns(value)
    except ValueError as exc:
        raise ValueError(f"{what}: {exc}") from None
    if ns < 0:
        raise ValueError(f"{what}: must not be negative, got {value!r}")
    return ns


class _CheckBase(msgspec.Struct, tag_field="kind", forbid_unknown_fields=True, kw_only=True):
    name: str | None = None
    signal: str
    window: tuple[Duration, Duration] | None = None
    #: What the check must show over many seeds (hil.checks.acceptance); a single run only mentions it.
    acceptance: Acceptance | None = None

    def __post_init__(self) -> None:
        _check_ref(self.signal, "signal")
        self.window_ns()
        if self.acceptance is not None and self.acceptance.max is not None:
            try:
                self.bound(self.acceptance.max)
            except ValueError as exc:
                raise ValueError(f"acceptance.max: {exc}") from None
        for name in self.__struct_fields__:  # a NaN limit would pass every comparison: refuse it here
            value = getattr(self, name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"{name}: must be a finite number, got {value!r}")

    @property
    def kind(self) -> str:
        return type(self).__struct_config__.tag  # type: ignore[return-value]

    def label(self) -> str:
        """The name shown in reports: the user's ``name`` or ``kind(signal)``."""
        return self.name or f"{self.kind}({self.signal})"

    def bound(self, value: float | str) -> float:
        """An upper limit written as this check's ``max`` (an acceptance rule's), in its result's unit."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"expected a number, got {value!r}")
        return float(value)

    def signals(self) -> list[str]:
        """Every signal the check reads (what a run must record for it)."""
        return [r for r in (getattr(self, f, None) for f in ("signal", "ref", "source")) if isinstance(r, str)]

    def window_ns(self) -> tuple[int, int | None]:
        """(start, end) in ns; end None means 'the end of the run'."""
        if self.window is None:
            return 0, None
        start = _check_duration(self.window[0], "window start")
        end = _check_duration(self.window[1], "window end")
        if end <= start:
            raise ValueError(f"window: end {self.window[1]!r} must come after start {self.window[0]!r}")
        return start, end


class _Referenced(_CheckBase, kw_only=True):
    """A check against a reference: another signal (``ref``) or a constant (``target``), exactly one."""

    ref: str | None = None
    target: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if (self.ref is None) == (self.target is None):
            raise ValueError(f"{self.kind}: give exactly one of 'ref' (a signal) or 'target' (a number)")
        if self.ref is not None:
            _check_ref(self.ref, "ref")


def _seconds(value: Duration) -> float:
    ns = to_ns(value)
    if ns < 0:
        raise ValueError(f"must not be negative, got {value!r}")
    return ns / 1e9


class _Timed:
    """Checks whose value is a time: a bound is a duration."""

    def bound(self, value: float | str) -> float:
        return _seconds(value)


#: The default filter of step-response checks: a centred moving median over this window.
DEFAULT_FILTER = "20ms"


class _Filtered(_Referenced, kw_only=True):
    """A step-response check measured on the signal's centred moving median over ``filter`` (``none``: raw)."""

    filter: Duration = DEFAULT_FILTER

    def __post_init__(self) -> None:
        super().__post_init__()
        self.filter_ns()

    def filter_ns(self) -> int:
        """The median's window in ns (0: the raw samples)."""
        if isinstance(self.filter, str) and self.filter.strip().lower() == "none":
            return 0
        try:
            return _check_duration(self.filter, "filter")
        except ValueError as exc:
            raise ValueError(f"{exc} (or 'none' for the raw samples)") from None


class RiseTime(_Timed, _Referenced, tag="rise_time", kw_only=True):
    """Time from ``rise_limits[0]`` to ``rise_limits[1]`` of the step (default 10 % -> 90 %)."""

    max: Duration | None = None
    rise_limits: tuple[Fraction, Fraction] = (0.1, 0.9)

    def __post_init__(self) -> None:
        super().__post_init__()
        lo, hi = self.limits()
        if not 0.0 <= lo < hi <= 1.0:
            raise ValueError(f"rise_limits: expected 0 <= low < high <= 1, got {list(self.rise_limits)}")
        if self.max is not None:
            _check_duration(self.max, "max")

    def limits(self) -> tuple[float, float]:
        return to_fraction(self.rise_limits[0], "rise_limits"), to_fraction(self.rise_limits[1], "rise_limits")


class SettlingTime(_Timed, _Filtered, tag="settling_time", kw_only=True):
    """Time from the window start until the signal (its ``filter`` median) stays within ``tolerance`` of
    the step (default 2 %)."""

    max: Duration | None = None
    tolerance: Fraction = 0.02

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 < to_fraction(self.tolerance, "tolerance") < 1.0:
            raise ValueError(f"tolerance: expected a fraction between 0 and 1 such as '2%', got {self.tolerance!r}")
        if self.max is not None:
            _check_duration(self.max, "max")


class Overshoot(_Filtered, tag="overshoot", kw_only=True):
    """Peak (of the ``filter`` median) beyond the target, as a percentage of the step size."""

    max: Fraction | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.max is not None and to_fraction(self.max, "max") < 0:
            raise ValueError(f"max: must not be negative, got {self.max!r}")

    def bound(self, value: float | str) -> float:
        return 100 * to_fraction(value, "max")


class SteadyStateError(_Filtered, tag="steady_state_error", kw_only=True):
    """``|final - target|`` at the window end, absolute (``max: 0.1``) or relative to the step (``"2%"``).

    The final value is the ``filter`` median's at the window end; ``average`` (a duration) averages it
    over the last part of the window instead.
    """

    max: AbsOrRel | None = None
    average: Duration = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.max is not None and split_abs_rel(self.max, "max")[0] < 0:
            raise ValueError(f"max: must not be negative, got {self.max!r}")
        _check_duration(self.average, "average")

    def bound(self, value: float | str) -> float:
        amount, relative = split_abs_rel(value, "max")
        mine = self.max is not None and split_abs_rel(self.max, "max")[1]
        if relative != mine:
            raise ValueError(f"the check's value is {'relative to the step' if mine else 'absolute'} (as its max), "
                             f"so the bound must be too, got {value!r}")
        return 100 * amount if relative else amount


class Rmse(_Referenced, tag="rmse", kw_only=True):
    """Root-mean-square error of the signal against the reference (zero-order hold), in signal units.

    Against ground truth in another frame or behind a pipeline: the reference is ``ref_scale`` times its
    value at t - ``delay`` (``ref_scale: -1`` turns an ENU z into a NED one)."""

    max: float | None = None
    ref_scale: float = 1.0
    delay: Duration = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_duration(self.delay, "delay")


class Bounds(_CheckBase, tag="bounds", kw_only=True):
    """Every sample within ``[min, max]`` (either may be left out, not both)."""

    min: float | None = None
    max: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.min is None and self.max is None:
            raise ValueError("bounds: give 'min', 'max' or both")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ValueError(f"bounds: min {self.min} is above max {self.max}")

    def bound(self, value: float | str) -> float:
        if self.max is None:
            raise ValueError("this check's value is the signal's minimum (it has no max): bound its pass rate instead")
        return super().bound(value)


class Within(_Timed, _Referenced, tag="within", kw_only=True):
    """Within ``tolerance`` of the reference by time ``by``; with ``hold`` (default), stays there until the
    window end (or the end of the run)."""

    tolerance: AbsOrRel
    by: Duration
    hold: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if split_abs_rel(self.tolerance, "tolerance")[0] <= 0:
            raise ValueError(f"tolerance: must be positive, got {self.tolerance!r}")
        _check_duration(self.by, "by")


class Latency(_Timed, _CheckBase, tag="latency", kw_only=True):
    """Time from the first change of ``from`` in the window to the first sample of ``signal`` that has
    moved more than ``threshold`` from its value at that change. ``threshold`` is absolute, or ``"10%"``
    of the size of the change of ``from``."""

    source: str = msgspec.field(name="from")
    threshold: AbsOrRel
    max: Duration | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_ref(self.source, "from")
        if split_abs_rel(self.threshold, "threshold")[0] <= 0:
            raise ValueError(f"threshold: must be positive, got {self.threshold!r}")
        if self.max is not None:
            _check_duration(self.max, "max")

    def label(self) -> str:
        return self.name or f"latency({self.source} -> {self.signal})"


class Truth(msgspec.Struct, forbid_unknown_fields=True, kw_only=True):
    """A ground-truth signal for one state, mapped into the estimate's frame: ``scale * signal + offset``
    (``scale: -1`` turns an ENU z into a NED one); ``wrap`` is the period an angle's error wraps at (2π)."""

    signal: str
    scale: float = 1.0
    offset: float = 0.0
    wrap: float | None = None

    def __post_init__(self) -> None:
        _check_ref(self.signal, "truth signal")
        if self.wrap is not None and self.wrap <= 0:
            raise ValueError(f"wrap: must be positive, got {self.wrap!r}")


def _check_confidence(value: Fraction) -> float:
    c = to_fraction(value, "confidence")
    if not 0.0 < c < 1.0:
        raise ValueError(f"confidence: expected a fraction between 0 and 1 such as '95%', got {value!r}")
    return c


class Nees(_CheckBase, tag="nees", kw_only=True):
    """Mean normalised estimation error squared of an estimate against ground truth, inside its chi-square
    acceptance interval: ``signal`` is a ``hil.Estimate`` port (a filter's ``estimate``), ``truth`` maps state
    names to truth signals (a subset of the states: their block of P is used). With N estimates of n states
    and a consistent filter, N·mean is chi-square with N·n degrees of freedom; the check passes when the mean
    lies in the two-sided interval at ``confidence``.

    Estimation errors are correlated from one step to the next: the interval is that of the effective number
    of independent estimates (N over the NEES sequence's integrated autocorrelation time); ``spacing`` also
    thins the estimates to at least that far apart. ``delay`` compares the estimate at t with the truth at
    t - delay (a measurement pipeline's latency)."""

    truth: dict[str, str | Truth]
    confidence: Fraction = 0.95
    delay: Duration = 0
    spacing: Duration = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.truth:
            raise ValueError("truth: name at least one state and its ground-truth signal")
        for ref in self.truth.values():
            if isinstance(ref, str):
                _check_ref(ref, "truth")
        _check_confidence(self.confidence)
        _check_duration(self.delay, "delay")
        _check_duration(self.spacing, "spacing")

    def truths(self) -> dict[str, Truth]:
        return {k: Truth(signal=v) if isinstance(v, str) else v for k, v in self.truth.items()}

    def signals(self) -> list[str]:
        """The estimate's fields it reads (``x.a`` and the upper triangle of ``P``) and the truths."""
        names = list(self.truth)
        fields = [f"{self.signal}.x.{a}" for a in names]
        fields += [f"{self.signal}.P.{a}.{b}" for i, a in enumerate(names) for b in names[i:]]
        return fields + [t.signal for t in self.truths().values()]


class Nis(_CheckBase, tag="nis", kw_only=True):
    """Mean normalised innovation squared of a filter's updates inside its chi-square acceptance interval:
    ``signal`` is a ``hil.Innovation`` port (``innovation_<group>``); the sum of the NIS of N updates of
    dimensions d_k is chi-square with Σd_k degrees of freedom (innovations of a consistent filter are
    white, so no spacing is needed)."""

    confidence: Fraction = 0.95

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_confidence(self.confidence)

    def signals(self) -> list[str]:
        return [f"{self.signal}.nis", f"{self.signal}.dim"]


Check = RiseTime | SettlingTime | Overshoot | SteadyStateError | Rmse | Bounds | Within | Latency | Nees | Nis

#: The kinds a scenario may name, for docs and error messages.
KINDS = tuple(c.__struct_config__.tag for c in Check.__args__)  # type: ignore[attr-defined]
