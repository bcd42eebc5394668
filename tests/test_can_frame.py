"""hil's own CAN frame (hil.drivers.can.frame) on the emulated buses, and the can.Message made where one leaves hil."""

import can
import pytest

from hil.drivers.can.frame import Frame, as_frame, as_message, copy_frame, frame_of
from hil.drivers.can.port import CanPort
from hil.testing import emulated_devices

FIELDS = ("timestamp", "arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame", "channel", "dlc",
          "data", "is_fd", "is_rx", "bitrate_switch", "error_state_indicator")


def fields(m):
    return {k: getattr(m, k) for k in FIELDS}


def test_a_frame_has_can_messages_defaults_and_fields():
    kw = dict(arbitration_id=0x123, is_extended_id=False, data=b"\x01\x02", channel="can0")
    assert fields(Frame(**kw)) == fields(can.Message(**kw, check=False))
    fd = dict(arbitration_id=0x1ABCDE, data=bytes(range(12)), is_fd=True, bitrate_switch=True,
              error_state_indicator=True, timestamp=1.5, is_rx=False, dlc=12)
    f = Frame(**fd)
    assert fields(f) == fields(can.Message(**fd, check=False)) and len(f) == 12
    assert fields(f.message()) == fields(f) and type(f.message()) is can.Message
    assert "123" in repr(Frame(**kw)) and str(Frame(**kw)) == str(can.Message(**kw, check=False))
    with pytest.raises(ValueError):  # python-can's own check, when asked for
        Frame(arbitration_id=0x800, is_extended_id=False, check=True)


def test_copies_have_their_own_payload_and_keep_every_field():
    m = can.Message(arbitration_id=0x10, is_extended_id=False, data=b"\xAA", is_fd=True, bitrate_switch=True)
    f = frame_of(m, 2.0, "hil:x", False)
    assert fields(f) == {**fields(m), "timestamp": 2.0, "channel": "hil:x", "is_rx": False}
    c = copy_frame(f, 3.0, "hil:y", True)
    assert fields(c) == {**fields(f), "timestamp": 3.0, "channel": "hil:y", "is_rx": True}
    c.data[0] = 0
    assert f.data == b"\xAA" and m.data == b"\xAA"
    remote = frame_of(can.Message(arbitration_id=1, is_remote_frame=True, dlc=4), 0.0, None, True)
    assert remote.data == b"" and remote.dlc == 4
    assert as_frame(f) is f and as_message(m) is m and type(as_message(f)) is can.Message


@pytest.fixture
def channel():
    return emulated_devices({"can0": {"can": "emulated"}})["can0"].settings


def test_hil_virtual_carries_frames_and_stock_python_can_buses_get_messages(channel):
    """hil's buses get Frames; python-can's stock virtual bus on the channel, and python-can's recv on hil's
    bus, get can.Message; what the stock bus sends hil's ports read as Frames."""
    ours = can.Bus(interface="hil_virtual", channel=channel["channel"])
    theirs = can.Bus(interface="virtual", channel=channel["channel"])
    sender = can.Bus(interface="hil_virtual", channel=channel["channel"])
    try:
        sender.send(Frame(arbitration_id=0x42, is_extended_id=False, data=b"\x07", channel="hil:s"))
        got = ours.recv_nowait()
        assert type(got) is Frame and (got.arbitration_id, bytes(got.data), got.channel, got.is_rx) == (
            0x42, b"\x07", "hil:s", True)
        stock = theirs.recv(1.0)
        assert type(stock) is can.Message and (stock.arbitration_id, bytes(stock.data)) == (0x42, b"\x07")
        theirs.send(can.Message(arbitration_id=0x43, is_extended_id=False, data=b"\x08"))
        back = ours.recv_nowait()
        assert type(back) is Frame and back.arbitration_id == 0x43
        sender.send(can.Message(arbitration_id=0x44, is_extended_id=False, data=b"\x09"))  # a python-can user's
        plain = ours.recv(1.0)
        assert type(plain) is can.Message and plain.arbitration_id == 0x44
        assert type(m := theirs.recv(1.0)) is can.Message and m.arbitration_id == 0x44
    finally:
        for bus in (ours, theirs, sender):
            bus.shutdown()


def test_a_port_hands_nodes_frames_and_keeps_the_nodes_own(channel):
    a, b = CanPort("can0", channel, owner="a").open(), CanPort("can0", channel, owner="b").open()
    try:
        sent = can.Message(arbitration_id=0x10, is_extended_id=False, data=b"\x01")
        mine = Frame(arbitration_id=0x11, is_extended_id=False, data=b"\x02")
        assert a.send(sent, 0) and a.send(mine, 0)
        assert (sent.timestamp, sent.channel, sent.is_rx) == (0.0, "can0", False)  # stamped as before
        assert (mine.timestamp, mine.channel, mine.is_rx) == (0.0, "can0", False)
        b.sync(a.sent, 1.0, 1_000_000)
        got = b.receive()
        assert [type(m) for m in got] == [Frame, Frame]
        assert [(m.arbitration_id, bytes(m.data)) for m in got] == [(0x10, b"\x01"), (0x11, b"\x02")]
    finally:
        a.close()
        b.close()


def test_a_nodes_frame_leaves_for_a_stock_python_can_bus_as_a_can_message(channel):
    """A port on a bus that is not hil's in-process one (python-can's stock ``virtual`` here, a real adapter in
    a rig) hands the bus python-can's own message of a node's Frame: what reaches the bus is a can.Message."""
    config = dict(channel, interface="virtual")
    port = CanPort("can0", config, owner="a").open()
    theirs = can.Bus(interface="virtual", channel=config["channel"], receive_own_messages=False)
    try:
        assert not port._framed
        assert port.send(Frame(arbitration_id=0x123, is_extended_id=False, data=b"\x01\x02"), 0)
        got = theirs.recv(1.0)
        assert type(got) is can.Message
        assert (got.arbitration_id, bytes(got.data), got.is_extended_id) == (0x123, b"\x01\x02", False)
    finally:
        port.close()
        theirs.shutdown()
