"""The schedule's precomputed cycle hands out exactly the ticks of the merged heap, in the same order."""

import random

import pytest

from hil.time import schedule
from hil.time.schedule import Schedule


def _ticks(entries, end_ns):
    return [(t, list(due)) for t, due in Schedule(entries, end_ns)]


def _heap_ticks(entries, end_ns, monkeypatch):
    with monkeypatch.context() as m:
        m.setattr(schedule, "CYCLE_TICKS", -1)  # no cycle kept: the heap serves the whole run
        return _ticks(entries, end_ns)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_cycle_gives_the_heaps_ticks(seed, monkeypatch):
    rng, cycles = random.Random(seed), 0
    for _ in range(200):
        unit = rng.choice([1, 1000])  # (ns or us)
        entries = [(f"n{i}", rng.choice([1, 2, 3, 4, 5, 6, 7, 10, 20]) * rng.choice([unit, unit, 1]),
                    rng.choice([0, 0, 0, 1, 2, 3, 5, 17, 1000])) for i in range(rng.randint(1, 6))]
        end_ns = rng.randint(0, 200) * min(p for _, p, _ in entries)
        cycles += Schedule(entries, end_ns).cycle()[2] is not None
        assert _ticks(entries, end_ns) == _heap_ticks(entries, end_ns, monkeypatch), (entries, end_ns)
    assert cycles > 100  # (most of them walk a cycle; the rest, periods like 7 ns and 3 us, the heap)


def test_x3d_rates_and_an_offset():
    ms = 1_000_000
    entries = [("x3d", 5 * ms, 0), ("vehicle", 10 * ms, 0), ("pos", 20 * ms, 0), ("late", 10 * ms, 3 * ms)]
    ticks = _ticks(entries, 40 * ms)
    assert ticks[:4] == [(0, [0, 1, 2]), (3 * ms, [3]), (5 * ms, [0]), (10 * ms, [0, 1])]
    assert ticks[-1] == (40 * ms, [0, 1, 2]) and len(ticks) == 9 + 4
    assert [t for t, _ in ticks] == sorted(t for t, _ in ticks)


def test_a_cycle_too_long_runs_on_the_heap(monkeypatch):
    entries = [("a", 997, 0), ("b", 991, 0)]  # least common multiple 988027 ns: 1988 ticks a cycle
    monkeypatch.setattr(schedule, "CYCLE_TICKS", 100)
    assert Schedule(entries, 10_000).cycle()[2] is None
    assert _ticks(entries, 10_000) == _heap_ticks(entries, 10_000, monkeypatch)
    assert [t for t, _ in _ticks(entries, 2000)] == [0, 991, 997, 1982, 1994]


def test_no_nodes_no_ticks():
    assert _ticks([], 1_000) == []
