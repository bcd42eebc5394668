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

The writer is the Foxglove SDK's (Rust): about 1.3 µs a message against 6 µs for the pure-Python ``mcap``
writer, which matters at a dozen samples per millisecond. Reading back uses ``mcap``.
"""

from __future__ import annotations

import os
from bisect import bisect_left
from functools import cache
from importlib.metadata import version

import foxglove
from foxglove.mcap import MCAPCompression, MCAPWriteOptions

from hil.bus import codec
from hil.bus.header import Header
from hil.bus.schemas import resolve_schema

PROFILE = "hil"


#: A chunk ends at every multiple of this much simulated time (deterministic: it follows simulated time).
CHUNK_NS = 100_000_000


@cache
def _hil_version() -> str:
    return version("hil")  # (reads the package metadata: a millisecond or two a call, so once a process)


class RecordingError(OSError):
    """The recording could not be written (disk full, file too large, an I/O error)."""


class Recorder:
    def __init__(self, path: str, *, chunk_size: int = 8 << 20, tap=None):
        """``tap``: what else gets the samples as they are written, so that checks need not read the file
        back -- an object with ``wants(topic) -> bool`` (asked once a topic) and ``add(topic, t_ns, payload)``
        (:class:`hil.checks.store.ColumnStore`, which keeps only what the checks read, bounded)."""
        self.path = path
        self._tap = tap
        self._ctx = foxglove.Context()
        self.failed = False  # a write failed: the file ends at the last chunk written
        # chunk_size only caps a chunk: chunks end on simulated time (``flush``), where errors surface.
        self._writer = self._io(lambda: foxglove.open_mcap(
            path, allow_overwrite=True, context=self._ctx,
            writer_options=MCAPWriteOptions(chunk_size=chunk_size, profile=PROFILE, compression=MCAPCompression.Lz4)))
        #: Samples before this time make the chunk being filled; None: the next one ends after its first sample.
        self._chunk_end: int | None = 1  # the first chunk ends after the first instant: a short run keeps something
        self._schemas: dict[str, foxglove.Schema] = {}
        self._channels: dict[str, foxglove.Channel] = {}
        self._writes: dict[str, object] = {}  # topic -> write(payload, t_ns): its channel's log, and the tap's add
        self._units: dict[str, str] = {}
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
    def context(self) -> foxglove.Context:
        """The Foxglove context the channels log into (a live view's server is a second sink on it)."""
        return self._ctx

    def advertise(self, topics: dict[str, str]) -> None:
        """Create the channels of ``topics`` (topic -> schema name) now, so that a live view advertises them
        as the run starts; the file is the same (the MCAP sink writes a channel with its first message)."""
        for topic, schema in topics.items():
            if topic not in self._writes:
                self._channel(topic, schema)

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
        pending.sort()
        cut = bisect_left(pending, (end_ns,))  # the first sample at or after end_ns
        batch = pending[:cut]
        del pending[:cut]  # (in place: ``keep`` is its append)
        return batch

    def _write(self, batch: list) -> None:
        """Samples in canonical order, each to its channel's log (and the tap, for the topics it wants)."""
        writes = self._writes
        for t_ns, topic, seq, schema, payload in batch:
            # The channel numbers its messages 1, 2, ...: the port's own sequence, as every sample is kept.
            (writes.get(topic) or self._channel(topic, schema))(payload, t_ns)
        self.count += len(batch)

    def _io(self, fn):
        try:
            return fn()
        except OSError as exc:
            self.failed = True
            raise RecordingError(f"cannot write the recording {self.path}: {exc}") from None
        except RuntimeError as exc:  # the writer's own error says "I/O error" only: ask the OS what it is
            self.failed = True
            raise RecordingError(f"cannot write the recording {self.path}: {self._os_error() or exc}") from None

    def _os_error(self) -> str | None:
        """The OS error a write at the end of the file gets now (ENOSPC, EFBIG, ...), or None."""
        try:
            fd = os.open(self.path, os.O_WRONLY)
        except OSError as exc:
            return exc.strerror
        try:
            size = os.fstat(fd).st_size
            os.pwrite(fd, b"\0", size)
            os.ftruncate(fd, size)
        except OSError as exc:
            return f"[Errno {exc.errno}] {exc.strerror}"
        finally:
            os.close(fd)
        return None

    def _channel(self, topic: str, schema: str):
        sch = self._schemas.get(schema)
        if sch is None:
            data = codec.json_schema(resolve_schema(schema))
            sch = self._schemas[schema] = foxglove.Schema(name=schema, encoding="jsonschema", data=data)
        node, _, port = topic.partition("/")
        meta = {"node": node, "port": port, "unit": self._units.get(topic, ""), "hil": _hil_version()}
        ch = self._channels[topic] = foxglove.Channel(topic, schema=sch, message_encoding="json", metadata=meta,
                                                      context=self._ctx)
        log = ch.base.log  # (the channel's native log: skips the Python wrapper)
        tap = self._tap.add if self._tap is not None and self._tap.wants(topic) else None
        if tap is None:
            write = log
        else:
            def write(payload: bytes, t_ns: int) -> None:
                log(payload, t_ns)
                tap(topic, t_ns, payload)
        self._writes[topic] = write
        return write

    def metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record (MCAP ``Metadata``): string pairs under ``name``, e.g. a real-time run's settings."""
        self._io(lambda: self._writer.write_metadata(name, values))

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            if not self.failed:
                self.flush()
        finally:
            if self.failed:  # already reported; the writer would only repeat it
                try:
                    self._writer.close()
                except RuntimeError:
                    pass
            else:
                self._io(self._writer.close)
