"""The column store the checks read: only the signals asked for, compact, bounded in memory however long the
run (full blocks spill to unlinked files in the run folder), and the same series as the recording read back."""

import os

import msgspec
import numpy as np
import pytest

from hil.checks import ColumnStore, evaluate
from hil.checks.store import SPILL_BLOCK
from hil.record import Recorder, RecordingSignals
from hil.bus.header import Header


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
        held = max(held, len(column.t))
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
