"""The motor slice DBC: layout and round trips through cantools."""

import cantools
import pytest

from hil.drivers.can.dbc import MOTOR_DBC, load


def test_layout():
    db = load(MOTOR_DBC)
    assert {n.name for n in db.nodes} == {"ControllerECU", "MotorECU"}
    cmd = db.get_message_by_name("MotorCommand")
    fb = db.get_message_by_name("EncoderFeedback")
    assert (cmd.frame_id, cmd.length, cmd.senders) == (0x101, 4, ["ControllerECU"])
    assert (fb.frame_id, fb.length, fb.senders) == (0x181, 4, ["MotorECU"])
    v = cmd.get_signal_by_name("Voltage")
    assert (v.length, v.is_signed, v.scale, v.unit, v.minimum, v.maximum) == (16, True, 0.001, "V", -24, 24)
    c = fb.get_signal_by_name("Count")
    assert (c.start, c.length, c.minimum, c.maximum) == (0, 14, 0, 16383)
    assert fb.get_signal_by_name("Counter").length == 4
    assert fb.get_signal_by_name("Fault").length == 1


@pytest.mark.parametrize("voltage", [0.0, 12.0, -12.0, 3.141, -23.999, 24.0])
def test_command_round_trip(voltage):
    cmd = load(MOTOR_DBC).get_message_by_name("MotorCommand")
    data = cmd.encode({"Voltage": voltage, "Enable": 1}, strict=True)
    out = cmd.decode(data, decode_choices=False)
    assert out["Voltage"] == pytest.approx(voltage, abs=0.0005) and out["Enable"] == 1


@pytest.mark.parametrize("count", [0, 1, 8191, 8192, 16383])
def test_feedback_round_trip(count):
    fb = load(MOTOR_DBC).get_message_by_name("EncoderFeedback")
    data = fb.encode({"Count": count, "Fault": 1, "Counter": 15}, strict=True)
    assert fb.decode(data, decode_choices=False) == {"Count": count, "Fault": 1, "Counter": 15}
    assert load(MOTOR_DBC).decode_message(0x181, data, decode_choices=False)["Count"] == count


def test_count_field_is_14_bits():
    fb = load(MOTOR_DBC).get_message_by_name("EncoderFeedback")
    with pytest.raises(cantools.database.EncodeError):
        fb.encode({"Count": 16384, "Fault": 0, "Counter": 0}, strict=True)
