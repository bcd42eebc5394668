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

A sample costs next to nothing until its chunk ends (``log_batch`` keeps its time, channel and payload in
three lists, a batch at a time); the chunk's message records are then made all at once: the headers,
sequences and message indexes as numpy arrays, the records joined in one ``bytes.join`` (compiled too:
setup.py's HOT).
"""

from __future__ import annotations

import struct
import zlib

import lz4.frame
import numpy as np

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX = 1, 2, 3, 4, 5, 6, 7, 8
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 11, 12, 13, 14, 15

#: A message record's opcode, length, channel id, sequence, log time and publish time (31 bytes, packed).
_MESSAGE = np.dtype([("op", "u1"), ("len", "<u8"), ("channel", "<u2"), ("seq", "<u4"), ("log", "<u8"),
                     ("publish", "<u8")])
_HEAD = _MESSAGE.itemsize
_HEADER_BYTES = np.dtype(f"V{_HEAD}")
_OP_LEN = struct.Struct("<BQ")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQI")  # start time, end time, uncompressed size, uncompressed CRC


def _str(text: str) -> bytes:
    data = text.encode()
    return _U32.pack(len(data)) + data


def _map(pairs: dict[str, str]) -> bytes:
    body = b"".join(_str(k) + _str(v) for k, v in sorted(pairs.items()))  # (mcap-rust: a BTreeMap, by key)
    return _U32.pack(len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return _OP_LEN.pack(op, len(body)) + body


def _u64s(values: np.ndarray) -> bytes:
    return values.astype("<u8", copy=False).tobytes()


class McapWriter:
    """An MCAP file written chunk by chunk; ``library`` goes into its Header (who wrote the file)."""

    def __init__(self, path: str, *, library: str, profile: str = "", chunk_size: int | None = None):
        """``chunk_size``: a chunk ends before a message when its records are past this many bytes (None:
        only ``flush`` ends one)."""
        self._file = open(path, "wb")
        self._limit = chunk_size if chunk_size is not None else 1 << 62
        self._pos = 0
        self._crc = 0  # of the data section so far
        self._schemas: list[bytes] = []  # their records, by id - 1
        self._channels: list[bytes] = []
        self._counts = np.zeros(1, np.int64)  # messages so far by channel id (the last sequence given)
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._start = self._end = None  # the file's first and last log times
        self._new_chunk()
        self._out(MAGIC + _record(OP_HEADER, _str(profile) + _str(library)))

    # -- the file's records ------------------------------------------------------------------------------------

    def schema(self, name: str, encoding: str, data: bytes) -> int:
        """A schema's id (1, 2, ...); its record goes into the chunk being filled, before the next message."""
        sid = len(self._schemas) + 1
        rec = _record(OP_SCHEMA, _U16.pack(sid) + _str(name) + _str(encoding) + _U32.pack(len(data)) + data)
        self._schemas.append(rec)
        self._add(rec)
        return sid

    def channel(self, topic: str, schema_id: int, message_encoding: str, metadata: dict[str, str]) -> int:
        """A channel's id (1, 2, ...); its record goes into the chunk being filled, before the next message."""
        cid = len(self._channels) + 1
        rec = _record(OP_CHANNEL, _U16.pack(cid) + _U16.pack(schema_id) + _str(topic) + _str(message_encoding)
                      + _map(metadata))
        self._channels.append(rec)
        self._counts = np.append(self._counts, 0)
        self._add(rec)
        return cid

    def log_batch(self, batch: list, channels: dict, missing) -> int:
        """Write ``batch``'s samples ``(t_ns, topic, seq, schema, payload)``, in log time order, each to the
        channel ``channels[topic]`` (``missing(topic, schema)`` makes it, with its first sample); how many."""
        if not batch:
            return 0
        ts, topics, _seqs, _schemas, payloads = zip(*batch)
        cids = list(map(channels.get, topics))
        size = self._size + _HEAD * len(cids) + sum(map(len, payloads))
        if size > self._limit or None in cids:  # a chunk to end before a message, a channel's first sample
            return self._log_one_by_one(batch, channels, missing)
        self._ts += ts
        self._cids += cids
        self._payloads += payloads
        self._size = size
        return len(cids)

    def _log_one_by_one(self, batch: list, channels: dict, missing) -> int:
        for t_ns, topic, _seq, schema, payload in batch:
            cid = channels.get(topic)
            if cid is None:
                cid = missing(topic, schema)  # (its records go in before this message)
            if self._size > self._limit:  # (mcap-rust: a chunk past its target size ends before the next message)
                self._end_chunk()
            self._ts.append(t_ns)
            self._cids.append(cid)
            self._payloads.append(payload)
            self._size += _HEAD + len(payload)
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
        self._ts: list[int] = []  # the chunk's messages: log times, channel ids, payloads
        self._cids: list[int] = []
        self._payloads: list[bytes] = []
        self._inserts: list[tuple[int, bytes]] = []  # (messages before it, a schema's or channel's record)
        self._size = 0  # the chunk's records, bytes

    def _add(self, rec: bytes) -> None:
        self._inserts.append((len(self._ts), rec))
        self._size += len(rec)

    def _out(self, data: bytes) -> None:
        self._file.write(data)
        self._pos += len(data)
        self._crc = zlib.crc32(data, self._crc)

    def _records(self):
        """The chunk's records as bytes, and its messages' (channel ids, log times, offsets) by channel (a
        stable sort: in log time order within each)."""
        n = len(self._ts)
        t = np.array(self._ts, np.uint64)
        cids = np.array(self._cids, np.int64)
        sizes = np.fromiter(map(len, self._payloads), np.int64, n) + _HEAD
        before = np.zeros(n + 1, np.int64)  # the schema and channel records ahead of each message
        for at, rec in self._inserts:
            before[at] += len(rec)
        offsets = np.cumsum(sizes) - sizes + np.cumsum(before[:n])
        order = np.argsort(cids, kind="stable")
        by_channel = cids[order]
        starts = np.flatnonzero(np.diff(by_channel, prepend=-1))  # where each channel's run begins
        runs = np.diff(np.append(starts, n))
        ids = by_channel[starts]
        seq = np.empty(n, np.int64)
        seq[order] = np.repeat(self._counts[ids] - starts + 1, runs) + np.arange(n)
        self._counts[ids] += runs
        head = np.empty(n, _MESSAGE)
        head["op"], head["len"], head["channel"], head["seq"] = OP_MESSAGE, sizes - 9, cids, seq
        head["log"] = head["publish"] = t
        parts = [None] * (2 * n)
        parts[0::2] = head.view(_HEADER_BYTES).tolist()  # (each header as bytes: a void item is its bytes)
        parts[1::2] = self._payloads
        for at, rec in reversed(self._inserts):  # (reversed: records at one place keep their order)
            parts.insert(2 * at, rec)
        index = np.empty((n, 2), np.uint64)
        index[:, 0], index[:, 1] = t[order], offsets[order]
        return b"".join(parts), ids, starts, runs, index, int(t.min()), int(t.max())

    def _end_chunk(self) -> None:
        """Write the chunk being filled, with its message indexes, if it holds a message."""
        if not self._ts:
            return
        records, ids, starts, runs, index, start, end = self._records()
        comp = lz4.frame.LZ4FrameCompressor(content_checksum=True)
        data = comp.begin() + comp.compress(records) + comp.flush()
        chunk = (_CHUNK_HEAD.pack(start, end, len(records), zlib.crc32(records)) + _str("lz4")
                 + _U64.pack(len(data)) + data)
        chunk_start = self._pos
        head = _OP_LEN.pack(OP_CHUNK, len(chunk))
        indexes, offsets, at = [], [], chunk_start + len(head) + len(chunk)
        for cid, first, count in zip(ids.tolist(), starts.tolist(), runs.tolist()):
            body = _u64s(index[first:first + count])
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
        counts = b"".join(_U16.pack(cid) + _U64.pack(n) for cid, n in enumerate(self._counts.tolist()) if n)
        return _record(OP_STATISTICS, _U64.pack(int(self._counts.sum())) + _U16.pack(len(self._schemas))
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
