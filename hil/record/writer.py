"""MCAP recording: every sample with its schema, log time = publish time = simulated time.

Samples are written in a canonical order (time, topic, sequence) whatever order they arrived in, so the
file is byte-identical across runs and process layouts. A chunk ends, and is written out, at every
``CHUNK_NS`` of simulated time (and after the first instant), so a killed run loses at most the chunk being
filled; the file is finished in a ``finally``, so a run that fails keeps everything recorded before the
failure. A killed run's file lacks its summary: hil's reader reads it anyway, ``hil recover`` rewrites it
for strict readers. A write that fails (disk full) raises ``RecordingError`` with the path and the OS error.

The writer is the Foxglove SDK's (Rust): about 1.3 µs a message against 6 µs for the pure-Python ``mcap``
writer, which matters at a dozen samples per millisecond. Reading back uses ``mcap``.
"""

from __future__ import annotations

import os
from importlib.metadata import version

import foxglove
from foxglove.mcap import MCAPWriteOptions

from hil.bus import codec
from hil.bus.header import Header
from hil.bus.schemas import resolve_schema

PROFILE = "hil"


#: A flush that must split the buffer (samples beyond ``upto``) happens at most this often (simulated).
PARTIAL_EVERY_NS = 20_000_000


#: A chunk ends at every multiple of this much simulated time (deterministic: it follows simulated time).
CHUNK_NS = 100_000_000


class RecordingError(OSError):
    """The recording could not be written (disk full, file too large, an I/O error)."""


def _order(sample: tuple) -> tuple:
    return sample[:3]  # (time, topic, sequence): unique, so the payload is never compared


class Recorder:
    def __init__(self, path: str, *, chunk_size: int = 8 << 20, tap=None):
        """``tap``: what else gets the samples as they are written, so that checks need not read the file
        back -- an object with ``wants(topic) -> bool`` (asked once a topic) and ``add(topic, t_ns, payload)``
        (:class:`hil.checks.store.ColumnStore`, which keeps only what the checks read, bounded)."""
        self.path = path
        self._tap = tap
        self._taps: dict[str, object] = {}  # topic -> tap.add, or None
        self._ctx = foxglove.Context()
        self.failed = False  # a write failed: the file ends at the last chunk written
        # chunk_size only caps a chunk: chunks end on simulated time (``_end_chunk``), where errors surface.
        self._writer = self._io(lambda: foxglove.open_mcap(
            path, allow_overwrite=True, context=self._ctx,
            writer_options=MCAPWriteOptions(chunk_size=chunk_size, profile=PROFILE)))
        self._chunk_end = 1  # the first chunk ends after the first instant: a short run keeps something
        self._schemas: dict[str, foxglove.Schema] = {}
        self._channels: dict[str, foxglove.Channel] = {}
        self._log: dict[str, object] = {}  # topic -> the channel's native log (skips the Python wrapper)
        self._units: dict[str, str] = {}
        self._pending: list[tuple[int, str, int, str, bytes]] = []
        self._newest = -1  # the newest sample time buffered
        self._partial = -PARTIAL_EVERY_NS  # the last flush that had to split the buffer
        self.count = 0
        self._closed = False

    def declare(self, topic: str, unit: str = "") -> None:
        """Give a topic's unit; its channel is written with its first sample (so in canonical order)."""
        self._units[topic] = unit

    def add(self, topic: str, schema: str, header: Header, payload: bytes) -> None:
        t_ns = header.t_ns
        self._pending.append((t_ns, topic, header.seq, schema, payload))
        if t_ns > self._newest:
            self._newest = t_ns

    def flush(self, upto_ns: int | None = None) -> None:
        """Write every buffered sample published at or before ``upto_ns`` (all of them when None), in
        canonical order. One sort a batch: in one process a batch is one tick's samples, all due."""
        pending = self._pending
        if not pending:
            return
        if upto_ns is None or self._newest <= upto_ns:
            batch, self._pending, self._newest = pending, [], -1
        elif upto_ns - self._partial < PARTIAL_EVERY_NS and len(pending) < 1 << 14:
            return  # samples from other processes run ahead of what is complete: split seldom
        else:
            self._partial = upto_ns
            batch = [p for p in pending if p[0] <= upto_ns]
            self._pending = [p for p in pending if p[0] > upto_ns]
            self._newest = max(p[0] for p in self._pending) if self._pending else -1
        batch.sort(key=_order)
        logs, taps = self._log, self._taps
        for t_ns, topic, seq, schema, payload in batch:
            if t_ns >= self._chunk_end:
                self._end_chunk(t_ns)
            log = logs.get(topic) or self._channel(topic, schema)
            # The channel numbers its messages 1, 2, ...: the port's own sequence, as every sample is kept.
            log(payload, t_ns, None)
            self.count += 1
            tap = taps[topic]
            if tap is not None:
                tap(topic, t_ns, payload)

    def _end_chunk(self, t_ns: int) -> None:
        """Write the chunk being filled; the next ends at the next multiple of ``CHUNK_NS`` after ``t_ns``."""
        self._chunk_end = (t_ns // CHUNK_NS + 1) * CHUNK_NS
        if self.count:
            self._io(self._writer.flush)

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
        meta = {"node": node, "port": port, "unit": self._units.get(topic, ""), "hil": version("hil")}
        self._taps[topic] = self._tap.add if self._tap is not None and self._tap.wants(topic) else None
        ch = self._channels[topic] = foxglove.Channel(topic, schema=sch, message_encoding="json", metadata=meta,
                                                      context=self._ctx)
        log = self._log[topic] = ch.base.log
        return log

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
