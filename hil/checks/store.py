"""What checks read: a signal store (the recording read back), and a small in-memory one."""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy as np

from .spec import canonical_ref


@runtime_checkable
class SignalStore(Protocol):
    """Signals of a finished run.

    ``series(ref)`` is called with a canonical reference ``"node/port.field"`` (the checks add
    ``.value`` when a scenario leaves the field out) and returns ``(t_ns, values)``: int64 nanoseconds,
    increasing, and float64 values. A missing reference raises ``KeyError`` whose first argument is a
    message naming the reference and listing near matches.
    """

    end_ns: int

    def series(self, ref: str) -> tuple[np.ndarray, np.ndarray]: ...


def missing_signal(ref: str, known: list[str]) -> KeyError:
    """The KeyError a store raises for an unknown reference, with near matches to help a typo."""
    near = difflib.get_close_matches(ref, known, n=3, cutoff=0.6)
    hint = f"; near matches: {', '.join(near)}" if near else f"; {len(known)} signals recorded"
    return KeyError(f"signal '{ref}' is not in the recording{hint}")


class ArrayStore:
    """A SignalStore over arrays in memory: ``{"node/port.field": (t_ns, values)}``."""

    def __init__(self, signals: Mapping[str, tuple[np.ndarray, np.ndarray]], end_ns: int | None = None):
        self._signals = {
            canonical_ref(k): (np.asarray(t, dtype=np.int64), np.asarray(v, dtype=np.float64))
            for k, (t, v) in signals.items()
        }
        last = [int(t[-1]) for t, _ in self._signals.values() if len(t)]
        self.end_ns = int(end_ns) if end_ns is not None else max(last, default=0)

    def series(self, ref: str) -> tuple[np.ndarray, np.ndarray]:
        key = canonical_ref(ref)
        if key not in self._signals:
            raise missing_signal(key, sorted(self._signals))
        return self._signals[key]
