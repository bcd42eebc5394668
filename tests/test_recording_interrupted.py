"""Ctrl-C in the middle of recording: in the pure-Python path KeyboardInterrupt can land between any two
bytecodes of the recorder and its MCAP writer, and the run still closes the file. Whatever bytecode it lands
on, the closed file is a valid MCAP (indexed and streamed, every CRC checked) whose messages are those of the
uninterrupted file less some, none repeated, in canonical order; and closing never loops (it once did)."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# (Its own process with HIL_PURE_PYTHON=1: a compiled checkout's writer runs no bytecode to land on.)
SWEEP = textwrap.dedent("""
    import faulthandler, json, os, sys, tempfile
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    import hil.record.mcapwriter as mcapwriter
    import hil.record.writer as writer
    from hil.bus import codec
    from hil.bus.header import Header
    from hil.bus.schemas import Scalar
    from hil.record import Recorder, iter_messages

    assert not mcapwriter.COMPILED
    MS = 1_000_000
    CODE = {writer.__file__, mcapwriter.__file__}
    samples = [(topic, Header(k * MS, k + 1, topic[0]), codec.encode(Scalar(value=k / 7)))
               for k in range(0, 30, 3) for topic in ("b/y", "a/x")]

    def record(path, stop_at):
        # chunk_size: several chunks, some ended by size; the flushes as a run's steps make them
        rec, count = Recorder(path, chunk_size=600), [0]

        def trace(frame, event, arg):
            if frame.f_code.co_filename not in CODE:
                return None
            frame.f_trace_opcodes = True
            if event == "opcode":
                count[0] += 1
                if count[0] == stop_at:
                    raise KeyboardInterrupt
            return trace

        sys.settrace(trace)
        try:
            for j, (topic, header, payload) in enumerate(samples):
                try:  # (the samples after the interrupt still come: a run's nodes publish as they stop)
                    rec.add(topic, "hil.Scalar", header, payload)
                    if topic == "a/x" and j % 10 == 1:
                        rec.flush(header.t_ns)
                except KeyboardInterrupt:
                    pass
        finally:
            sys.settrace(None)
        rec.close()
        return count[0]

    def problems(path, wanted):
        got = [(topic, t, data) for topic, _, t, _, data in iter_messages(path)]
        out = [name for name, bad in (("repeated", len(set(got)) != len(got)), ("foreign", not set(got) <= wanted),
                                      ("order", [(t, p) for p, t, _ in got] != sorted((t, p) for p, t, _ in got)))
               if bad]
        try:
            with open(path, "rb") as f:
                indexed = sorted((c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages())
            with open(path, "rb") as f:
                list(StreamReader(f, validate_crcs=True).records)
            if indexed != sorted(got):
                out.append("the index and the records differ")
        except Exception as exc:
            out.append(f"{type(exc).__name__}: {exc}"[:120])
        return out

    folder = tempfile.mkdtemp()
    opcodes = record(folder + "/ref.mcap", 0)
    wanted = {(topic, t, data) for topic, _, t, _, data in iter_messages(folder + "/ref.mcap")}
    bad = {}
    for stop_at in range(1, opcodes + 1):
        path = f"{folder}/{stop_at}.mcap"
        faulthandler.dump_traceback_later(20, exit=True)  # (a close that loops: the traceback, not a hang)
        record(path, stop_at)
        faulthandler.cancel_dump_traceback_later()
        for problem in problems(path, wanted):
            bad.setdefault(problem, []).append(stop_at)
        os.remove(path)
    print(json.dumps({"opcodes": opcodes, "messages": len(wanted), "bad": bad}))
""")


def test_ctrl_c_at_any_bytecode_of_the_recorder_leaves_a_valid_file_of_the_messages_before_and_after():
    env = {"PATH": str(Path(sys.executable).parent), "HIL_PURE_PYTHON": "1"}
    res = subprocess.run([sys.executable, "-c", SWEEP], cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=540)
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["messages"] == 20 and out["opcodes"] > 1000, out  # (the sweep covers something)
    assert out["bad"] == {}, out
