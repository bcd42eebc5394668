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

Per sample, only compiled code (setup.py's HOT; the C in ``mcapwriter.pxd``): ``log_batch`` appends each
message record (its 31-byte header and payload) to the chunk's one buffer, its (log time, offset) to its
channel's message index and counts its sequence. When the chunk ends, Python does what is once a chunk: one
LZ4 frame of the whole buffer (the streaming compressor, begin + compress + flush: the bytes of mcap-rust's
LZ4 writer; one-shot ``lz4.frame.compress`` differs on small chunks), its CRC-32, the index records. As
Python the same is done with ``struct`` (the same bytes, slower). ``CanonicalOrder`` sorts the recorder's
pending samples the same way: compiled, in C on integer keys (time, a rank that follows the topics' string
order, sequence); as Python, the tuples themselves.
"""

from __future__ import annotations

import contextlib
import struct
import zlib
from bisect import bisect_left

import lz4.frame

try:
    import cython
except ImportError:  # (pure Python without Cython installed)
    COMPILED = False
else:  # (compiled, Cython's compile-time constant; as Python, its shadow module's False)
    COMPILED = cython.compiled

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX = 1, 2, 3, 4, 5, 6, 7, 8
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 11, 12, 13, 14, 15

#: A message record's opcode, length, channel id, sequence, log time and publish time (31 bytes).
_MESSAGE = struct.Struct("<BQHIQQ")
_INDEX_PAIR = struct.Struct("<QQ")  # a message index's (log time, offset in the chunk's records)
_ENTRY = struct.Struct("=QQQ")  # a message's (channel id, log time, offset) while its chunk is filled
_OP_LEN = struct.Struct("<BQ")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQI")  # start time, end time, uncompressed size, uncompressed CRC
_NO_SPAN = struct.pack("=QQ", (1 << 64) - 1, 0)  # a chunk's (first, last) log time before its first message


def _str(text: str) -> bytes:
    data = text.encode()
    return _U32.pack(len(data)) + data


def _map(pairs: dict[str, str]) -> bytes:
    body = b"".join(_str(k) + _str(v) for k, v in sorted(pairs.items()))  # (mcap-rust: a BTreeMap, by key)
    return _U32.pack(len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return _OP_LEN.pack(op, len(body)) + body


def _pack(batch: list, i: int, buf: bytearray, channels: dict, seqs: bytearray, entries: bytearray, span: bytearray,
          limit: int) -> int:
    """Append the message records of ``batch[i:]`` to ``buf``, each one's (channel id, log time, offset) to
    ``entries`` (3 x u64, native), its sequence counted in ``seqs`` (u32 by channel id) and its time in ``span``
    (the chunk's first and last, u64); the index of the first sample not written: ``len(batch)``, or one whose
    topic has no channel yet, or one that finds ``buf`` past ``limit`` holding a message (the chunk ends before it)."""
    if COMPILED:
        return _hil_mcap_pack(batch, i, buf, channels, seqs, entries, span, limit)  # noqa: F821
    n = len(batch)
    with memoryview(seqs).cast("I") as seq, memoryview(span).cast("Q") as first_last:
        while i < n:
            t, topic, _seq, _schema, payload = batch[i]
            cid = channels.get(topic)
            if cid is None or (len(buf) > limit and entries):  # (a chunk holds a message before it ends)
                break
            at, indexed, count, first, last = len(buf), len(entries), seq[cid], first_last[0], first_last[1]
            try:
                seq[cid] += 1
                entries += _ENTRY.pack(cid, t, at)
                buf += _MESSAGE.pack(OP_MESSAGE, 22 + len(payload), cid, seq[cid], t, t)
                buf += payload
                first_last[0] = min(first, t)
                first_last[1] = max(last, t)
            except BaseException:  # (Ctrl-C inside a message: none of it stays; the compiled path is one C call)
                del buf[at:], entries[indexed:]
                seq[cid], first_last[0], first_last[1] = count, first, last
                raise
            i += 1
    return i


def _message_indexes(entries: bytearray, channels_n: int, at: int) -> tuple[bytes, bytes]:
    """The chunk's MessageIndex records, by channel id (each channel with messages in the chunk), from its
    ``entries`` (channel id, log time, offset), the first at file offset ``at``; and the ChunkIndex's map of
    their offsets (channel id, offset)."""
    if COMPILED:
        return _hil_mcap_indexes(entries, channels_n, at)  # noqa: F821
    by_channel: dict[int, list[bytes]] = {}
    for cid, t, offset in _ENTRY.iter_unpack(entries):
        by_channel.setdefault(cid, []).append(_INDEX_PAIR.pack(t, offset))
    records, offsets = [], []
    for cid in sorted(by_channel):
        body = b"".join(by_channel[cid])
        records.append(_OP_LEN.pack(OP_MESSAGE_INDEX, 6 + len(body)) + _U16.pack(cid) + _U32.pack(len(body)) + body)
        offsets.append(_U16.pack(cid) + _U64.pack(at))
        at += len(records[-1])
    return b"".join(records), b"".join(offsets)


class CanonicalOrder:
    """Sorts pending samples ``(t_ns, topic, seq, schema, payload)`` in canonical order (time, topic, sequence)
    in place, and cuts them at a time. Compiled: in C on integer keys, a topic's rank following the topics'
    string order (re-ranked when a topic first appears), the tuples' own order exactly (two samples with the
    same key, or keys outside the C integers, fall back to sorting the tuples); as Python, the tuples."""

    def __init__(self):
        self._ranks: dict[str, int] = {}

    def cut(self, pending: list, end_ns: int) -> int:
        """Sort ``pending``; how many of its samples are before ``end_ns``."""
        if COMPILED:
            cut = _hil_canonical_cut(pending, self._ranks, end_ns)  # noqa: F821
            if cut == -2:  # a topic without a rank
                self._rank(pending)
                cut = _hil_canonical_cut(pending, self._ranks, end_ns)  # noqa: F821
            if cut >= 0:
                return cut
        pending.sort()  # ((time, topic, sequence) is unique: the payloads are never compared)
        return bisect_left(pending, (end_ns,))

    def _rank(self, pending: list) -> None:
        topics = sorted(set(self._ranks).union(p[1] for p in pending))
        self._ranks.clear()
        self._ranks.update(zip(topics, range(len(topics))))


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
        self._seqs = bytearray(4)  # u32 by channel id: its messages so far (the last sequence given)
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
        self._buf += rec  # (then the list: cut between the two, the same record comes again, with the same id)
        self._schemas.append(rec)
        return sid

    def channel(self, topic: str, schema_id: int, message_encoding: str, metadata: dict[str, str]) -> int:
        """A channel's id (1, 2, ...); its record goes into the chunk being filled, before the next message."""
        cid = len(self._channels) + 1
        rec = _record(OP_CHANNEL, _U16.pack(cid) + _U16.pack(schema_id) + _str(topic) + _str(message_encoding)
                      + _map(metadata))
        self._seqs += bytes(4)  # (the list last: cut before it, the same record comes again, with the same id)
        self._buf += rec
        self._channels.append(rec)
        return cid

    def log_batch(self, batch: list, channels: dict, missing) -> int:
        """Write ``batch``'s samples ``(t_ns, topic, seq, schema, payload)``, in log time order, each to the
        channel ``channels[topic]`` (``missing(topic, schema)`` makes it, with its first sample); how many."""
        i, n = 0, len(batch)
        while True:
            done = _pack(batch, i, self._buf, channels, self._seqs, self._entries, self._span, self._limit)
            if done == n:
                return n
            i = done
            _t, topic, _seq, schema, _payload = batch[i]
            if topic not in channels:
                missing(topic, schema)  # (its records go in before this message)
            if len(self._buf) > self._limit:  # (mcap-rust: a chunk past its target size ends before the next message)
                self._end_chunk()

    def metadata(self, name: str, values: dict[str, str]) -> None:
        """A Metadata record, outside chunks: it ends the chunk being filled."""
        self._end_chunk()
        rec = _record(OP_METADATA, _str(name) + _map(values))
        index = _record(OP_METADATA_INDEX, _U64.pack(self._pos) + _U64.pack(len(rec)) + _str(name))
        pos, crc = self._pos, self._crc
        try:
            self._out(rec)
            self._metadata_indexes.append(index)
        except BaseException:
            self._undo(pos, crc)
            raise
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
        self._buf = bytearray()  # the chunk's records: schemas, channels and messages, in order
        self._entries = bytearray()  # its messages' (channel id, log time, offset), for the message indexes
        self._span = bytearray(_NO_SPAN)  # its first and last log times

    def _out(self, data: bytes) -> None:
        self._file.write(data)
        self._pos += len(data)
        self._crc = zlib.crc32(data, self._crc)

    def _end_chunk(self) -> None:
        """Write the chunk being filled, with its message indexes, if it holds a message: whole or not at all
        (:meth:`_undo`)."""
        if not self._entries:
            return
        records = self._buf
        start, end = struct.unpack("=QQ", self._span)
        # (auto_flush: the same frame, its last block compressed from ``records`` rather than copied to a buffer
        # first, so the compressor needs 64 kB of buffer, not 192: its calloc is most of a chunk's fixed cost.
        # Not one context for every chunk: a fresh one's zeroed table can match the chunk's first bytes where a
        # reused one cannot, so the bytes would differ.)
        comp = lz4.frame.LZ4FrameCompressor(content_checksum=True, auto_flush=True)
        data = b"".join((comp.begin(), comp.compress(records), comp.flush()))
        chunk_start = self._pos
        fields = _CHUNK_HEAD.pack(start, end, len(records), zlib.crc32(records)) + _str("lz4") + _U64.pack(len(data))
        head = _OP_LEN.pack(OP_CHUNK, len(fields) + len(data)) + fields
        chunk_length = len(head) + len(data)
        index_bytes, offset_map = _message_indexes(self._entries, len(self._channels) + 1, chunk_start + chunk_length)
        chunk_index = _record(OP_CHUNK_INDEX, _U64.pack(start) + _U64.pack(end) + _U64.pack(chunk_start)
                              + _U64.pack(chunk_length) + _U32.pack(len(offset_map)) + offset_map
                              + _U64.pack(len(index_bytes)) + _str("lz4") + _U64.pack(len(data))
                              + _U64.pack(len(records)))
        crc, kept = self._crc, (self._buf, self._entries, self._span, self._start, self._end)
        try:
            self._out(head)
            self._out(data)
            self._out(index_bytes)
            self._chunk_indexes.append(chunk_index)
            self._start = start if self._start is None else min(self._start, start)
            self._end = end if self._end is None else max(self._end, end)
            self._new_chunk()
        except BaseException:
            self._undo(chunk_start, crc)
            self._buf, self._entries, self._span, self._start, self._end = kept  # (to be written again)
            raise

    def _undo(self, pos: int, crc: int) -> None:
        """After an exception between writing records and indexing them (Ctrl-C lands between any two calls of
        the pure-Python path; a write failed), the file back to ``pos`` and its indexes to what it holds: a
        file never holds a record twice, nor an index a record it does not hold."""
        with contextlib.suppress(OSError):  # (a failed write: the recording is abandoned as far as it was written)
            self._file.seek(pos)
            self._file.truncate()
        self._pos, self._crc = pos, crc
        while self._chunk_indexes and _U64.unpack_from(self._chunk_indexes[-1], 25)[0] >= pos:
            self._chunk_indexes.pop()
        while self._metadata_indexes and _U64.unpack_from(self._metadata_indexes[-1], 9)[0] >= pos:
            self._metadata_indexes.pop()

    def _statistics(self) -> bytes:
        counts = memoryview(self._seqs).cast("I").tolist()
        per_channel = b"".join(_U16.pack(cid) + _U64.pack(n) for cid, n in enumerate(counts) if n)
        return _record(OP_STATISTICS, _U64.pack(sum(counts)) + _U16.pack(len(self._schemas))
                       + _U32.pack(len(self._channels)) + _U32.pack(0) + _U32.pack(len(self._metadata_indexes))
                       + _U32.pack(len(self._chunk_indexes)) + _U64.pack(self._start or 0) + _U64.pack(self._end or 0)
                       + _U32.pack(len(per_channel)) + per_channel)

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
