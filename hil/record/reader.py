"""Read a recording back: as raw samples per topic, or as numeric signals for checks and plots.

A file cut short (a killed run) is read up to its last complete chunk.
"""

from __future__ import annotations

import struct
from collections import defaultdict
from typing import Any, Iterator

import msgspec
import numpy as np
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader

Sample = tuple[int, int, bytes]  # (log time ns, sequence, payload)


def iter_messages(path: str) -> Iterator[tuple[str, str, int, int, bytes]]:
    """(topic, schema name, log time, sequence, payload) in file order.

    A file without its summary (the writer was killed) is read front to back up to its last complete chunk.
    """
    with open(path, "rb") as f:
        try:
            reader = make_reader(f)
            reader.get_summary()
        except (McapError, EOFError, ValueError, struct.error):
            f.seek(0)
            reader = NonSeekingReader(f)
        try:
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                yield channel.topic, schema.name if schema else "", message.log_time, message.sequence, message.data
        except (McapError, EOFError, ValueError, struct.error):
            return


def read_samples(path: str, keep=None) -> dict[str, list[Sample]]:
    """Every sample by topic (only the topics ``keep(topic)`` accepts, when given)."""
    out: dict[str, list[Sample]] = defaultdict(list)
    for topic, _, t, seq, data in iter_messages(path):
        if keep is None or keep(topic):
            out[topic].append((t, seq, data))
    return dict(out)


def _field(doc: Any, path: list[str]) -> Any:
    for part in path:
        doc = doc[int(part)] if isinstance(doc, list) else doc[part]
    return doc


class RecordingSignals:
    """The ``SignalStore`` checks and plots read: ``series("node/port.field") -> (t_ns, values)``."""

    def __init__(self, samples: dict[str, list[Sample]], end_ns: int):
        self.samples, self.end_ns = samples, end_ns
        self._cache: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    @classmethod
    def from_file(cls, path: str, end_ns: int | None = None, keep=None) -> "RecordingSignals":
        samples = read_samples(path, keep)
        last = max((s[-1][0] for s in samples.values() if s), default=0)
        return cls(samples, end_ns if end_ns is not None else last)

    def _split(self, ref: str) -> tuple[str, list[str]]:
        node, _, rest = ref.partition("/")
        # Port names may hold dots (a CAN signal "EncoderFeedback.Count"): the longest topic that matches wins.
        parts = rest.split(".")
        for cut in range(len(parts), 0, -1):
            topic = f"{node}/{'.'.join(parts[:cut])}"
            if topic in self.samples:
                return topic, parts[cut:] or ["value"]
        import difflib

        near = difflib.get_close_matches(f"{node}/{rest}", list(self.samples), n=3)
        hint = f"; did you mean {', '.join(near)}?" if near else ""
        raise KeyError(f"no recorded signal {ref!r}{hint}")

    def series(self, ref: str) -> tuple[np.ndarray, np.ndarray]:
        if ref not in self._cache:
            topic, field = self._split(ref)
            rows = self.samples[topic]
            t = np.fromiter((r[0] for r in rows), dtype=np.int64, count=len(rows))
            values = []
            for _, _, data in rows:
                try:
                    v = _field(msgspec.json.decode(data), field)
                    values.append(float(v) if v is not None else np.nan)
                except (KeyError, IndexError, TypeError, ValueError):
                    raise KeyError(f"signal {ref!r}: the samples of {topic} have no numeric field {'.'.join(field)!r}") from None
            self._cache[ref] = (t, np.asarray(values, dtype=np.float64))
        return self._cache[ref]

    def topics(self) -> list[str]:
        return sorted(self.samples)
