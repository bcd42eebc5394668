"""MCAP recording: every sample with its schema, log time = publish time = simulated time.

Samples are written in a canonical order (time, topic, sequence) whatever order they arrived in, so the
file is byte-identical across runs and process layouts. Chunks are small and the file is finished in a
``finally``, so a run that fails keeps everything recorded before the failure.
"""

from __future__ import annotations

import heapq
from importlib.metadata import version
from typing import BinaryIO

from mcap.writer import CompressionType, Writer

from hil.bus import codec
from hil.bus.header import Header
from hil.bus.schemas import resolve_schema

PROFILE = "hil"


class Recorder:
    def __init__(self, path: str, *, chunk_size: int = 256 * 1024):
        self.path = path
        self._file: BinaryIO = open(path, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library=f"hil {version('hil')}")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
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
        pending, write = self._pending, self._write
        while pending and (upto_ns is None or pending[0][0] <= upto_ns):
            write(*heapq.heappop(pending))

    def _write(self, t_ns: int, topic: str, seq: int, schema: str, payload: bytes) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._channel(topic, schema)
        self._writer.add_message(channel, log_time=t_ns, data=payload, publish_time=t_ns, sequence=seq & 0xFFFFFFFF)
        self.count += 1

    def _channel(self, topic: str, schema: str) -> int:
        sid = self._schemas.get(schema)
        if sid is None:
            data = codec.json_schema(resolve_schema(schema))
            sid = self._schemas[schema] = self._writer.register_schema(schema, "jsonschema", data)
        node, _, port = topic.partition("/")
        meta = {"node": node, "port": port, "unit": self._units.get(topic, "")}
        cid = self._channels[topic] = self._writer.register_channel(topic, "json", sid, meta)
        return cid

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self.flush()
            self._writer.finish()
        finally:
            self._file.close()
