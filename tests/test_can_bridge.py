"""can.bridge on the real python-can virtual bus: ports from the DBC, decode, bad frames counted, tx encoding."""

import math

import can
import pytest

from hil.bus import codec
from hil.bus.header import Header
from hil.bus.schemas import Record, Scalar
from hil.drivers.can.bridge import CanBridge
from hil.drivers.can.dbc import MOTOR_DBC
from hil.drivers.can.port import CanPort
from hil.drivers.can.testing import context, virtual_device


def make_bridge(dev, **params):
    br = CanBridge("br", CanBridge.Params(device="can0", dbc=MOTOR_DBC, **params), context("br", {"can0": dev}))
    br.setup()
    out = {}
    for name, port in br.outputs.items():
        port._sink = lambda port, header, payload, name=name: out.setdefault(name, []).append(
            (header.t_ns, codec.decoder(port.schema).decode(payload))
        )
    br.start(0)
    return br, out


def step(br, t, others_sent):
    br.port.sync(others_sent, 1.0, t)
    br.now_ns = t
    for p in br.inputs.values():
        p._advance(t)
    br.step(t)


def feed(br, port, value, t=0):
    br.inputs[port]._deliver(t, 0, Header(t, 1, "src"), codec.encode(Scalar(value=value)))


def test_ports_follow_the_dbc_node():
    dev = virtual_device()
    br, _ = make_bridge(dev, node="ControllerECU")
    assert set(br.inputs) == {"MotorCommand.Voltage", "MotorCommand.Enable"}
    assert {n for n in br.outputs if n != "stats"} == {"EncoderFeedback.Count", "EncoderFeedback.Fault",
                                                        "EncoderFeedback.Counter", "EncoderFeedback.stamp"}
    assert br.inputs["MotorCommand.Voltage"].unit == "V"
    assert br.outputs["EncoderFeedback.Count"].unit == "counts"
    assert br.outputs["stats"].schema is Record
    br.stop()


def test_unknown_message_name_is_a_clear_error():
    with pytest.raises(ValueError, match=r"tx names 'Nope'.*messages: EncoderFeedback, MotorCommand"):
        make_bridge(virtual_device(), tx=["Nope"])


def test_bad_frames_are_counted_not_fatal():
    dev = virtual_device()
    br, out = make_bridge(dev, rx=["EncoderFeedback"], stats_period="1ms")
    src = CanPort("can0", dev)
    fb = br.db.get_message_by_name("EncoderFeedback")
    good = fb.encode({"Count": 16383, "Fault": 0, "Counter": 3})
    src.send(can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b"\x01\x02"), 0)  # unknown id
    src.send(can.Message(arbitration_id=0x181, is_extended_id=False, data=good[:3]), 0)  # wrong length
    src.send(can.Message(arbitration_id=0x101, is_extended_id=False, data=bytes(4)), 0)  # known, not in rx
    src.send(can.Message(arbitration_id=0x181, is_extended_id=False, data=good), 0)
    step(br, 1_000_000, src.sent)
    assert br.stats["unknown_id"] == 1 and br.stats["wrong_length"] == 1 and br.stats["ignored"] == 1
    assert br.stats["received"] == 4
    assert [v.value for _, v in out["EncoderFeedback.Count"]] == [16383.0]
    assert out["EncoderFeedback.Counter"][0] == (1_000_000, Scalar(value=3.0))
    stats = out["stats"][-1][1].fields  # published every stats_period
    assert stats["unknown_id"] == 1 and stats["wrong_length"] == 1 and stats["received"] == 4
    br.stop()
    src.close()


def test_tx_uses_inputs_and_dbc_initial_values_and_clamps():
    dev = virtual_device()
    br, _ = make_bridge(dev, node="ControllerECU")
    rx = CanPort("can0", dev)
    cmd = br.db.get_message_by_name("MotorCommand")

    def sent_at(t):
        rx.sync(br.port.sent, 1.0, t + 1)
        return [cmd.decode(m.data, decode_choices=False) for m in rx.receive()]

    step(br, 0, 0)  # no input yet: Voltage 0 and Enable 1 from GenSigStartValue
    assert sent_at(0) == [{"Voltage": 0.0, "Enable": 1}]
    feed(br, "MotorCommand.Voltage", -7.25)
    step(br, 1_000_000, 0)
    assert sent_at(1_000_000) == [{"Voltage": -7.25, "Enable": 1}]
    feed(br, "MotorCommand.Voltage", 99.0, 1_000_000)  # out of the DBC range [-24, 24]
    step(br, 2_000_000, 0)
    assert sent_at(2_000_000) == [{"Voltage": 24.0, "Enable": 1}] and br.stats["encode_clamped"] == 1
    br.inputs["MotorCommand.Voltage"].msg = Scalar(value=math.nan)  # NaN cannot be sent, nor clamped
    br.now_ns = 3_000_000
    br.step(3_000_000)
    assert sent_at(3_000_000) == [] and br.stats["encode_error"] == 1
    assert br.stats["sent"] == 3
    br.stop()
    rx.close()


def test_tx_waits_until_every_signal_has_a_value():
    dev = virtual_device()
    br, _ = make_bridge(dev, node="MotorECU")  # EncoderFeedback has no initial values
    feed(br, "EncoderFeedback.Count", 5)
    feed(br, "EncoderFeedback.Fault", 0)
    step(br, 1_000_000, 0)
    assert br.port.sent == 0
    feed(br, "EncoderFeedback.Counter", 1, 1_000_000)
    step(br, 2_000_000, 0)
    assert br.port.sent == 1
    br.stop()
