"""CAN FD through the bridge and the emulated bus (a DBC message of 64 bytes with VFrameFormat and
CANFD_BRS), and the logs a port writes -- candump .log, Vector .asc and .blf -- read back by python-can's
LogReader and decoded by cantools (its candump log parser too), FD frames and error frames included."""

import can
import cantools
import pytest

from hil.drivers.can.bridge import CanBridge
from hil.node import NodeContext
from hil.testing import Harness

FD_DBC = """\
VERSION ""
NS_ :
BS_:
BU_: Sensor Host
BO_ 1280 Wrench: 64 Sensor
 SG_ Fx : 0|32@1- (0.001,0) [-1000|1000] "N" Host
 SG_ Seq : 32|16@1+ (1,0) [0|65535] "" Host
 SG_ Tail : 496|16@1+ (1,0) [0|65535] "" Host
BO_ 1281 Status: 8 Sensor
 SG_ Code : 0|8@1+ (1,0) [0|255] "" Host
BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","StandardCAN_FD","ExtendedCAN_FD";
BA_DEF_ BO_ "CANFD_BRS" ENUM "0","1";
BA_DEF_DEF_ "VFrameFormat" "StandardCAN";
BA_DEF_DEF_ "CANFD_BRS" "1";
BA_ "VFrameFormat" BO_ 1280 14;
"""
STEPS = 20


@pytest.fixture(scope="module")
def fd_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fd")
    (tmp / "ft.dbc").write_text(FD_DBC)
    dbc = str(tmp / "ft.dbc")
    tx = CanBridge("tx", CanBridge.Params(device="can0", dbc=dbc, node="Sensor", stats_period="5ms"),
                   NodeContext("tx", out_dir=str(tmp), base_dir=str(tmp)))
    rx = CanBridge("rx", CanBridge.Params(device="can0", dbc=dbc, node="Host", stats_period="5ms"),
                   NodeContext("rx", out_dir=str(tmp), base_dir=str(tmp)))
    device = {"can": "emulated", "fd": True, "bitrate": 1_000_000, "data_bitrate": 5_000_000,
              "logs": ["log", "asc", "blf"],
              "faults": [{"kind": "bit_errors", "rate": 1.0, "node": "tx", "at": "5ms", "until": "5.05ms"}]}
    with Harness([tx, rx], devices={"can0": device}, periods={"tx": "1ms", "rx": "1ms"}) as h:
        h.feed("tx/Wrench.Fx", -12.345, at=0)
        h.feed("tx/Wrench.Seq", 7, at=0)
        h.feed("tx/Wrench.Tail", 65535, at=0)
        h.feed("tx/Status.Code", 3, at=0)
        h.run(until=STEPS * 1_000_000)
        fx = h.values("rx/Wrench.Fx")
        stats = [m for _, m in h.published("rx/stats")]
    return tmp, cantools.database.load_file(dbc), fx, stats, rx


def test_fd_messages_go_through_the_bridge_with_brs(fd_run):
    _, _, fx, stats, rx = fd_run
    assert len(fx) >= STEPS - 3 and all(v == pytest.approx(-12.345) for v in fx)
    assert rx.stats["wrong_length"] == 0 and rx.stats["decode_error"] == 0
    last = stats[-1]
    assert last.fields["fd_frames"] > 0 and last.fields["bus_errors"] >= 1
    assert 0 < last.fields["bus_load"] < 0.5  # an FD frame of 64 bytes at 5 Mbit/s and a classic one per ms


@pytest.mark.parametrize("suffix", ["log", "asc", "blf"])
def test_logs_open_in_python_can_and_decode_with_cantools(fd_run, suffix):
    tmp, db, _, _, _ = fd_run
    frames = list(can.LogReader(str(tmp / "can" / f"can0.rx.{suffix}")))
    errors_ = [m for m in frames if m.is_error_frame]
    wrench = [m for m in frames if not m.is_error_frame and m.arbitration_id == 1280]
    status = [m for m in frames if not m.is_error_frame and m.arbitration_id == 1281]
    assert errors_, "the bit errors of the fault are in the log as error frames"
    assert len(wrench) >= STEPS - 3 and len(status) >= STEPS - 3
    assert all(m.is_fd and m.bitrate_switch and len(m.data) == 64 for m in wrench)
    assert not any(m.is_fd for m in status)
    decoded = db.decode_message(1280, bytes(wrench[0].data))
    assert decoded["Fx"] == pytest.approx(-12.345) and decoded["Seq"] == 7 and decoded["Tail"] == 65535
    assert db.decode_message(1281, bytes(status[0].data)) == {"Code": 3}
    stamps = [m.timestamp for m in frames]
    assert stamps == sorted(stamps)


def test_the_candump_log_parses_with_cantools_logreader(fd_run):
    tmp, db, _, _, _ = fd_run
    with open(tmp / "can" / "can0.rx.log") as f:
        parsed = [frame for _, frame in cantools.logreader.Parser(f).iterlines() if frame is not None]
    wrench = [fr for fr in parsed if fr.frame_id == 1280]
    assert wrench and all(len(fr.data) == 64 for fr in wrench)
    assert db.decode_message(wrench[0].frame_id, wrench[0].data)["Fx"] == pytest.approx(-12.345)


FD_SCENARIO = """\
name: fd_bridges
seed: 3
duration: 0.06s
rig:
  devices:
    can0: {can: emulated, fd: true, bitrate: 1000000, data_bitrate: 5000000,
           faults: [{kind: bit_errors, rate: 2.0e-3}]}
  nodes:
    - {name: tx, type: can.bridge, period: 1ms, params: {device: can0, dbc: ft.dbc, node: Sensor, stats_period: 10ms}}
    - {name: rx, type: can.bridge, period: 1ms, params: {device: can0, dbc: ft.dbc, node: Host, stats_period: 10ms}}
wiring:
  - timeline/fx -> tx/Wrench.Fx
  - timeline/seq -> tx/Wrench.Seq
  - timeline/tail -> tx/Wrench.Tail
  - timeline/code -> tx/Status.Code
signals:
  fx: {initial: -12.345, unit: N}
  seq: {initial: 7}
  tail: {initial: 65535}
  code: {initial: 3}
timeline:
  - {at: 20ms, ramp: {fx: 100}, over: 20ms}
checks:
  - {name: the force arrives, kind: within, signal: rx/Wrench.Fx, target: 100, tolerance: 0.01, by: 45ms}
"""


def test_fd_frames_through_bridges_are_identical_in_both_layouts(tmp_path):
    """64-byte FD frames with BRS on a 1/5 Mbit/s bus with bit errors: one process (python-can's virtual bus)
    and one process a node (hil_udp_multicast) give the same recording and the same candump log."""
    from hil.runner import PASSED, run
    from hil.scenario import load

    (tmp_path / "ft.dbc").write_text(FD_DBC)
    (tmp_path / "fd.yaml").write_text(FD_SCENARIO)
    a = run(load(str(tmp_path / "fd.yaml")), out_dir=str(tmp_path / "a"))
    b = run(load(str(tmp_path / "fd.yaml")), layout="procs", out_dir=str(tmp_path / "b"))
    assert a.exit_code == PASSED and b.exit_code == PASSED, (a.error, b.error, [r.message for r in a.results])
    assert a.devices["can0.rx"]["counters"]["fd_frames"] > 40 and a.devices["can0.rx"]["counters"]["bus_errors"] > 0
    assert (tmp_path / "a" / "recording.mcap").read_bytes() == (tmp_path / "b" / "recording.mcap").read_bytes()
    assert (tmp_path / "a" / "can" / "can0.rx.log").read_bytes() == (tmp_path / "b" / "can" / "can0.rx.log").read_bytes()


def test_logs_none_writes_no_log_and_changes_nothing_else(tmp_path):
    """`logs: []` (a large sweep need not keep every point's traffic): no log file of any format, and the
    run's recording is the default run's, bit for bit."""
    from hil.record.reader import read_samples
    from hil.runner import run
    from hil.scenario import load
    from tests.conftest import ROOT

    slice_ = ROOT / "scenarios" / "motor_speed_pid.yaml"
    short = ["duration=0.2s", "checks=[]"]
    a = run(load(slice_, overrides=short), out_dir=str(tmp_path / "default"))
    b = run(load(slice_, overrides=short + ["rig.devices.can0.logs=[]"]), out_dir=str(tmp_path / "none"))
    assert a.exit_code == b.exit_code == 0
    assert sorted(p.name for p in (tmp_path / "default" / "can").iterdir() if p.suffix == ".log")
    assert not [p for p in (tmp_path / "none").rglob("*") if p.suffix in (".log", ".asc", ".blf") and "can" in p.parts]
    sa, sb = read_samples(a.recording), read_samples(b.recording)
    assert sa.keys() == sb.keys() and all(sa[k] == sb[k] for k in sa)


def test_error_frames_keep_their_class_and_data_in_the_candump_log(tmp_path):
    """A bus error, error-passive, bus-off and restarted, as a SocketCAN controller reports them: the .log
    has each as candump writes it (CAN_ERR_FLAG | class bits # 8 data bytes; python-can's writer put every one
    down as 20000080#, a bus error), the .blf reads back exactly, the .asc has an ErrorFrame line each."""
    import shutil
    import subprocess

    from hil.drivers.can import errors
    from hil.drivers.can.logs import open_logs

    fc = errors.FaultConfinement()
    fc.tec, fc.rec = 136, 3
    frames = [errors.bus_error_frame(1_000_000, fc, transmitting=True),
              errors.state_frame(2_000_000, errors.ERROR_PASSIVE, fc),
              errors.state_frame(3_000_000, errors.BUS_OFF, fc),
              errors.state_frame(4_000_000, errors.ERROR_ACTIVE, fc, recovered=True)]
    writers = open_logs(str(tmp_path / "can0.x.log"), ("log", "asc", "blf"), "can0")
    for m in frames:
        for w in writers:
            w.on_message_received(m)
    for w in writers:
        w.stop()
    lines = (tmp_path / "can0.x.log").read_text().splitlines()
    want = [f"({m.timestamp:f}) can0 {0x20000000 | m.arbitration_id:08X}#{bytes(m.data).hex().upper()}" for m in frames]
    assert lines == want, lines
    assert lines[2] == "(0.003000) can0 20000240#0000000000008803"  # bus-off, TEC 136, REC 3
    back = list(can.LogReader(str(tmp_path / "can0.x.blf")))
    assert [(m.is_error_frame, m.arbitration_id, bytes(m.data)) for m in back] == [
        (True, m.arbitration_id, bytes(m.data)) for m in frames]
    assert sum("ErrorFrame" in line for line in (tmp_path / "can0.x.asc").read_text().splitlines()) == 4
    if shutil.which("log2asc") is None:
        pytest.skip("can-utils' log2asc is not installed (apt-get install can-utils; .ci/run installs it)")
    out = subprocess.run(["log2asc", "-I", str(tmp_path / "can0.x.log"), "can0"], capture_output=True, text=True,
                         check=True).stdout
    assert out.count("ErrorFrame") == 4, out


def test_the_candump_writer_writes_python_cans_lines(tmp_path):
    """``CandumpLogWriter`` formats classic data frames itself (every frame of a run): the same lines as python-can's
    ``CanutilsLogWriter`` for data frames standard and extended, sent and received, times going back, and the
    frames it leaves to python-can (remote, FD, a numbered or missing channel, no timestamp)."""
    import random

    from can.io.canutils import CanutilsLogWriter

    from hil.drivers.can.frame import as_frame
    from hil.drivers.can.logs import CandumpLogWriter

    rng = random.Random(7)
    frames = []
    for k in range(400):
        ext = rng.random() < 0.3
        fd = rng.random() < 0.1
        remote = not fd and rng.random() < 0.05
        n = rng.choice([0, 1, 4, 8] + ([12, 64] if fd else []))
        channel = rng.choice(["can0", "can0", "can0", "3", 2, None])
        stamp = rng.choice([k * 1e-3, k * 1e-3, 0.5 - k * 1e-3, 946684800 + k * 1e-3, 946684800 + rng.random() * 1e4,
                            None]) if k else 0.25
        frames.append(can.Message(timestamp=stamp, arbitration_id=rng.getrandbits(29 if ext else 11),
                                  is_extended_id=ext, is_remote_frame=remote, is_fd=fd, channel=channel,
                                  is_rx=rng.random() < 0.5, dlc=n, data=None if remote else rng.randbytes(n),
                                  bitrate_switch=fd and rng.random() < 0.5, check=False))
    for name, cls, convert in (("ours.log", CandumpLogWriter, None), ("frames.log", CandumpLogWriter, as_frame),
                               ("theirs.log", CanutilsLogWriter, None)):
        w = cls(str(tmp_path / name), channel="vcan0")
        for f in frames:  # (a port logs hil's Frames, a node's own can.Message when it sends one)
            w.on_message_received(f if convert is None else convert(f))
        w.stop()
    ours, frames_log, theirs = ((tmp_path / n).read_text() for n in ("ours.log", "frames.log", "theirs.log"))
    assert ours.count("\n") == len(frames) and ours == theirs and frames_log == theirs


def test_the_candump_time_is_pythons_float_formatting():
    """``candump_time`` makes a log line's time from integers: the same text as ``f"{t:f}"`` for times at hil's log
    epoch and far from it, including the halfway cases (a double's exact value ending in 5 at the 7th decimal,
    which both round to even), and outside the range where it does arithmetic."""
    import random

    from hil.drivers.can.logs import candump_time
    from hil.drivers.can.port import LOG_EPOCH

    rng = random.Random(3)
    times = [LOG_EPOCH + rng.randrange(10**13) / 1e9 for _ in range(20000)]  # ns steps, as a port logs them
    times += [LOG_EPOCH + rng.random() * 1e8 for _ in range(5000)]
    times += [LOG_EPOCH + k / 128 for k in range(512)]  # exact ties at 6 decimals (k odd), both ways to even
    times += [2.0**29, 2.0**30 - 2.0**-23, 2.0**30, 0.0, 1.5, 0.0000005, 1e-7, -3.25, 1e300, float("nan")]
    assert [candump_time(t) for t in times] == [f"{t:f}" for t in times]
