"""hil's MCAP writer against the Foxglove SDK's: the same samples, the same options, the library string set to
foxglove's, the same file byte for byte (every record, its order, every CRC and LZ4 frame)."""

from __future__ import annotations

import random

import foxglove
import pytest
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from hil.record.mcapwriter import McapWriter

FOXGLOVE_LIBRARY = f"foxglove-sdk-python/{foxglove.__version__ if hasattr(foxglove, '__version__') else ''}"


def _foxglove_library(tmp_path) -> str:
    """The library string this foxglove writes into a Header (read back from a file of its own)."""
    path = str(tmp_path / "probe.mcap")
    foxglove.open_mcap(path, allow_overwrite=True, context=foxglove.Context()).close()
    with open(path, "rb") as f:
        return next(iter(StreamReader(f).records)).library


def _schema_data(name: str) -> bytes:
    return b'{"title": "%s", "type": "object"}' % name.encode()


def _through_foxglove(path: str, ops: list, chunk_size: int) -> None:
    ctx = foxglove.Context()
    writer = foxglove.open_mcap(path, allow_overwrite=True, context=ctx, writer_options=MCAPWriteOptions(
        chunk_size=chunk_size, profile="hil", compression=MCAPCompression.Lz4))
    schemas, logs = {}, {}
    for op in ops:
        if op[0] == "log":
            _, topic, schema, t_ns, payload = op
            if topic not in logs:
                if schema not in schemas:
                    schemas[schema] = foxglove.Schema(name=schema, encoding="jsonschema", data=_schema_data(schema))
                node, _, port = topic.partition("/")
                logs[topic] = foxglove.Channel(topic, schema=schemas[schema], message_encoding="json",
                                               metadata={"node": node, "port": port, "unit": "m"}, context=ctx).base.log
            logs[topic](payload, t_ns)
        elif op[0] == "flush":
            writer.flush()
        else:
            writer.write_metadata(op[1], op[2])
    writer.close()


def _through_hil(path: str, ops: list, chunk_size: int, library: str) -> None:
    writer = McapWriter(path, library=library, profile="hil", chunk_size=chunk_size)
    schemas, channels = {}, {}

    def missing(topic, schema):
        if schema not in schemas:
            schemas[schema] = writer.schema(schema, "jsonschema", _schema_data(schema))
        node, _, port = topic.partition("/")
        ch = channels[topic] = writer.channel(topic, schemas[schema], "json", {"node": node, "port": port, "unit": "m"})
        return ch

    batch = []
    for op in ops:
        if op[0] == "log":
            _, topic, schema, t_ns, payload = op
            batch.append((t_ns, topic, 0, schema, payload))
            continue
        writer.log_batch(batch, channels, missing)
        batch = []
        if op[0] == "flush":
            writer.flush()
        else:
            writer.metadata(op[1], op[2])
    writer.log_batch(batch, channels, missing)
    writer.close()


def _steps(rng, topics, steps, t0=0, size=(5, 60), flush_every=100, step_ns=1_000_000):
    ops = []
    for k in range(steps):
        t = t0 + k * step_ns
        for topic, schema in topics:
            if rng.random() < 0.9:
                n = rng.randint(*size)
                ops.append(("log", topic, schema, t, bytes(rng.getrandbits(8) for _ in range(n))))
        if (k + 1) % flush_every == 0:
            ops.append(("flush",))
    return ops


def _scenarios():
    rng = random.Random(25)
    many = [(f"node{i % 7}/port{i}", f"hil.S{i % 3}") for i in range(40)]
    few = [("motor/omega", "hil.Scalar"), ("pid/u", "hil.Scalar"), ("bridge/stats", "hil.Fields")]
    large = [("camera/image", "hil.Image"), ("motor/omega", "hil.Scalar")]
    text = [(t, s) for t, s in few]
    return {
        "many_channels": _steps(rng, many, 250),
        "empty_payloads": _steps(rng, few, 300, size=(0, 0)),
        "large_payloads": _steps(rng, large, 40, size=(60_000, 200_000), flush_every=7),
        "metadata": ([("meta", "hil.start", {"b": "2", "a": "1"})] + _steps(rng, few, 150)
                     + [("meta", "hil.realtime", {"late": "0", "clock": "real"})] + _steps(rng, few, 30, t0=150_000_000)),
        "ends_mid_chunk": _steps(rng, text, 257),
        "chunk_size_cap": _steps(rng, few, 400, size=(200, 900), flush_every=1000),
        "channels_come_and_go": (_steps(rng, few[:1], 120) + _steps(rng, many[:5], 130, t0=120_000_000)
                                 + _steps(rng, few, 60, t0=250_000_000)),
        "nothing": [],
        "one_sample": [("log", "a/b", "hil.Scalar", 0, b'{"value":1}')],
    }


SCENARIOS = _scenarios()


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_the_same_samples_make_the_same_file_as_foxglove(name, tmp_path):
    ops = SCENARIOS[name]
    chunk_size = 64 << 10 if name == "chunk_size_cap" else 8 << 20
    library = _foxglove_library(tmp_path)
    ref, ours = str(tmp_path / "foxglove.mcap"), str(tmp_path / "hil.mcap")
    _through_foxglove(ref, ops, chunk_size)
    _through_hil(ours, ops, chunk_size, library)
    a, b = open(ref, "rb").read(), open(ours, "rb").read()
    if a != b:
        at = next((i for i in range(min(len(a), len(b))) if a[i] != b[i]), min(len(a), len(b)))
        pytest.fail(f"{name}: files differ from byte {at} (foxglove {len(a)} bytes, hil {len(b)})")
    with open(ours, "rb") as f:  # and a strict reader takes it (summary, indexes, CRCs)
        reader = make_reader(f)
        assert sum(1 for _ in reader.iter_messages()) == sum(1 for op in ops if op[0] == "log")


def _pending(rng, topics, n, t_step=1_000_000):
    return [(rng.randrange(0, 5) * t_step + rng.randrange(0, 3), rng.choice(topics), rng.randrange(0, 50), "hil.Scalar",
             bytes([rng.randrange(256)])) for _ in range(n)]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_canonical_order_is_the_tuples_own_order(seed):
    """CanonicalOrder (compiled: C on integer keys) sorts exactly as the tuples sort themselves, through topics
    that appear later (between others in string order), repeated keys, a sequence past its key's bits, and
    non-ASCII topics; the cut is the tuples' bisection."""
    from bisect import bisect_left

    from hil.record.mcapwriter import COMPILED, CanonicalOrder

    rng = random.Random(seed)
    order = CanonicalOrder()
    topics = ["m/omega", "b/x", "z/é", "a/ü", "m/Omega"]
    for round_ in range(6):
        if round_ == 3:
            topics += ["c/new", "m/omega2", ""]
        pending = _pending(rng, topics[: 2 + round_ % 4 + (3 if round_ >= 3 else 0)], 300)
        if round_ == 4:
            pending.append(pending[0])  # a repeated (time, topic, sequence): the tuples decide
        if round_ == 5:
            pending.append((0, "b/x", 1 << 45, "hil.Scalar", b""))  # past the key's bits
        want = sorted(pending)
        end = rng.randrange(0, 5) * 1_000_000
        cut = order.cut(pending, end)
        assert pending == want
        assert cut == bisect_left(want, (end,))
    assert order.cut([], 5) == 0
    if COMPILED:  # (the C path ran: it ranked every topic it saw)
        assert set(order._ranks) == set(topics)


@pytest.mark.parametrize("size", [0, 30, 4_000, 65_536, 65_537, 200_003, 1_000_000])
def test_a_chunks_frame_with_auto_flush_is_the_default_frame(size):
    """``_end_chunk`` compresses with ``auto_flush`` (its last block from the records, not copied to a buffer
    first): the frame is byte for byte the default one's, for one block, many, a partial last one, and the
    fresh table's match of the first bytes ("ABCD" again with another fifth byte)."""
    import lz4.frame

    rng = random.Random(size)
    words = [b'{"value":%r}' % rng.uniform(-30, 30) for _ in range(50)] + [b"ABCD0", b"ABCDx", bytes(range(256))]
    data = b"ABCD0" + b"".join(rng.choice(words) for _ in range(size // 8))[:size]

    def frame(**options):
        comp = lz4.frame.LZ4FrameCompressor(content_checksum=True, **options)
        return b"".join((comp.begin(), comp.compress(data), comp.flush()))

    assert frame(auto_flush=True) == frame()
