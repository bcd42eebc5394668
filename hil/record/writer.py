"""MCAP recording: every sample with its schema, log time = publish time = simulated time.

Samples are written in a canonical order (time, topic, sequence) whatever order they arrived in, so the
file is byte-identical across runs and process layouts. Chunks are small and the file is finished in a
``finally``, so a run that fails keeps everything recorded before the failure.

The writer is the Foxglove SDK's (Rust): about 1.3 µs a message against 6 µs for the pure-Python ``mcap``
writer, which matters at a dozen samples per millisecond. Reading back uses ``mcap``.
"""

from __future__ import annotations

import heapq
from importlib.metadata import version

import foxglove
from foxglove.mcap import MCAPWriteOptions

from hil.bus import codec
from hil.bus.header import Header
from hil.bus.schemas import resolve_schema

PROFILE = "hil"


class Recorder:
    def __init__(self, path: str, *, chunk_size: int = 256 * 1024, keep=None):
        """``keep(topic) -> bool``: topics whose samples also stay in memory (``kept``), so that checks
        need not read the file back."""
        self.path = path
        self._keep = keep
        self._kept_flags: dict[str, list | None] = {}
        self.kept: dict[str, list[tuple[int, int, bytes]]] = {}
        self._ctx = foxglove.Context()
        self._writer = foxglove.open_mcap(path, allow_overwrite=True, context=self._ctx,
                                          writer_options=MCAPWriteOptions(chunk_size=chunk_size, profile=PROFILE))
        self._schemas: dict[str, foxglove.Schema] = {}
        self._channels: dict[str, foxglove.Channel] = {}
        self._log: dict[str, object] = {}  # topic -> the channel's native log (skips the Python wrapper)
        self._units: dict[str, str] = {}
        self._pending: list[tuple[int, str, int, str, bytes]] = []
        self.count = 0
        self._closed = False

    def declare(self, topic: str, unit: str = "") -> None:
        """Give a topic's unit; its channel is written with its first sample (so in canonical order)."""
        self._units[topic] = unit

    def add(self, topic: str, schema: str, header: Header, payload: bytes) -> None:
        heapq.heappush(self._pending, (header.t_ns, topic, header.seq, schema, payload))

    def flush(self, upto_ns: int | None = None) -> None:
        """Write every buffered sample published at or before ``upto_ns`` (all of them when None)."""
        pending, logs, kept = self._pending, self._log, self._kept_flags
        pop = heapq.heappop
        while pending and (upto_ns is None or pending[0][0] <= upto_ns):
            t_ns, topic, seq, schema, payload = pop(pending)
            log = logs.get(topic) or self._channel(topic, schema)
            # The channel numbers its messages 1, 2, ...: the port's own sequence, as every sample is kept.
            log(payload, t_ns, None)
            self.count += 1
            memory = kept[topic]
            if memory is not None:
                memory.append((t_ns, seq, payload))

    def _channel(self, topic: str, schema: str):
        sch = self._schemas.get(schema)
        if sch is None:
            data = codec.json_schema(resolve_schema(schema))
            sch = self._schemas[schema] = foxglove.Schema(name=schema, encoding="jsonschema", data=data)
        node, _, port = topic.partition("/")
        meta = {"node": node, "port": port, "unit": self._units.get(topic, ""), "hil": version("hil")}
        if self._keep is not None and self._keep(topic):
            self._kept_flags[topic] = self.kept.setdefault(topic, [])
        else:
            self._kept_flags[topic] = None
        ch = self._channels[topic] = foxglove.Channel(topic, schema=sch, message_encoding="json", metadata=meta,
                                                      context=self._ctx)
        log = self._log[topic] = ch.base.log
        return log

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self.flush()
        finally:
            self._writer.close()
