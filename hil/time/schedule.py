"""The multi-rate schedule: which nodes are due at which simulated time, in a fixed order."""

from __future__ import annotations

import heapq
from typing import Iterator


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
        """(t_ns, [indices of due nodes]) for every time point up to and including the end. Nodes of the
        same period and offset move together (one heap entry a group, the usual case being one group)."""
        groups: dict[tuple[int, int], list[int]] = {}
        for i, (_, period, offset) in enumerate(self.entries):
            groups.setdefault((period, offset), []).append(i)
        members = list(groups.values())  # each in declaration order
        heap = [(offset, g, period) for g, (period, offset) in enumerate(groups)]
        heapq.heapify(heap)
        end = self.end_ns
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
