"""The lean path in one process: a sample is handed to its consumers as the message object when that object
is exactly what its JSON would decode to (``codec.lean``), encoded only for who needs bytes; a port nobody
takes gets no sink; the recorder writes whole chunks, and the file does not depend on when it is flushed."""

from __future__ import annotations

import math

import msgspec
import pytest
from hypothesis import given, settings, strategies as st

import hil.engine.local as local
from hil.bus import codec
from hil.bus.header import Header
from hil.bus.schemas import Estimate, Log, Message, Pose2D, Record, Scalar, Vector
from hil.node import Node
from hil.record import Recorder, read_samples
from hil.record.writer import CHUNK_NS
from hil.runner import PASSED, run
from hil.scenario import load
from hil.testing import Harness

MS = 1_000_000


def _same(a, b) -> bool:
    """Equal, with the same types all the way down (1 == 1.0 is not enough)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, msgspec.Struct):
        return all(_same(getattr(a, f), getattr(b, f)) for f in a.__struct_fields__)
    if isinstance(a, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return a == b


def _handed(msg: Message):
    """What the lean path hands over, and what a consumer in another process decodes (or the error)."""
    out = codec.lean(type(msg))(msg)
    try:
        back = codec.decode(type(msg), codec.encode(msg))
    except (msgspec.ValidationError, msgspec.EncodeError) as exc:
        back = exc
    return out, back


numbers = st.one_of(st.floats(), st.integers(-(1 << 70), 1 << 70), st.booleans())


@settings(max_examples=300, deadline=None)
@given(st.one_of(
    st.builds(lambda v: Scalar(value=v), numbers),
    st.builds(lambda v, n: Vector(values=v, names=n), st.lists(numbers, max_size=6),
              st.lists(st.one_of(st.text(max_size=3), st.integers()), max_size=3)),
    st.builds(lambda f: Record(fields=f), st.dictionaries(st.text(max_size=3), st.one_of(numbers, st.text(max_size=3)),
                                                          max_size=4)),
    st.builds(lambda x, p: Estimate(x=x, P={"a": p}), st.dictionaries(st.sampled_from("abc"), numbers, max_size=3),
              st.dictionaries(st.sampled_from("ab"), numbers, max_size=2)),
    st.builds(lambda x, y: Pose2D(x=x, y=y, psi=0.0), numbers, numbers),
    st.builds(lambda t: Log(level="info", text=t), st.one_of(st.text(max_size=5), st.integers())),
))
def test_what_is_handed_over_is_what_the_json_decodes_to(msg):
    out, back = _handed(msg)
    if out is None:
        return  # the bytes go: every layout decodes them alike
    assert not isinstance(back, Exception), f"{msg!r} handed over, but another process cannot decode it: {back}"
    assert _same(out, back), (msg, out, back)
    assert all(math.isfinite(x) for x in _floats(out))  # NaN and infinity travel as JSON null: bytes


def _floats(obj):
    if isinstance(obj, float):
        yield obj
    elif isinstance(obj, msgspec.Struct):
        for f in obj.__struct_fields__:
            yield from _floats(getattr(obj, f))
    elif isinstance(obj, (list, tuple)):
        for x in obj:
            yield from _floats(x)
    elif isinstance(obj, dict):
        for x in obj.values():
            yield from _floats(x)


@pytest.mark.parametrize("msg, handed", [
    (Scalar(value=1.5), True), (Scalar(value=1), False), (Scalar(value=math.nan), False),
    (Scalar(value=math.inf), False), (Vector(values=[1.0, 2]), True), (Vector(values=[1.0, -math.inf]), False),
    (Vector(values=[1e308, 1e308]), False), (Record(fields={"a": True}), False), (Record(fields={"n": 3}), True),
    (Log(level="info", text="x"), True),
])
def test_plain_messages_are_handed_over_the_others_go_as_bytes(msg, handed):
    assert (codec.lean(type(msg))(msg) is not None) is handed


@pytest.mark.parametrize("value", [1.5, -0.0, 1e308, math.nan, math.inf, -math.inf])
def test_a_scalar_is_handed_over_by_the_local_transport_as_codec_lean_would(value):
    msg = Scalar(value=value)
    assert local._lean_scalar(msg) is codec.lean(Scalar)(msg)


class Frozen(Message):
    at: "tuple[float, float]"


def test_a_type_the_check_does_not_know_keeps_to_the_bytes():
    assert codec.lean(Frozen)(Frozen(at=(1.0, 2.0))) is None


class Filler(Node):
    """Publishes the same list object every step, refilled: a producer's own buffer."""

    def setup(self):
        self.out = self.output("out", Vector)
        self.buf = [0.0, 0.0]

    def step(self, t_ns):
        k = t_ns / MS
        self.buf[0], self.buf[1] = k, -k
        self.out.publish(values=self.buf)


class Reader(Node):
    def setup(self):
        self.inp = self.input("inp", Vector)
        self.seen: list = []

    def step(self, t_ns):
        if self.inp.fresh:
            self.seen.append(list(self.inp.msg.values))


def test_a_vector_reaches_its_consumer_as_the_object_without_json(monkeypatch):
    calls = []
    monkeypatch.setattr(local, "encode", lambda msg: calls.append(msg) or codec.encode(msg))
    reader = Reader("reader")
    with Harness([Filler("filler"), reader], wires=["filler/out -> reader/inp"], keep=False) as h:
        h.run(until="5ms")
    assert calls == []  # nobody needed bytes: no recorder, no Zenoh, a plain message
    # ... and the producer refilling its list did not change what the consumer had been handed
    assert reader.seen == [[0.0, -0.0], [1.0, -1.0], [2.0, -2.0], [3.0, -3.0]]


def test_a_port_nobody_takes_gets_no_sink():
    f = Filler("filler")
    with Harness([f], keep=False) as h:
        h.run(until="3ms")
        assert f.out.seq == 3 and f.out._sink is None  # counted, never built into a sample
    with Harness([Filler("f2")]) as h:  # a tap (the harness keeping samples) takes them
        h.run(until="3ms")
        assert len(h.published("out")) == 3


def test_a_value_that_is_no_number_fails_whether_anyone_takes_it_or_not():
    """Nobody taking a Scalar port's samples skips building them, not checking them: a value that is no
    number fails as on a wired port (and is not counted); an int is made a float and counted."""

    class Counter(Node):
        def setup(self):
            self.out = self.output("out")

        def step(self, t_ns):
            self.out.publish(value=int(t_ns // MS))

    c = Counter("c")
    with Harness([c], keep=False) as h:
        h.run(until="3ms")
        assert c.out._sink is None and c.out.seq == 3
        with pytest.raises((TypeError, ValueError)):
            c.out.publish(value="fast")
        assert c.out.seq == 3


# -- the same thing in every layout --------------------------------------------------------------------

class Sloppy(Node):
    """Publishes what a careless producer would: ints where floats belong, NaN, infinity, records."""

    def setup(self):
        self.vec = self.output("vec", Vector)
        self.rec = self.output("rec", Record)
        self.n = 0

    def step(self, t_ns):
        self.n += 1
        bad = [math.nan, math.inf, -math.inf, 7][self.n % 4]
        self.vec.publish(values=[self.n, 0.5, bad], names=["n", "half", "bad"])
        self.rec.publish(fields={"n": self.n, "x": self.n / 3, "s": "ok", "y": bad})


class Echo(Node):
    """Says exactly what it was handed, types included."""

    def setup(self):
        self.vec = self.input("vec", Vector)
        self.rec = self.input("rec", Record)
        self.said = self.output("said", Log)

    def step(self, t_ns):
        for port in (self.vec, self.rec):
            for _, msg in port.samples:
                fields = msgspec.structs.asdict(msg)
                self.said.publish(level="info", text=repr([(k, type(v).__name__, repr(v)) for k, v in fields.items()]))


LAYOUTS = """\
name: lean_layouts
duration: 12ms
rig:
  nodes:
    - {name: src, type: "tests.test_lean_path:Sloppy", period: 1ms}
    - {name: echo, type: "tests.test_lean_path:Echo", period: 1ms}
wiring:
  - src/vec -> echo/vec
  - src/rec -> echo/rec
"""


def test_every_message_type_reaches_consumers_alike_in_one_process_and_in_many(write_scenario, tmp_path):
    path = write_scenario(LAYOUTS)
    a = run(load(path), layout="inproc", out_dir=str(tmp_path / "a"))
    b = run(load(path), layout="procs", out_dir=str(tmp_path / "b"))
    assert a.exit_code == b.exit_code == PASSED, (a.error, b.error)
    said = b"".join(payload for _, _, payload in read_samples(a.recording)["echo/said"])
    assert b"[3.0, 0.5, 7.0]" in said and b"[1.0, 0.5, nan]" in said  # ints made floats, inf a NaN, as JSON does
    assert (tmp_path / "a/recording.mcap").read_bytes() == (tmp_path / "b/recording.mcap").read_bytes()


# -- the recorder ----------------------------------------------------------------------------------------

def _samples(n_ms: int):
    out = []
    for k in range(n_ms):
        for topic in ("b/y", "a/x"):
            out.append((topic, Header(k * MS, k + 1, topic[0]), codec.encode(Scalar(value=k / 7))))
    return out


def test_the_recorder_writes_a_chunk_once_it_is_complete(tmp_path):
    rec = Recorder(str(tmp_path / "r.mcap"))
    for topic, header, payload in _samples(150):
        rec.add(topic, "hil.Scalar", header, payload)
        if header.t_ns == 0 and topic == "a/x":
            rec.flush(0)  # the first chunk ends after the first instant
            assert rec.count == 2
    rec.flush(CHUNK_NS - 2)
    assert rec.count == 2  # the chunk [1 ns, 100 ms) may still get samples: nothing written
    rec.flush(CHUNK_NS - 1)
    assert rec.count == 200  # complete: written, sorted, ended
    rec.close()
    assert rec.count == 300


def test_in_real_time_the_recorder_writes_what_is_complete_at_every_flush(tmp_path):
    rec = Recorder(str(tmp_path / "r.mcap"))
    rec.steady = True
    for topic, header, payload in _samples(10):
        rec.add(topic, "hil.Scalar", header, payload)
        if topic == "a/x":
            rec.flush(header.t_ns)
            assert rec.count == 2 * (header.t_ns // MS + 1)  # nothing waits for the chunk's end
    rec.close()


@pytest.mark.parametrize("steady", [False, True])
@pytest.mark.parametrize("every", [None, 1, 7, 333])
def test_the_file_does_not_depend_on_when_it_is_flushed_or_the_order_samples_came(tmp_path, every, steady):
    ref = tmp_path / "ref.mcap"
    rec = Recorder(str(ref))
    for topic, header, payload in _samples(250):
        rec.add(topic, "hil.Scalar", header, payload)
    rec.close()
    path = tmp_path / f"every{every}.mcap"
    rec = Recorder(str(path))
    rec.steady = steady  # (real time: what is complete is written at every flush)
    samples = _samples(250)
    for k in range(0, len(samples), 20):  # each batch of 10 ms in reverse, as other processes might deliver
        for topic, header, payload in reversed(samples[k:k + 20]):
            rec.add(topic, "hil.Scalar", header, payload)
        if every is not None and (k // 20) % every == 0:
            rec.flush(samples[k + 19][1].t_ns if k + 19 < len(samples) else None)
    rec.close()
    assert path.read_bytes() == ref.read_bytes()
    assert [s[0] for s in read_samples(str(path))["a/x"]] == [k * MS for k in range(250)]


def test_publish_value_publishes_what_publish_value_keyword_does():
    """``publish_value(x)`` is ``publish(value=x)`` without the keyword dict: the same samples, sequence and
    conversion to float; on a port of another schema it takes the general path (and its errors)."""

    class Both(Node):
        def setup(self):
            self.a, self.b = self.output("a"), self.output("b")
            self.log_out = self.output("logs", Log)

        def step(self, t_ns):
            k = int(t_ns // MS)
            self.a.publish(value=k)
            self.b.publish_value(k)

    node = Both("both")
    with Harness([node]) as h:
        h.run(until="3ms")
        assert h.published("a") == h.published("b") == [(k * MS, Scalar(value=float(k))) for k in range(3)]
        assert all(type(m.value) is float for _, m in h.published("b"))
        assert node.a.seq == node.b.seq == 3
        with pytest.raises(TypeError, match="value"):
            node.log_out.publish_value(1.0)  # a Log has no ``value``: the schema says so
