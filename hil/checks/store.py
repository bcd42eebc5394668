"""What checks read: the signal store protocol, a column store filled during a run, and a small in-memory one."""

from __future__ import annotations

import difflib
import math
import tempfile
from array import array
from collections.abc import Iterable, Mapping
from functools import partial
from operator import attrgetter
from typing import Protocol, runtime_checkable

import msgspec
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


#: Samples a column holds in memory before it spills to its file (16 bytes each).
SPILL_BLOCK = 1 << 16

#: Samples a column gathers in a flat list ``[t_ns, value, t_ns, value, ...]`` before it packs them into two
#: arrays, each made from a slice in one C loop (cheaper a sample than two arrays' appends).
TAIL = 1024


class _Column:
    """One signal's (t_ns, value): the last samples in the flat list ``tail`` (emptied in place: an adder holds
    it), packed into blocks of two arrays; with a spill folder, the blocks go to two unlinked files past
    SPILL_BLOCK samples.

    Ctrl-C raises KeyboardInterrupt between any two bytecodes of the pure-Python path, and the run still
    judges and plots what was kept. So no step leaves times and values out of step: a sample is one extend,
    a block one append, a spill's commit one store (``_kept``). An interrupt while a tail is packed loses that
    tail (at most TAIL samples), never pairs a time with another sample's value nor repeats one."""

    __slots__ = ("topic", "path", "tail", "tail_max", "error", "_kept", "_files")

    def __init__(self, topic: str, path: list[str], spill_dir: str | None):
        self.topic, self.path = topic, path
        self.tail: list = []
        self.tail_max = 2 * min(TAIL, SPILL_BLOCK)  # (of the list: two items a sample; memory stays about one block)
        self.error: str | None = None
        self._kept: tuple[int, list] = (0, [])  # (samples spilled, blocks in memory [(t, v)])
        self._files = None
        if spill_dir is not None:
            self._files = (tempfile.TemporaryFile(dir=spill_dir, prefix=".signal-"),
                           tempfile.TemporaryFile(dir=spill_dir, prefix=".signal-"))

    def append(self, t_ns: int, value: float) -> None:
        tail = self.tail
        tail.extend((t_ns, value))
        if len(tail) >= self.tail_max:
            self.settle()

    def settle(self) -> None:
        """Pack the tail into a block (and spill past SPILL_BLOCK samples in memory)."""
        tail = self.tail
        if tail:
            block = (array("q", tail[0::2]), array("d", tail[1::2]))
            del tail[:]  # (before the block is kept: an interrupt here loses the tail rather than repeat it)
            blocks = self._kept[1]
            blocks.append(block)
            if self._files is not None and len(blocks) * self.tail_max >= 2 * SPILL_BLOCK:
                self._spill()

    def _spill(self) -> None:
        spilled, blocks = self._kept
        if not blocks:
            return
        for f, i in zip(self._files, (0, 1)):
            f.seek(spilled * 8)  # (at the committed length: a spill cut short is written again, not twice)
            f.truncate()
            for block in blocks:
                f.write(block[i].tobytes())
        self._kept = (spilled + sum(len(b[0]) for b in blocks), [])

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        self.settle()
        if self._files is None or not self._kept[0]:
            blocks = self._kept[1]
            return (np.concatenate([np.frombuffer(t, dtype=np.int64) for t, _ in blocks] or [np.empty(0, np.int64)]),
                    np.concatenate([np.frombuffer(v, dtype=np.float64) for _, v in blocks] or [np.empty(0)]))
        self._spill()
        ft, fv = self._files
        ft.flush()
        fv.flush()
        n = self._kept[0]
        return (np.memmap(ft, dtype=np.int64, mode="r", shape=(n,)),
                np.memmap(fv, dtype=np.float64, mode="r", shape=(n,)))


class ColumnStore:
    """A SignalStore filled while a run goes: only the signals its checks and plots read, 16 bytes a sample.

    The recorder offers it each topic once (``wants``) and hands it every sample of a topic it wants
    (``add``: the JSON payload, decoded once for all of that topic's fields). With ``spill_dir`` (the run
    folder) each column keeps at most ``SPILL_BLOCK`` samples in memory and writes the rest to an unlinked
    file there, which ``series`` maps back: memory does not grow with the length of the run, and the
    checks never read the recording back.
    """

    LOG_LINES = 200

    def __init__(self, refs: Iterable[str], end_ns: int = 0, *, spill_dir: str | None = None):
        self.end_ns = end_ns
        self._refs = sorted({canonical_ref(r) for r in refs})
        self._spill_dir = spill_dir
        self._topics: list[str] = []  # every topic offered, for near matches
        self._columns: dict[str, _Column] = {}  # ref -> column
        self._by_topic: dict[str, list[_Column]] = {}
        self._wanted: dict[str, bool] = {}
        self._cache: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._log_topics: set[str] = set()
        #: Node log lines ``(t_ns, node, level, text)``, the first ``LOG_LINES`` not at level debug, of ``log_count``.
        self.logs: list[tuple[int, str, str, str]] = []
        self.log_count = 0

    def wants(self, topic: str) -> bool:
        """Whether samples of ``topic`` hold a wanted signal (the longest topic a reference names wins:
        port names may hold dots, "bridge/EncoderFeedback.Count"), or are a node's log lines (kept for the
        report, the first ``LOG_LINES``)."""
        if topic in self._wanted:
            return self._wanted[topic]
        self._topics.append(topic)
        if topic.count("/") == 1 and topic.endswith("/log"):
            self._log_topics.add(topic)
        for ref in self._refs:
            if ref != topic and not ref.startswith(topic + "."):
                continue
            old = self._columns.get(ref)
            if old is not None:
                if len(old.topic) >= len(topic):
                    continue
                self._by_topic[old.topic].remove(old)
            path = ref[len(topic) + 1:].split(".") if ref != topic else ["value"]
            col = self._columns[ref] = _Column(topic, path, self._spill_dir)
            self._by_topic.setdefault(topic, []).append(col)
        wanted = self._wanted[topic] = bool(self._by_topic.get(topic)) or topic in self._log_topics
        return wanted

    def adder(self, topic: str):
        """``add`` bound to a wanted ``topic``: ``adder(topic)(t_ns, payload)``. A topic whose columns are
        plain fields of its JSON object (a Scalar's ``value``, not a node's log) gets a decoder of just those
        fields as numbers (``float | None``: an int becomes its float as ``float()`` makes it, null NaN);
        a sample it cannot decode so (a string, a missing field) goes the general way, which decides."""
        general = partial(self.add, topic)
        cols = list(self._by_topic.get(topic, ()))
        names = [col.path[0] for col in cols]
        if topic in self._log_topics or not cols or any(len(col.path) != 1 for col in cols) or len(set(names)) != len(cols):
            return general
        fields = [(f"f{i}", float | None) for i in range(len(cols))]  # (named by position: a JSON name may be no identifier)
        rename = {f"f{i}": name for i, name in enumerate(names)}
        decode = msgspec.json.Decoder(msgspec.defstruct("Fields", fields, rename=rename)).decode
        invalid, nan, n = msgspec.ValidationError, math.nan, len(cols)
        # (A longer topic offered later that takes a column makes a new one: what this adds to the old is unread.)
        if n == 1:
            col = cols[0]
            tail, tail_max = col.tail, col.tail_max

            def add_one(t_ns: int, payload: bytes) -> None:
                if col.error is None:
                    try:
                        v = decode(payload).f0
                    except invalid:
                        return general(t_ns, payload)
                    tail.extend((t_ns, v if v is not None else nan))  # (``col.append``, inlined)
                    if len(tail) >= tail_max:
                        col.settle()
            return add_one
        getters = [attrgetter(f"f{i}") for i in range(n)]

        def add_fields(t_ns: int, payload: bytes) -> None:
            try:
                doc = decode(payload)
            except invalid:
                return general(t_ns, payload)
            for col, get in zip(cols, getters):
                if col.error is None:
                    v = get(doc)
                    col.append(t_ns, v if v is not None else nan)
        return add_fields

    def value_adder(self, topic: str, field: str = "value"):
        """For samples whose JSON is ``{field: value}`` and which are at hand with their ``value`` (a Scalar,
        where it is published): ``add(t_ns, value, payload)``, that value as decoding the payload would give it
        without decoding it (a float; not finite, JSON null: NaN); any other value goes the payload's way
        (``adder``). None unless ``topic``'s one column is ``field``."""
        cols = self._by_topic.get(topic, ())
        if topic in self._log_topics or len(cols) != 1 or cols[0].path != [field]:
            return None
        col, by_payload, nan = cols[0], self.adder(topic), math.nan
        tail, tail_max = col.tail, col.tail_max

        def add_value(t_ns: int, value, payload: bytes) -> None:
            if type(value) is not float:
                return by_payload(t_ns, payload)
            if col.error is None:
                tail.extend((t_ns, value if value - value == 0.0 else nan))
                if len(tail) >= tail_max:
                    col.settle()
        return add_value

    def add(self, topic: str, t_ns: int, payload: bytes) -> None:
        doc = msgspec.json.decode(payload)
        if topic in self._log_topics:
            self.log_count += 1
            # debug lines (a CAN port's per-ID details) stay in the recording: the report shows the rest
            if len(self.logs) < self.LOG_LINES and isinstance(doc, dict) and doc.get("level") != "debug":
                self.logs.append((t_ns, topic[:-4], str(doc.get("level", "")), str(doc.get("text", ""))))
        for col in self._by_topic.get(topic, ()):
            if col.error is not None:
                continue
            try:
                v = doc
                for part in col.path:
                    v = v[int(part)] if isinstance(v, list) else v[part]
                col.append(t_ns, float(v) if v is not None else math.nan)  # NaN travels as JSON null
            except (KeyError, IndexError, TypeError, ValueError):
                col.error = f"the samples of {topic} have no numeric field {'.'.join(col.path)!r}"

    def feed(self, messages: Iterable[tuple[str, int, bytes]]) -> "ColumnStore":
        """Fill from ``(topic, t_ns, payload)`` in time order per topic (a recording read back)."""
        for topic, t_ns, payload in messages:
            if self.wants(topic):
                self.add(topic, t_ns, payload)
        return self

    def series(self, ref: str) -> tuple[np.ndarray, np.ndarray]:
        key = canonical_ref(ref)
        cached = self._cache.get(key)
        if cached is not None:
            return cached
        col = self._columns.get(key)
        if col is None:
            if key in self._refs:
                raise missing_signal(key, [canonical_ref(t) for t in self._topics])
            raise KeyError(f"signal '{key}' was not kept: only what the checks and plots name is "
                           f"({', '.join(self._refs)})")
        if col.error is not None:
            raise KeyError(f"signal '{key}': {col.error}")
        out = self._cache[key] = col.arrays()
        return out
