"""The emulated SLCAN adapter (``can.slcan_adapter``) on one end of a pseudo-terminal pair, its CAN side an
emulated hil bus: the LAWICEL protocol byte for byte from a raw tty, python-can's own ``slcan`` interface as
its client, an ECU on the bus behind it (a python-can ``virtual`` bus on the device's channel), bad commands
answered with BELL and counted, a bit rate that does not match the bus, a host that does not read, a line that
hangs up. The adapter runs on hil's engine (the public test harness, real-time context) in a thread of its
own, as it would beside its client; every wait is bounded."""

from __future__ import annotations

import os
import threading
import time
import tty

import can
import pytest

from hil.devices import read_counters
from hil.drivers.can.slcan_adapter import SlcanAdapter, sja1000_bitrate
from hil.node import NodeError
from hil.testing import Harness
from tests.conftest import ROOT, hil_cli, real_time_run
from tests.motor_loop import check_motor_loop, loop_closed
from tests.ptys import PtyPair

RUN = 0


class Rig:
    """The adapter on ``pair.a`` (its CAN side on an emulated 500 kbit/s bus), stepped every 0.5 ms in a
    thread; ``ecu`` is a python-can bus on the same channel, playing a device behind the adapter."""

    def __init__(self, pair: PtyPair, bitrate: int = 500_000, **params):
        global RUN
        RUN += 1
        self.node = SlcanAdapter("adapter", SlcanAdapter.Params(device="bus", serve=pair.a, **params))
        self.h = Harness(self.node, devices={"bus": {"can": "emulated", "bitrate": bitrate}},
                         run_id=f"slcan-{os.getpid()}-{RUN}", periods={"adapter": "1ms"}, sync=False).start()
        self.ecu = can.Bus(interface="virtual", channel=self.node.port.config["channel"])
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                with self._lock:
                    self.h.run(until=self.h.now_ns + 1_000_000)  # one step (1 ms of its time)
                time.sleep(0.0005)
        except BaseException as exc:  # the test reads it (a hang-up is expected in one test)
            self.error = exc

    @property
    def stats(self) -> dict[str, int]:
        with self._lock:
            return dict(self.node.stats)

    def ecu_frames(self, n: int, timeout: float = 3.0) -> list[can.Message]:
        out, deadline = [], time.monotonic() + timeout
        while len(out) < n and time.monotonic() < deadline:
            m = self.ecu.recv(0.05)
            if m is not None:
                out.append(m)
        return out

    def close(self) -> None:
        self._stop.set()
        self.thread.join(10)
        self.h.close()
        self.ecu.shutdown()


class Host:
    """The other end of the line as a raw tty: write commands, read what the adapter answers."""

    def __init__(self, path: str):
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.fd)
        self.buf = b""

    def send(self, data: bytes) -> None:
        os.write(self.fd, data)

    def read_until(self, n_answers: int, timeout: float = 3.0) -> list[bytes]:
        """``n_answers`` answers (each ending with CR or BELL), in order."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            answers = _split(self.buf)
            if len(answers) >= n_answers:
                break
            try:
                self.buf += os.read(self.fd, 4096)
            except BlockingIOError:
                time.sleep(0.002)
        answers = _split(self.buf)
        taken = answers[:n_answers]
        self.buf = self.buf[sum(len(a) for a in taken):]
        return taken

    def ask(self, cmd: bytes) -> bytes:
        self.send(cmd + b"\r")
        got = self.read_until(1)
        assert got, f"no answer to {cmd!r}"
        return got[0]

    def close(self) -> None:
        os.close(self.fd)


def _split(buf: bytes) -> list[bytes]:
    out, start = [], 0
    for i, c in enumerate(buf):
        if c in (13, 7):
            out.append(buf[start:i + 1])
            start = i + 1
    return out


@pytest.fixture
def rig():
    with PtyPair() as pair:
        r = Rig(pair)
        r.pair = pair
        try:
            yield r
        finally:
            r.close()


@pytest.fixture
def host(rig):
    h = Host(rig.pair.b)
    yield h
    h.close()


def test_commands_are_answered_as_a_lawicel_adapter_does(rig, host):
    assert host.ask(b"V") == b"V1013\r"
    assert host.ask(b"N") == b"NHIL0\r"
    assert host.ask(b"") == b"\r"
    assert host.ask(b"F") == b"\a"  # status needs an open channel
    assert host.ask(b"O") == b"\a"  # no bit rate yet
    assert host.ask(b"S9") == b"\a"  # S0..S8 only
    assert host.ask(b"S6") == b"\r"
    assert host.ask(b"Z1") == b"\r"
    assert host.ask(b"O") == b"\r"
    assert host.ask(b"O") == b"\r"  # again (python-can sends it twice): fine
    assert host.ask(b"L") == b"\a"  # a switch to listen-only needs C first
    assert host.ask(b"S4") == b"\a"  # no bit rate change while open
    assert host.ask(b"F") == b"F00\r"
    assert host.ask(b"C") == b"\r"
    assert host.ask(b"s011C") == b"\r"  # BTR0 0x01 BTR1 0x1C: 250 kbit/s at 8 MHz
    assert rig.node.bitrate == 250_000 == sja1000_bitrate(0x01, 0x1C)
    assert sja1000_bitrate(0x00, 0x1C) == 500_000 and sja1000_bitrate(0x00, 0x14) == 1_000_000
    s = rig.stats
    assert (s["unknown"], s["malformed"], s["refused"]) == (0, 1, 4), s


def test_unknown_and_malformed_commands_get_bell_and_are_counted(rig, host):
    assert host.ask(b"S6") == b"\r" and host.ask(b"O") == b"\r"
    bad = {
        b"X": "unknown", b"?": "unknown", b"Vx": "malformed",
        b"t12": "malformed",            # short ID
        b"t12G1AA": "malformed",        # not hex
        b"t1239" + b"00" * 9: "malformed",  # DLC 9
        b"t1232AB": "malformed",        # DLC 2, one byte
        b"t8001AA": "malformed",        # 0x800 does not fit in 11 bits
        b"T2000000000": "malformed",    # 0x20000000 does not fit in 29 bits
        b"r1232AA": "malformed",        # a remote frame has no data
        b"Z5": "refused",               # (open: refused before its argument is looked at)
    }
    for cmd in bad:
        assert host.ask(cmd) == b"\a", cmd
    s = rig.stats
    assert s["unknown"] == 2 and s["malformed"] == 8 and s["refused"] == 1, s
    host.send(b"x" * 40)  # no CR for longer than any command: dropped, answered BELL
    assert host.read_until(1) == [b"\a"]
    assert rig.stats["malformed"] == 9
    assert host.ask(b"t1231AA") == b"z\r"  # and the adapter still works
    assert [(m.arbitration_id, bytes(m.data)) for m in rig.ecu_frames(1)] == [(0x123, b"\xaa")]
    assert rig.stats["frames_to_bus"] == 1
    logs = [m.text for _, m in rig.h.published("log")]
    assert any("unknown command answered with BELL" in t for t in logs), logs


def test_frames_both_ways_split_across_writes_with_timestamps(rig, host):
    assert host.ask(b"Z1") == b"\r" and host.ask(b"S6") == b"\r" and host.ask(b"O") == b"\r"
    host.send(b"t12")  # a command in pieces, as a UART hands it over
    time.sleep(0.02)
    host.send(b"32ABCD\rT1ABCDEF08")
    time.sleep(0.02)
    host.send(b"0011223344556677\rr7FF8\rR000000010\n\r")  # (LF ignored)
    assert host.read_until(4) == [b"z\r", b"Z\r", b"z\r", b"Z\r"]
    got = rig.ecu_frames(4)
    assert [(m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.dlc, bytes(m.data)) for m in got] == [
        (0x123, False, False, 2, b"\xab\xcd"), (0x1ABCDEF0, True, False, 8, bytes.fromhex("0011223344556677")),
        (0x7FF, False, True, 8, b""), (0x1, True, True, 0, b"")]
    rig.ecu.send(can.Message(arbitration_id=0x456, data=b"\xbe\xef", is_extended_id=False))
    rig.ecu.send(can.Message(arbitration_id=0x18FEC900, data=b"\x01", is_extended_id=True))
    rig.ecu.send(can.Message(arbitration_id=0x10, is_remote_frame=True, dlc=3, is_extended_id=False))
    lines = host.read_until(3)
    assert [ln[:-5] for ln in lines] == [b"t4562BEEF", b"T18FEC900101", b"r0103"], lines
    stamps = [int(ln[-5:-1], 16) for ln in lines]
    assert all(0 <= t < 60_000 for t in stamps) and stamps == sorted(stamps)  # ms, as the adapter saw them
    assert rig.stats["frames_to_host"] == 3 and rig.stats["frames_to_bus"] == 4


def test_python_can_slcan_talks_to_the_ecu_behind_the_adapter(rig):
    bus = can.Bus(interface="slcan", channel=f"{rig.pair.b}@115200", bitrate=500_000, sleep_after_open=0,
                  timeout=0)
    try:
        assert bus.get_version(3) == (10, 13)
        assert bus.get_serial_number(3) == "HIL0"
        sent = [can.Message(arbitration_id=0x101, data=bytes(range(8)), is_extended_id=False),
                can.Message(arbitration_id=0x1F0000AA, data=b"\x55", is_extended_id=True),
                can.Message(arbitration_id=0x202, is_remote_frame=True, dlc=4, is_extended_id=False)]
        for m in sent:
            bus.send(m)
        got = rig.ecu_frames(3)
        assert [(m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.dlc, bytes(m.data)) for m in got] == [
            (m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.dlc, bytes(m.data)) for m in sent]
        for i in range(50):
            rig.ecu.send(can.Message(arbitration_id=0x181, data=bytes([i, 0, 0, 0]), is_extended_id=False))
        back, deadline = [], time.monotonic() + 5
        while len(back) < 50 and time.monotonic() < deadline:
            m = bus.recv(0.05)
            if m is not None:
                back.append(m)
        assert [m.data[0] for m in back] == list(range(50))  # every frame, in order
        assert all(m.arbitration_id == 0x181 and m.dlc == 4 for m in back)
    finally:
        bus.shutdown()
    deadline = time.monotonic() + 3
    while rig.node.mode != "closed" and time.monotonic() < deadline:  # its C on shutdown
        time.sleep(0.01)
    s = rig.stats
    # python-can's opening (C, S6, an empty line, O, O) and closing (C): no command refused or unknown
    assert (s["unknown"], s["malformed"], s["refused"], s["overrun"]) == (0, 0, 0, 0), s
    assert s["frames_to_bus"] == 3 and s["frames_to_host"] == 50
    assert rig.node.mode == "closed" and s["commands"] == 3 + 2 + 6  # frames, V and N, C S6 '' O O C


def test_a_bitrate_other_than_the_bus_passes_nothing_and_flags_bus_error(rig, host):
    assert host.ask(b"S5") == b"\r" and host.ask(b"O") == b"\r"  # 250 kbit/s on a 500 kbit/s bus
    assert host.ask(b"t1001AA") == b"z\r"  # the adapter takes it; on the wire it never gets an ACK
    rig.ecu.send(can.Message(arbitration_id=0x200, data=b"\x01", is_extended_id=False))
    time.sleep(0.1)
    assert rig.ecu_frames(1, timeout=0.3) == []
    assert host.ask(b"F") == b"F80\r"  # bus error
    assert rig.stats["bitrate_mismatch"] == 2 and rig.stats["frames_to_bus"] == 0
    logs = [m.text for _, m in rig.h.published("log")]
    assert any("opened at 250000 bit/s on a 500000 bit/s bus" in t for t in logs), logs


def test_a_host_that_does_not_read_overruns_the_adapter_buffer(rig, host):
    assert host.ask(b"S6") == b"\r" and host.ask(b"O") == b"\r"
    for i in range(8000):  # ~170 kB: more than the tty buffers and socat hold
        rig.ecu.send(can.Message(arbitration_id=0x300, data=i.to_bytes(2, "big") * 4, is_extended_id=False))
    deadline = time.monotonic() + 20
    while rig.stats["overrun"] == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert rig.stats["overrun"] > 0, rig.stats
    lines = host.read_until(200_000, timeout=1.0)  # drain what got through, then ask for the status
    assert lines and all(ln.startswith(b"t3008") for ln in lines[:100])
    time.sleep(0.2)
    host.read_until(200_000, timeout=0.5)
    flags = host.ask(b"F")
    assert flags.startswith(b"F") and int(flags[1:3], 16) & 0x08, flags  # data overrun
    assert rig.stats["frames_to_host"] + rig.stats["overrun"] == 8000


def test_a_line_that_hangs_up_stops_the_adapter_naming_it(rig, host):
    assert host.ask(b"V") == b"V1013\r"
    rig.pair.hang_up()
    rig.thread.join(5)
    assert isinstance(rig.error, NodeError), rig.error
    assert f"serial line {rig.pair.a} is gone" in str(rig.error)


def test_the_adapter_refuses_virtual_time_and_a_missing_line(tmp_path):
    node = SlcanAdapter("adapter", SlcanAdapter.Params(device="bus", serve="/dev/pts/999999"))
    with pytest.raises(NodeError, match="--clock realtime"):
        Harness(node, devices={"bus": {"can": "emulated"}}).start()
    node = SlcanAdapter("adapter", SlcanAdapter.Params(device="bus", serve=str(tmp_path / "nothing")))
    with pytest.raises(NodeError, match="cannot open the adapter's serial line .*nothing"):
        Harness(node, devices={"bus": {"can": "emulated"}}, sync=False).start()
    (tmp_path / "file").write_text("")
    node = SlcanAdapter("adapter", SlcanAdapter.Params(device="bus", serve=str(tmp_path / "file")))
    with pytest.raises(NodeError, match="is not a terminal"):
        Harness(node, devices={"bus": {"can": "emulated"}}, sync=False).start()


def test_motor_speed_loop_closes_through_python_can_slcan_and_the_emulated_adapter(tmp_path):
    """scenarios/can/motor_speed_slcan.yaml in real time with the real ``hil run``: hil's CAN bridge on python-can's
    ``slcan`` interface, one tty, the emulated adapter, the emulated motor ECU behind it.

    What must hold whatever the machine's load: no fault; every protocol counter clean (no command refused,
    unknown or malformed, no overrun); every EncoderFeedback frame reaches the bridge, in order (its rolling
    counter never skips); commands and feedback are conserved end to end; and the loop is closed: the motor's
    true speed follows the reference from 20 down to 5 rad/s on average, below the open loop's 29 rad/s
    (tests/motor_loop.py), in one of two runs (a burst of load can starve one). The scenario's own timing checks (settling, overshoot:
    motor_speed_pid's) are reported, not required: on this 2-core machine shared by other jobs they fail most
    runs (measured in docs/guide.md, real hardware)."""
    def attempt(i):
        out = tmp_path / f"run{i}"
        with PtyPair() as pair:
            res = hil_cli("run", ROOT / "scenarios/can/motor_speed_slcan.yaml", "--out", out, "-q",
                          "--set", f"rig.nodes.adapter.params.serve={pair.a}",
                          "--set", f"rig.devices.can0.channel={pair.b}@115200",
                          "--set", "realtime.max_late_steps=100%", timeout=120)  # (the loop, not the pacing)
        assert res.returncode in (0, 1), res.stdout + res.stderr
        counters = read_counters(str(out))
        adapter = counters["slcan.adapter"]["counters"]
        clean = ("unknown", "malformed", "refused", "overrun", "bitrate_mismatch", "send_errors")
        assert {k: adapter[k] for k in clean} == dict.fromkeys(clean, 0), adapter
        at10, at20, at5 = check_motor_loop(out, "can0.bridge", "motor_bus.motor")
        motor, bridge = counters["motor_bus.motor"]["counters"], counters["can0.bridge"]["counters"]
        assert adapter["frames_to_bus"] == motor["received"] and adapter["frames_to_host"] >= bridge["received"]
        print(f"motor_speed_slcan: checks {'PASSED' if res.returncode == 0 else 'FAILED'}; motor speed "
              f"{at10:.2f} / {at20:.2f} / {at5:.2f} rad/s (refs 10 / 20 / 5); the ECU sent {motor['sent']} frames")
        return at10, at20, at5

    assert loop_closed(*real_time_run(attempt, lambda r: loop_closed(*r)))


def test_commands_sent_before_the_adapter_opened_its_line_are_answered():
    """A client may open its end first (another process of a procs run): what it sent waits on the line."""
    with PtyPair() as pair:
        host = Host(pair.b)
        host.send(b"S6\rO\rV\r")
        time.sleep(0.1)
        rig = Rig(pair)
        try:
            assert host.read_until(3) == [b"\r", b"\r", b"V1013\r"]
            assert rig.node.mode == "open"
        finally:
            rig.close()
            host.close()
