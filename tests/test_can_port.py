"""CanPort on python-can's real virtual bus: the Exchange sync, ordering, stalls, real-time reads, the log."""

import can
import pytest

from hil.drivers.can.port import LOG_EPOCH, CanPort
from hil.node import StallError
from hil.testing import emulated_devices


def frame(can_id, *data):
    return can.Message(arbitration_id=can_id, is_extended_id=False, data=bytes(data))


@pytest.fixture
def ports():
    dev = emulated_devices({"can0": {"can": "emulated"}})["can0"].settings  # hil_virtual, a fresh channel
    made = []

    def make(**kw):
        p = CanPort("can0", dev, **kw)
        made.append(p)
        return p.open()

    yield make
    for p in made:
        p.close()


def test_sync_takes_exactly_the_frames_sent_before_the_step(ports):
    a, b = ports(), ports()
    for i in range(3):  # step 0: a sends 3 frames
        a.send(frame(0x10, i), 0)
    before = a.sent
    for i in range(2):  # step 1: a is quicker and already sends 2 more before b has synced
        a.send(frame(0x10, 10 + i), 1_000_000)
    b.sync(before, 1.0)
    got = b.receive()
    assert [m.data[0] for m in got] == [0, 1, 2]  # not the 2 frames of the current step
    assert b.taken == 3
    b.sync(a.sent, 1.0)  # the next step
    assert [m.data[0] for m in b.receive()] == [10, 11]


def test_current_step_frames_wait_for_next_step(ports):
    a, b = ports(), ports()
    a.send(frame(0x10, 0), 0)
    b.sync(a.sent, 1.0)  # step 1 ms: holds the frame of step 0
    a.send(frame(0x10, 1), 1_000_000)  # a at step 1 ms, sent before b.receive()
    assert [m.data[0] for m in b.receive()] == [0]
    b.sync(a.sent, 1.0)  # step 2 ms
    got = b.receive()
    assert [m.data[0] for m in got] == [1]
    assert got[0].timestamp == 0.001  # the sender's simulated time is kept


def test_frames_of_the_current_step_arriving_early_are_held_back(ports):
    # across processes a current-step frame can overtake a late one from another sender; with the step
    # time, sync holds back frames stamped at or after it
    a, c, b = ports(), ports(), ports()
    a.send(frame(0x20, 1), 1_000_000)  # a is already at step 1 ms
    c.send(frame(0x10, 0), 0)  # c's frame of step 0 arrives late
    b.sync(1, 1.0, t_ns=1_000_000)
    assert [(m.arbitration_id, m.timestamp) for m in b.receive()] == [(0x10, 0.0)]
    b.sync(2, 1.0, t_ns=2_000_000)
    assert [(m.arbitration_id, m.timestamp) for m in b.receive()] == [(0x20, 0.001)]
    assert b.taken == 2


def test_batch_is_stably_sorted_by_id(ports):
    a, c, b = ports(), ports(), ports()
    a.send(frame(0x200, 1), 0)
    c.send(frame(0x100, 1), 0)
    a.send(frame(0x200, 2), 0)
    c.send(frame(0x100, 2), 0)
    b.sync(a.sent + c.sent, 1.0)
    assert [(m.arbitration_id, m.data[0]) for m in b.receive()] == [(0x100, 1), (0x100, 2), (0x200, 1), (0x200, 2)]


def test_missing_frames_stall_with_a_message(ports):
    a, b = ports(), ports()
    for i in range(3):
        a.send(frame(0x10, i), 0)
    with pytest.raises(StallError, match=r"waiting for 2 more CAN frames on device 'can0' \(have 3 of 5\)"):
        b.sync(5, 0.05)


def test_realtime_reads_what_has_arrived(ports):
    a, b = ports(), ports(clock="realtime")
    assert b.receive() == []
    a.send(frame(0x10, 1), 0)
    a.send(frame(0x11, 2), 0)
    assert [m.arbitration_id for m in b.receive()] == [0x10, 0x11]
    assert b.receive() == []


def test_send_failure_is_counted_not_raised(ports):
    a = ports()
    a.bus.shutdown()
    assert a.send(frame(0x10, 1), 0) is False
    assert a.sent == 0 and a.stats["send_errors"] == 1


def test_candump_log_round_trip(ports, tmp_path):
    path = tmp_path / "can" / "can0.log"
    path.parent.mkdir()
    a, b = ports(), ports(log_path=str(path))
    for k in range(5):
        t = k * 1_000_000
        b.sync(a.sent, 1.0)
        b.receive()
        a.send(frame(0x181, k, 0x40), t)
        b.send(frame(0x101, 0xE0, k), t)
    b.close()
    frames = list(can.LogReader(str(path)))
    # the log counts simulated time from LOG_EPOCH (log2asc needs Unix times past the first second)
    sent = [(round(m.timestamp - LOG_EPOCH, 6), m.arbitration_id, bytes(m.data)) for m in frames if not m.is_rx]
    recv = [(round(m.timestamp - LOG_EPOCH, 6), m.arbitration_id, bytes(m.data)) for m in frames if m.is_rx]
    assert sent == [(k / 1000, 0x101, bytes([0xE0, k])) for k in range(5)]
    assert recv == [(k / 1000, 0x181, bytes([k, 0x40])) for k in range(4)]  # the last one is for the next step
    assert all(m.channel == "can0" for m in frames)


def test_a_frame_from_outside_the_run_is_kept_out_of_the_exchange(ports):
    """python-can's own virtual bus on the run's channel plays a sender outside the run: in virtual time its
    frames are counted and reported, never taken in place of a frame of the run (which shifted every later
    frame by one step)."""
    warnings = []
    a, b = ports(owner="a"), ports(owner="b", warn=lambda text, level: warnings.append(text))
    outsider = can.Bus(interface="virtual", channel=b.config["channel"])
    try:
        outsider.send(frame(0x181, 0xEE))  # python-can's default timestamp, 0
        a.send(frame(0x181, 1), 0)
        b.sync(a.sent, 1.0, 1_000_000)
        got = b.receive()
        assert [m.data[0] for m in got] == [1] and b.taken == 1
        assert b.stats["outside"] == 1 and len(warnings) == 1
        assert "0x181" in warnings[0] and "kept out of the virtual-time exchange" in warnings[0]
        outsider.send(frame(0x181, 0xEF))
        a.send(frame(0x181, 2), 1_000_000)
        b.sync(a.sent, 1.0, 2_000_000)
        assert [m.data[0] for m in b.receive()] == [2]
        assert b.stats["outside"] == 2 and len(warnings) == 1  # warned once per ID
    finally:
        outsider.shutdown()


def test_outside_frames_are_delivered_in_real_time_and_stale_stamps_replaced(ports):
    warnings, now = [], [5_000_000]
    b = ports(owner="b", clock="realtime", warn=lambda text, level: warnings.append(text), now=lambda: now[0])
    # the sender's stamps travel, as they do over hil's udp_multicast
    outsider = can.Bus(interface="virtual", channel=b.config["channel"], preserve_timestamps=True)
    try:
        outsider.send(can.Message(arbitration_id=0x181, is_extended_id=False, data=b"\x01", timestamp=0.0))
        assert [(m.data[0], m.timestamp) for m in b.receive()] == [(1, 0.0)]  # the first one cannot be judged
        now[0] = 6_000_000
        outsider.send(can.Message(arbitration_id=0x181, is_extended_id=False, data=b"\x02", timestamp=0.0))
        assert [(m.data[0], m.timestamp) for m in b.receive()] == [(2, 0.006)]  # arrival time
        now[0] = 7_000_000
        outsider.send(can.Message(arbitration_id=0x181, is_extended_id=False, data=b"\x03", timestamp=99.0))
        assert [m.timestamp for m in b.receive()] == [0.007]  # that ID keeps arrival times from then on
        outsider.send(can.Message(arbitration_id=0x200, is_extended_id=False, data=b"\x04", timestamp=1.0))
        outsider.send(can.Message(arbitration_id=0x200, is_extended_id=False, data=b"\x05", timestamp=1.5))
        assert [m.timestamp for m in b.receive()] == [1.0, 1.5]  # stamps that advance are kept
        assert b.stats["outside"] == 5 and b.stats["restamped"] == 2
        assert len(warnings) == 1 and "do not advance" in warnings[0] and "0x181" in warnings[0]
    finally:
        outsider.shutdown()


def test_fd_and_error_frames_are_counted_and_counters_written_at_close(ports, tmp_path):
    import json

    path = tmp_path / "counters.json"
    a, b = ports(owner="a"), ports(owner="b", counters_path=str(path))
    a.send(can.Message(arbitration_id=0x10, is_fd=True, data=bytes(12)), 0)
    a.send(can.Message(arbitration_id=0x0, is_error_frame=True, data=bytes(8)), 0)
    b.sync(a.sent, 1.0, 1_000_000)
    assert len(b.receive()) == 2
    assert b.bus_stats()["fd_frames"] == 1 and b.bus_stats()["error_frames"] == 1
    b.close()
    written = json.loads(path.read_text())
    assert written["counters"]["fd_frames"] == 1 and written["counters"]["received"] == 2
    assert written["warnings"] == []
