"""The multi-rate schedule: which nodes are due at which simulated time, in a fixed order."""

from __future__ import annotations

import heapq
from math import lcm
from typing import Iterator

#: The most ticks a schedule's cycle may hold (its due lists made once): beyond it, periods with a larger least
#: common multiple run on the heap.
CYCLE_TICKS = 4096


class Schedule:
    """Time points ``offset + k * period`` of every node up to and including the end (a run of 1 s at 1 ms
    has 1001 steps, the last at t = 1 s, so the state at the end is recorded), merged; nodes due together
    come in declaration order."""

    def __init__(self, entries: list[tuple[str, int, int]], end_ns: int):
        for name, period, offset in entries:
            if period <= 0:
                raise ValueError(f"{name}: period must be positive")
            if offset < 0:
                raise ValueError(f"{name}: offset must not be negative")
        self.entries, self.end_ns = entries, end_ns

    def __iter__(self) -> Iterator[tuple[int, list[int]]]:
        """(t_ns, [indices of due nodes]) for every time point up to and including the end.

        From the last offset on, the ticks repeat every least common multiple of the periods: that cycle's
        times and due lists are worked out once (``cycle``) and walked over and over, the usual rig (a few
        rates, one of them a multiple of the others) then costing a tick no heap and no list. A cycle of
        more than ``CYCLE_TICKS`` ticks is not kept; the heap (``_merged``) serves the whole run."""
        start, span, cycle = self.cycle()
        if not cycle:  # (none kept, or no node at all)
            yield from self._merged(self.end_ns)
            return
        end = self.end_ns
        yield from self._merged(min(end, start - 1))  # before the last offset: not yet periodic
        base = start
        while base <= end:
            for dt, due in cycle:
                t = base + dt
                if t > end:
                    return
                yield t, due
            base += span

    def cycle(self) -> tuple[int, int, list[tuple[int, list[int]]] | None]:
        """``(start, span, ticks)``: from ``start`` (the last offset) the schedule repeats every ``span`` ns;
        ``ticks`` are one span's ``(t - start, due)``, None when there would be more than ``CYCLE_TICKS``."""
        groups = self._groups()
        start = max((offset for period, offset in groups), default=0)
        span = lcm(*(period for period, _ in groups)) if groups else 1
        if sum(span // period for period, _ in groups) > CYCLE_TICKS:
            return start, span, None
        # Every group's first tick at or after ``start``, then its ticks over one span, merged in index order.
        ticks: dict[int, list[int]] = {}
        for (period, offset), members in groups.items():
            first = start + (offset - start) % period
            for t in range(first, start + span, period):
                ticks.setdefault(t - start, []).extend(members)
        return start, span, [(dt, sorted(ticks[dt])) for dt in sorted(ticks)]

    def _groups(self) -> dict[tuple[int, int], list[int]]:
        """Nodes of the same period and offset, by (period, offset), each in declaration order."""
        groups: dict[tuple[int, int], list[int]] = {}
        for i, (_, period, offset) in enumerate(self.entries):
            groups.setdefault((period, offset), []).append(i)
        return groups

    def _merged(self, end: int) -> Iterator[tuple[int, list[int]]]:
        """The ticks up to ``end`` from a heap of the groups (one entry a group, the usual case being one)."""
        groups = self._groups()
        members = list(groups.values())
        heap = [(offset, g, period) for g, (period, offset) in enumerate(groups)]
        heapq.heapify(heap)
        pop, push = heapq.heappop, heapq.heappush
        while heap and heap[0][0] <= end:
            t, g, period = pop(heap)
            push(heap, (t + period, g, period))
            if not heap or heap[0][0] != t:
                yield t, members[g]
                continue
            due = list(members[g])
            while heap[0][0] == t:
                _, g, period = pop(heap)
                push(heap, (t + period, g, period))
                due += members[g]
            due.sort()
            yield t, due

    def steps(self, index: int) -> int:
        """How many steps node ``index`` takes in the run."""
        _, period, offset = self.entries[index]
        return (self.end_ns - offset) // period + 1 if self.end_ns >= offset else 0
