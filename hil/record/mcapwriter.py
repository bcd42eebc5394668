"""hil's MCAP writer: the records, their order and their bytes that the Foxglove SDK's writer (mcap-rust) makes
with hil's options (LZ4 chunks, a chunk ended by ``flush``, the summary with every index and CRC), at a
fraction of its cost a message.

A chunk holds each channel's Schema and Channel records before the channel's first message, then the
messages (sequence 1, 2, ... per channel; publish time = log time). It is written when it ends: the Chunk
record (its records LZ4-framed with a content checksum, their CRC-32), then one MessageIndex per channel
with messages in it, by channel id. A metadata record ends the chunk being filled, as in mcap-rust. The
summary repeats the schemas and channels, then Statistics, the ChunkIndexes, the MetadataIndexes, one
SummaryOffset per group, and the Footer with the summary's CRC; DataEnd holds the data section's CRC.
``tests/test_mcap_writer.py`` writes the same samples through both writers and compares the files byte for
byte.

The hot part is ``log_batch``: a sample costs a header pack and two appends (compiled: setup.py's HOT).
"""

from __future__ import annotations

import struct
import sys
import zlib
from array import array

import lz4.frame

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX = 1, 2, 3, 4, 5, 6, 7, 8
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 11, 12, 13, 14, 15

#: A message record's opcode, length, channel id, sequence, log time and publish time.
_MESSAGE = struct.Struct("<BQHIQQ")
_MESSAGE_HEAD = _MESSAGE.size - 9  # the record's fields before its data
_OP_LEN = struct.Struct("<BQ")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQI")  # start time, end time, uncompressed size, uncompressed CRC
_LITTLE = sys.byteorder == "little"


def _str(text: str) -> bytes:
    data = text.encode()
    return _U32.pack(len(data)) + data


def _map(pairs: dict[str, str]) -> bytes:
    body = b"".join(_str(k) + _str(v) for k, v in sorted(pairs.items()))  # (mcap-rust: a BTreeMap, by key)
    return _U32.pack(len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return _OP_LEN.pack(op, len(body)) + body


def _u64s(values) -> bytes:
    out = array("Q", values)
    if not _LITTLE:
        out.byteswap()
    return out.tobytes()


class McapWriter:
    """An MCAP file written chunk by chunk; ``library`` goes into its Header (who wrote the file)."""

    def __init__(self, path: str, *, library: str, profile: str = "", chunk_size: int | None = None):
        """``chunk_size``: a chunk ends before a message when its records are past this many bytes (None:
        only ``flush`` ends one)."""
        self._file = open(path, "wb")
        self._chunk_size = chunk_size
        self._pos = 0
        self._crc = 0  # of the data section so far
        self._schemas: list[bytes] = []  # their records, by id - 1
        self._channels: list[bytes] = []
        self._counts: list[int] = []  # messages a channel, by id - 1
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._start = self._end = None  # the file's first and last log times
        self._new_chunk()
        self._out(MAGIC + _record(OP_HEADER, _str(profile) + _str(library)))

    # -- the file's records ------------------------------------------------------------------------------------

    def schema(self, name: str, encoding: str, data: bytes) -> int:
        """A schema's id (1, 2, ...); its record goes into the chunk being filled."""
        sid = len(self._schemas) + 1
        rec = _record(OP_SCHEMA, _U16.pack(sid) + _str(name) + _str(encoding) + _U32.pack(len(data)) + data)
        self._schemas.append(rec)
        self._add(rec)
        return sid

    def channel(self, topic: str, schema_id: int, message_encoding: str, metadata: dict[str, str]) -> list:
        """A channel's state for ``log_batch`` (its id 1, 2, ..., last sequence, the chunk's index of it); its
        record goes into the chunk being filled."""
        cid = len(self._channels) + 1
        rec = _record(OP_CHANNEL, _U16.pack(cid) + _U16.pack(schema_id) + _str(topic) + _str(message_encoding)
                      + _map(metadata))
        self._channels.append(rec)
        self._counts.append(0)
        self._add(rec)
        return [cid, 0, None]

    def log_batch(self, batch: list, channels: dict, missing) -> int:
        """Write ``batch``'s samples ``(t_ns, topic, seq, schema, payload)``, in log time order, each to the
        channel ``channels[topic]`` (``missing(topic, schema)`` makes it); how many were written."""
        append = self._parts.append
        pack = _MESSAGE.pack
        size, first, last = self._size, self._first, self._last
        limit = self._chunk_size if self._chunk_size is not None else 1 << 62
        for t_ns, topic, _seq, schema, payload in batch:
            ch = channels.get(topic)
            if ch is None:
                self._size = size
                ch = missing(topic, schema)
                size = self._size
            if size > limit:  # (mcap-rust: a chunk past its target size ends before the next message)
                self._size, self._first, self._last = size, first, last
                self._end_chunk()
                append = self._parts.append
                size, first = 0, None
            index = ch[2]
            if index is None:
                index = ch[2] = array("Q")
                self._indexes.append(ch)
            seq = ch[1] = ch[1] + 1
            index.append(t_ns)
            index.append(size)
            n = len(payload)
            append(pack(OP_MESSAGE, _MESSAGE_HEAD + n, ch[0], seq, t_ns, t_ns))
            append(payload)
            size += 31 + n
            if first is None:
                first = t_ns
            last = t_ns
        self._size, self._first, self._last = size, first, last
        return len(batch)

    def metadata(self, name: str, values: dict[str, str]) -> None:
        """A Metadata record, outside chunks: it ends the chunk being filled."""
        self._end_chunk()
        rec = _record(OP_METADATA, _str(name) + _map(values))
        self._metadata_indexes.append(_record(OP_METADATA_INDEX, _U64.pack(self._pos) + _U64.pack(len(rec))
                                              + _str(name)))
        self._out(rec)
        self._file.flush()

    def flush(self) -> None:
        """End the chunk being filled (if it holds a message) and hand the bytes to the OS."""
        self._end_chunk()
        self._file.flush()

    def close(self) -> None:
        """End the last chunk, write the summary and close the file (closed also when that fails)."""
        try:
            self._end_chunk()
            self._out(_record(OP_DATA_END, _U32.pack(self._crc)))
            self._summary()
        finally:
            self._file.close()

    def abandon(self) -> None:
        """Close the file as it is (a write failed: what was written stays readable without a summary)."""
        try:
            self._file.close()
        except OSError:
            pass

    # -- inside ------------------------------------------------------------------------------------------------

    def _new_chunk(self) -> None:
        self._parts: list[bytes] = []
        self._size = 0
        self._indexes: list[list] = []  # the channels with messages in it (their state holds its index of them)
        self._first = self._last = None

    def _add(self, rec: bytes) -> None:
        self._parts.append(rec)
        self._size += len(rec)

    def _out(self, data: bytes) -> None:
        self._file.write(data)
        self._pos += len(data)
        self._crc = zlib.crc32(data, self._crc)

    def _end_chunk(self) -> None:
        """Write the chunk being filled, with its message indexes, if it holds a message."""
        if self._first is None:
            return
        records = b"".join(self._parts)
        comp = lz4.frame.LZ4FrameCompressor(content_checksum=True)
        data = comp.begin() + comp.compress(records) + comp.flush()
        start, end = self._first, self._last
        chunk = (_CHUNK_HEAD.pack(start, end, len(records), zlib.crc32(records)) + _str("lz4")
                 + _U64.pack(len(data)) + data)
        chunk_start = self._pos
        head = _OP_LEN.pack(OP_CHUNK, len(chunk))
        indexes, offsets, at = [], [], chunk_start + len(head) + len(chunk)
        for ch in sorted(self._indexes):
            cid, entries = ch[0], ch[2]
            ch[2] = None
            self._counts[cid - 1] += len(entries) // 2
            body = _u64s(entries)
            rec = _OP_LEN.pack(OP_MESSAGE_INDEX, 6 + len(body)) + _U16.pack(cid) + _U32.pack(len(body)) + body
            offsets.append(_U16.pack(cid) + _U64.pack(at))
            indexes.append(rec)
            at += len(rec)
        index_bytes = b"".join(indexes)
        self._out(head + chunk + index_bytes)
        offset_map = b"".join(offsets)
        self._chunk_indexes.append(_record(OP_CHUNK_INDEX, _U64.pack(start) + _U64.pack(end) + _U64.pack(chunk_start)
                                           + _U64.pack(len(head) + len(chunk)) + _U32.pack(len(offset_map)) + offset_map
                                           + _U64.pack(len(index_bytes)) + _str("lz4") + _U64.pack(len(data))
                                           + _U64.pack(len(records))))
        self._start = start if self._start is None else min(self._start, start)
        self._end = end if self._end is None else max(self._end, end)
        self._new_chunk()

    def _statistics(self) -> bytes:
        counts = b"".join(_U16.pack(cid) + _U64.pack(n) for cid, n in enumerate(self._counts, 1) if n)
        return _record(OP_STATISTICS, _U64.pack(sum(self._counts)) + _U16.pack(len(self._schemas))
                       + _U32.pack(len(self._channels)) + _U32.pack(0) + _U32.pack(len(self._metadata_indexes))
                       + _U32.pack(len(self._chunk_indexes)) + _U64.pack(self._start or 0) + _U64.pack(self._end or 0)
                       + _U32.pack(len(counts)) + counts)

    def _summary(self) -> None:
        start = self._pos
        groups = [(OP_SCHEMA, self._schemas), (OP_CHANNEL, self._channels), (OP_STATISTICS, [self._statistics()]),
                  (OP_CHUNK_INDEX, self._chunk_indexes), (OP_METADATA_INDEX, self._metadata_indexes)]
        body, offsets, at = [], [], start
        for op, records in groups:
            if not records:
                continue
            data = b"".join(records)
            body.append(data)
            offsets.append(_record(OP_SUMMARY_OFFSET, bytes([op]) + _U64.pack(at) + _U64.pack(len(data))))
            at += len(data)
        summary = b"".join(body) + b"".join(offsets)
        footer = _OP_LEN.pack(OP_FOOTER, 20) + _U64.pack(start if body else 0) + _U64.pack(at if offsets else 0)
        crc = zlib.crc32(footer, zlib.crc32(summary))
        self._file.write(summary + footer + _U32.pack(crc) + MAGIC)
