"""The column store the checks read: only the signals asked for, compact, bounded in memory however long the
run (full blocks spill to unlinked files in the run folder), and the same series as the recording read back."""

import os
from functools import partial

import msgspec
import numpy as np
import pytest

from hil.checks import ColumnStore, evaluate
from hil.checks.store import SPILL_BLOCK
from hil.record import Recorder, RecordingSignals
from hil.bus.header import Header
from hil.bus.schemas import Scalar


def scalar(v):
    return msgspec.json.encode({"value": v})


def test_keeps_only_the_asked_signals_and_resolves_dotted_ports():
    store = ColumnStore(["pid/u", "bridge/EncoderFeedback.Count", "s/stats.fields.sent"], 10)
    assert store.wants("pid/u") and store.wants("bridge/EncoderFeedback.Count") and store.wants("s/stats")
    assert not store.wants("motor/omega")
    for k in range(3):
        store.add("pid/u", k, scalar(k * 0.5))
        store.add("bridge/EncoderFeedback.Count", k, scalar(float(k)))
        store.add("s/stats", k, msgspec.json.encode({"fields": {"sent": k * 2}}))
    t, v = store.series("pid/u")
    assert t.dtype == np.int64 and v.dtype == np.float64
    assert t.tolist() == [0, 1, 2] and v.tolist() == [0.0, 0.5, 1.0]
    assert store.series("bridge/EncoderFeedback.Count")[1].tolist() == [0.0, 1.0, 2.0]
    assert store.series("s/stats.fields.sent")[1].tolist() == [0.0, 2.0, 4.0]
    with pytest.raises(KeyError, match="not kept"):
        store.series("motor/omega")


def test_missing_and_non_numeric_signals_are_clear_errors():
    store = ColumnStore(["pid/uu", "pid/u.name"], 10)
    store.wants("pid/u")
    store.add("pid/u", 0, msgspec.json.encode({"value": 1.0, "name": "x"}))
    with pytest.raises(KeyError, match="near matches: pid/u.value"):
        store.series("pid/uu")
    with pytest.raises(KeyError, match="no numeric field 'name'"):
        store.series("pid/u.name")


def test_null_is_nan():
    store = ColumnStore(["a/x"]).feed([("a/x", 0, b'{"value":null}'), ("a/x", 1, scalar(2.0))])
    v = store.series("a/x")[1]
    assert np.isnan(v[0]) and v[1] == 2.0


def test_memory_is_bounded_by_spilling_to_the_run_folder(tmp_path):
    n = 3 * SPILL_BLOCK + 17
    store = ColumnStore(["a/x"], n, spill_dir=str(tmp_path))
    assert store.wants("a/x")
    column = store._columns["a/x.value"]
    held = 0
    for k in range(n):
        store.add("a/x", k * 1000, scalar(k * 0.25))
        held = max(held, len(column.tail) // 2 + sum(len(t) for t, _ in column._kept[1]))
    assert held <= SPILL_BLOCK  # never more than one block in memory
    assert os.listdir(tmp_path) == []  # the spill files are unlinked: nothing is left behind
    t, v = store.series("a/x")
    assert isinstance(t, np.memmap) and len(t) == n
    assert np.array_equal(t, np.arange(n, dtype=np.int64) * 1000)
    assert np.array_equal(v, np.arange(n) * 0.25)


def test_recorder_tap_gives_the_series_the_file_reads_back(tmp_path):
    path = str(tmp_path / "r.mcap")
    store = ColumnStore(["n/y", "n/z"], spill_dir=str(tmp_path))
    rec = Recorder(path, tap=store)
    for k in range(SPILL_BLOCK + 500):
        rec.add("n/y", "hil.Scalar", Header(k * 1_000_000, k + 1, "n"), scalar(float(np.sin(k / 100))))
        rec.add("n/other", "hil.Scalar", Header(k * 1_000_000, k + 1, "n"), scalar(1.0))
        if k % 1000 == 0:
            rec.flush()
    rec.close()
    back = RecordingSignals.from_file(path)
    for ref in ("n/y",):
        assert np.array_equal(store.series(ref)[0], back.series(ref)[0])
        assert np.array_equal(store.series(ref)[1], back.series(ref)[1])
    assert store._wanted == {"n/y": True, "n/other": False}
    # the checks read it like any store
    from hil.checks import Bounds

    [result] = evaluate([Bounds(signal="n/y", min=-1.0, max=1.0)], store)
    assert result.passed, result.message


def _series_or_error(store, ref):
    try:
        t, v = store.series(ref)
    except KeyError as exc:
        return str(exc)
    return t.tolist(), [repr(x) for x in v.tolist()]  # (repr: NaN equals NaN)


def test_a_topics_bound_adder_keeps_the_same_columns_as_add():
    """``adder(topic)`` (a decoder of just the columns' fields) fills the same columns, values and errors as
    ``add`` for every kind of payload: ints, floats, null, bools and numeric strings (the general way decides
    those), extra fields, several fields of one topic, a nested path, a field missing or not a number (an
    error), a non-object, and a longer topic offered later that takes a column from a shorter one."""
    streams = {
        "a/x": [b'{"value": 1}', b'{"value": 2.5, "other": "x"}', b'{"value": null}', b'{"value": true}',
                b'{"value": "3.25"}', b'{"value": 12345678901234567891}', b'{"value": -0.0}', b'{"value": 1e300}'],
        "b/p": [b'{"u": 1, "w": -0.5}', b'{"u": "7", "w": 2}', b'{"w": null, "u": false}'],
        "c/q": [b'{"deep": {"er": 4}}', b'{"deep": {"er": null}}'],
        "d/r": [b'{"value": 1}', b'{"other": 2}', b'{"value": 3}'],  # (a missing field: an error)
        "e/s": [b'{"value": 1}', b'[1, 2]'],
        "f/t": [b'{"n": 1}', b'{"n": "x"}'],
        "g/h": [b'{"i": 8, "value": 9}'], "g/h.i": [b'{"value": 10}'],
    }
    refs = ["a/x", "b/p.u", "b/p.w", "c/q.deep.er", "d/r", "e/s", "f/t.n", "g/h.i"]
    stores = []
    for bound in (False, True):
        store = ColumnStore(refs)
        adds = {topic: store.adder(topic) if bound else partial(store.add, topic)
                for topic in streams if store.wants(topic)}
        for topic, add in adds.items():
            for k, payload in enumerate(streams[topic] * 2):
                add(k, payload)
        stores.append(store)
    assert adds["a/x"].__name__ == "add_one" and adds["b/p"].__name__ == "add_fields"  # (the bound ones ran)
    assert _series_or_error(stores[0], "a/x")[1][2] == "nan" and "no numeric field" in _series_or_error(stores[0], "d/r")
    for ref in refs:
        assert _series_or_error(stores[1], ref) == _series_or_error(stores[0], ref), ref


def test_a_scalars_value_adder_keeps_what_its_payloads_decode_to(tmp_path):
    """``value_adder(topic)`` (fed a Scalar's value where it is published, with its payload) fills the same
    column as decoding the payloads: finite floats, -0.0, NaN and the infinities (JSON null: NaN), and values
    that are no float (an int, a bool: the payload's way decides), across a spill; None where the topic's
    column is not its one field ``value``."""
    values = [1.5, -0.0, float("nan"), float("inf"), -float("inf"), 1e300, 5e-324, 3, True, 2.0 ** 0.5]
    samples = [(k * 1000, v, msgspec.json.encode(Scalar(value=v))) for k, v in enumerate(values * 40)]
    import hil.checks.store as store_module

    stores = []
    for by_value in (False, True):
        store_module.SPILL_BLOCK, was = 64, store_module.SPILL_BLOCK  # (several spills and tails)
        try:
            store = ColumnStore(["a/x", "b/p.u"], spill_dir=str(tmp_path))
            assert store.wants("a/x") and store.wants("b/p")
            assert store.value_adder("b/p") is None and store.value_adder("a/x", "other") is None
            add_value, add = store.value_adder("a/x"), store.adder("a/x")
            for t_ns, value, payload in samples:
                add_value(t_ns, value, payload) if by_value else add(t_ns, payload)
            stores.append(_series_or_error(store, "a/x"))
        finally:
            store_module.SPILL_BLOCK = was
    assert stores[1] == stores[0]
    assert stores[0][1][:5] == ["1.5", "-0.0", "nan", "nan", "nan"] and len(stores[0][0]) == len(samples)


def _pure_store_module():
    """hil/checks/store.py as Python (a compiled checkout imports the extension, which runs no bytecode)."""
    import importlib.util
    import hil.checks.store as imported

    path = os.path.splitext(imported.__file__)[0].split(".cpython-")[0] + ".py"
    spec = importlib.util.spec_from_file_location("hil.checks._store_as_python", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("way", ["add", "adder", "value_adder"])
def test_ctrl_c_at_any_bytecode_leaves_every_time_with_its_own_value(tmp_path, way, monkeypatch):
    """KeyboardInterrupt raised at each bytecode in turn of the store's code (as Ctrl-C lands in the pure path),
    the samples after it still added (a run's nodes publish as they stop), across tails and spills: the series
    keeps times and values paired, increasing, none repeated, and loses at most one tail."""
    import sys

    store_module = _pure_store_module()
    monkeypatch.setattr(store_module, "TAIL", 4)
    monkeypatch.setattr(store_module, "SPILL_BLOCK", 8)
    n = 21
    samples = [(k * 1000, k * 0.25, msgspec.json.encode(Scalar(value=k * 0.25))) for k in range(n)]
    code = store_module.__file__

    def feed(stop_at):
        store = store_module.ColumnStore(["a/x"], spill_dir=str(tmp_path))
        assert store.wants("a/x")
        add = {"add": partial(store.add, "a/x"), "adder": store.adder("a/x")}.get(way)
        add_value = store.value_adder("a/x")
        count, fired = [0], [False]

        def trace(frame, event, arg):
            if frame.f_code.co_filename != code:
                return None
            frame.f_trace_opcodes = True
            if event == "opcode":
                count[0] += 1
                if count[0] == stop_at:
                    fired[0] = True
                    raise KeyboardInterrupt
            return trace

        sys.settrace(trace)
        try:
            for t_ns, value, payload in samples:
                try:
                    add_value(t_ns, value, payload) if add is None else add(t_ns, payload)
                except KeyboardInterrupt:
                    pass
        finally:
            sys.settrace(None)
        return store.series("a/x"), fired[0], count[0]

    (t, v), _, opcodes = feed(0)
    assert t.tolist() == [s[0] for s in samples] and v.tolist() == [s[1] for s in samples]
    for stop_at in range(1, opcodes + 1):
        (t, v), fired, _ = feed(stop_at)
        assert fired and len(t) == len(v), stop_at
        assert np.all(np.diff(t) > 0), stop_at
        assert np.array_equal(v, t / 1000 * 0.25), stop_at
        assert len(t) >= n - store_module.TAIL, stop_at
