"""MCAP recording: every sample with its schema, log time = publish time = simulated time.

Samples are written in a canonical order (time, topic, sequence) whatever order they arrived in, so the
file is byte-identical across runs and process layouts. A chunk ends, and is written out, at every
``CHUNK_NS`` of simulated time (and after the first instant), so a killed run loses at most the chunk being
filled; the file is finished in a ``finally``, so a run that fails keeps everything recorded before the
failure.

Off the stepping path: ``add`` only keeps a sample; the samples of a chunk are sorted and handed to the
writer together once the chunk is complete (every sample before its end is in), then the chunk is
compressed and written -- once per ``CHUNK_NS`` instead of work at every step. In real time
(``steady``) what is complete is written at every flush instead, so that no step waits for a whole chunk;
the file is the same. Chunks are LZ4: about a
fifth of zstd's CPU time per chunk here, for files 1.5x larger. (A writer thread does not help, measured:
the Foxglove writer's ``log`` holds the GIL; its ``flush``, which ends the chunk, releases it, but a stepping
thread in virtual time gives the GIL up only in C calls such as an FMU's, so the writer thread waits for
it and the switches cost more than the ~40 µs a chunk it could overlap; see PERFORMANCE.md, issue 8.)
A killed run's file lacks its summary: hil's reader reads it anyway, ``hil recover`` rewrites it for strict
readers. A write that fails (disk full) raises ``RecordingError`` with the path and the OS error.

The file is written by hil's own MCAP writer (``hil.record.mcapwriter``: the records the Foxglove SDK's
Rust writer made before it, byte for byte, with hil's own name in the Header; compiled, a fraction of the
SDK's ~0.6 µs a message, which matters at a dozen samples a millisecond). Foxglove stays for the live view:
``context`` makes a Foxglove context whose channels then get every sample as it is written (the live
server is a sink on it). Reading back uses ``mcap``.
"""

from __future__ import annotations

import os
from functools import cache, partial
from importlib.metadata import version

from hil.bus import codec
from hil.bus.header import Header
from hil.bus.schemas import resolve_schema
from hil.record.mcapwriter import CanonicalOrder, McapWriter

PROFILE = "hil"


#: A chunk ends at every multiple of this much simulated time (deterministic: it follows simulated time).
CHUNK_NS = 100_000_000


#: Names the writer in the file's Header instead of hil (``bench/recording_digests.py --library``: set to the
#: Foxglove SDK's string, the files are those the SDK wrote, which proves the writers equivalent).
LIBRARY_ENV = "HIL_RECORDING_LIBRARY"


@cache
def _hil_version() -> str:
    return version("hil")  # (reads the package metadata: a millisecond or two a call, so once a process)


def library() -> str:
    """Who wrote the file, for its Header: hil and its version."""
    return os.environ.get(LIBRARY_ENV) or f"hil/{_hil_version()}"


class RecordingError(OSError):
    """The recording could not be written (disk full, file too large, an I/O error)."""


class Recorder:
    def __init__(self, path: str, *, chunk_size: int = 8 << 20, tap=None):
        """``tap``: what else gets the samples as they are written, so that checks need not read the file
        back -- an object with ``wants(topic) -> bool`` (asked once a topic) and ``add(topic, t_ns, payload)``, or
        ``adder(topic)`` giving that topic's ``add(t_ns, payload)`` (:class:`hil.checks.store.ColumnStore`, which
        keeps only what the checks read, bounded), and ``value_adder`` (see ``value_tap``)."""
        self.path = path
        self._tap = tap
        self.failed = False  # a write failed: the file ends at the last chunk written
        # chunk_size only caps a chunk: chunks end on simulated time (``flush``), where errors surface.
        self._writer = self._io(lambda: McapWriter(path, library=library(), profile=PROFILE, chunk_size=chunk_size))
        #: Samples before this time make the chunk being filled; None: the next one ends after its first sample.
        self._chunk_end: int | None = 1  # the first chunk ends after the first instant: a short run keeps something
        self._schemas: dict[str, int] = {}  # schema name -> its id in the file
        self._channels: dict[str, int] = {}  # topic -> its channel id in the file
        self._tapped: dict[str, object] = {}  # topic -> add(t_ns, payload): the tap's, for the topics it wants
        self._fed: dict[str, object] = {}  # topic -> its samples' add(t_ns, value, payload) where they are made, or None
        self._units: dict[str, str] = {}
        self._ctx = None  # the live view's Foxglove context, once asked for
        self._live: dict[str, object] = {}  # topic -> its Foxglove channel's log (a live view only)
        self._order = CanonicalOrder()
        self._pending: list[tuple[int, str, int, str, bytes]] = []  # (kept in place: ``keep`` is its append)
        #: ``keep((t_ns, topic, seq, schema, payload))``: ``add`` without the call around it (a closure that
        #: records every sample of a port calls it; the list is only ever emptied in place).
        self.keep = self._pending.append
        self.count = 0
        #: Write what is complete at every flush, not whole chunks (real time: no step waits for a chunk).
        self.steady = False
        self._closed = False

    def declare(self, topic: str, unit: str = "") -> None:
        """Give a topic's unit; its channel is written with its first sample (so in canonical order)."""
        self._units[topic] = unit

    @property
    def context(self):
        """A Foxglove context whose channels get every sample as it is written (a live view's server is a sink
        on it); made when first asked for: a run without a live view never imports foxglove."""
        if self._ctx is None:
            import foxglove

            self._ctx = foxglove.Context()
        return self._ctx

    def advertise(self, topics: dict[str, str]) -> None:
        """Create the live view's channels of ``topics`` (topic -> schema name) now, so that it advertises them
        as the run starts; the file is the same (a channel is written with its first message)."""
        for topic, schema in topics.items():
            if topic not in self._live:
                self._live_channel(topic, schema)

    def value_tap(self, topic: str, field: str = "value"):
        """The tap's ``add(t_ns, value, payload)`` for ``topic`` (its samples' JSON ``{field: value}``; the tap's
        ``value_adder``), for the caller to feed every sample it keeps where it is made, in time order, instead
        of the tap decoding each payload again as its chunk is written; None when the tap does not want the
        topic or cannot take values (the samples then reach it as written)."""
        if topic not in self._fed:
            value_adder = getattr(self._tap, "value_adder", None)
            wanted = value_adder is not None and self._tap.wants(topic)
            self._fed[topic] = value_adder(topic, field) if wanted else None
        return self._fed[topic]

    def add(self, topic: str, schema: str, header: Header, payload: bytes) -> None:
        self._pending.append((header.t_ns, topic, header.seq, schema, payload))

    def flush(self, upto_ns: int | None = None) -> None:
        """Every sample published at or before ``upto_ns`` has been added (all of them, when None): write
        each chunk that is now complete, its samples sorted once, and end it."""
        while self._pending:
            if self._chunk_end is None:  # the next chunk ends at the first multiple of CHUNK_NS after its first sample
                oldest = min(p[0] for p in self._pending)
                if upto_ns is not None and oldest > upto_ns:
                    return  # an older sample may still come
                self._chunk_end = (oldest // CHUNK_NS + 1) * CHUNK_NS
            end = self._chunk_end
            if upto_ns is not None and upto_ns < end - 1:  # the chunk being filled may still get samples
                if self.steady:  # write what is complete now: canonical order holds, the chunk stays open
                    self._write_upto(upto_ns)
                return
            self._write(self._take_before(end))
            if upto_ns is None and not self._pending:
                return  # the chunk may still grow (or ``close`` ends it)
            self._chunk_end = None
            if self.count:
                self._io(self._writer.flush)

    def _write_upto(self, upto_ns: int) -> None:
        self._write(self._take_before(upto_ns + 1))

    def _take_before(self, end_ns: int) -> list:
        """The pending samples published before ``end_ns``, taken out in canonical order: (time, topic,
        sequence) is unique, so sorting the tuples never compares payloads; what stays is sorted already."""
        pending = self._pending
        cut = self._order.cut(pending, end_ns)  # (sorts it; the first sample at or after end_ns)
        batch = pending[:cut]
        del pending[:cut]  # (in place: ``keep`` is its append)
        return batch

    def _write(self, batch: list) -> None:
        """Samples in canonical order to the file (their channels made with their first sample), the tap (the
        topics it wants) and a live view."""
        self._io(lambda: self._writer.log_batch(batch, self._channels, self._channel))
        self.count += len(batch)
        if self._tapped:
            tapped = self._tapped.get
            for t_ns, topic, _seq, _schema, payload in batch:
                add = tapped(topic)
                if add is not None:
                    add(t_ns, payload)
        if self._ctx is not None:
            self._log_live(batch)

    def _log_live(self, batch: list) -> None:
        live = self._live
        for t_ns, topic, _seq, schema, payload in batch:
            (live.get(topic) or self._live_channel(topic, schema))(payload, t_ns)

    def _io(self, fn):
        try:
            return fn()
        except OSError as exc:
            self.failed = True
            raise RecordingError(f"cannot write the recording {self.path}: {exc}") from None

    def _metadata_of(self, topic: str) -> dict[str, str]:
        node, _, port = topic.partition("/")
        return {"node": node, "port": port, "unit": self._units.get(topic, ""), "hil": _hil_version()}

    def _channel(self, topic: str, schema: str) -> int:
        """``topic``'s channel in the file (and its schema, the first time), with its first sample."""
        sid = self._schemas.get(schema)
        if sid is None:
            sid = self._schemas[schema] = self._writer.schema(schema, "jsonschema",
                                                              codec.json_schema(resolve_schema(schema)))
        ch = self._channels[topic] = self._writer.channel(topic, sid, "json", self._metadata_of(topic))
        if self._tap is not None and self._fed.get(topic) is None and self._tap.wants(topic):
            adder = getattr(self._tap, "adder", None)  # (a tap may bind its add to the topic: ColumnStore.adder)
            self._tapped[topic] = adder(topic) if adder is not None else partial(self._tap.add, topic)
        return ch

    def _live_channel(self, topic: str, schema: str):
        import foxglove

        sch = foxglove.Schema(name=schema, encoding="jsonschema", data=codec.json_schema(resolve_schema(schema)))
        ch = foxglove.Channel(topic, schema=sch, message_encoding="json", metadata=self._metadata_of(topic),
                              context=self.context)
        log = self._live[topic] = ch.base.log  # (the channel's native log: skips the Python wrapper)
        return log

    def metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record (MCAP ``Metadata``): string pairs under ``name``, e.g. a real-time run's settings."""
        self._io(lambda: self._writer.metadata(name, values))

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            if not self.failed:
                self.flush()
        finally:
            if self.failed:  # already reported; the file stays as far as it was written
                self._writer.abandon()
            else:
                self._io(self._writer.close)
