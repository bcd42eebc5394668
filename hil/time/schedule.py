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
        """(t_ns, [indices of due nodes]) for every time point up to and including the end."""
        heap = [(offset, i) for i, (_, _, offset) in enumerate(self.entries)]
        heapq.heapify(heap)
        while heap and heap[0][0] <= self.end_ns:
            t = heap[0][0]
            due = []
            while heap and heap[0][0] == t:
                _, i = heapq.heappop(heap)
                due.append(i)
                heapq.heappush(heap, (t + self.entries[i][1], i))
            due.sort()
            yield t, due

    def steps(self, index: int) -> int:
        """How many steps node ``index`` takes in the run."""
        _, period, offset = self.entries[index]
        return (self.end_ns - offset) // period + 1 if self.end_ns >= offset else 0
