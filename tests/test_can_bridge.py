"""can.bridge on the real python-can virtual bus: ports from the DBC, decode, bad frames counted, tx encoding."""

import math

import can
import pytest

from hil.bus.schemas import Record, Scalar
from hil.drivers.can.bridge import CanBridge
from hil.drivers.can.dbc import MOTOR_DBC, load
from hil.drivers.can.port import CanPort
from hil.node import Node, NodeContext, NodeError
from hil.testing import Harness, emulated_devices

CAN0 = {"can0": {"can": "emulated"}}


def bridge(**params):
    return CanBridge("br", CanBridge.Params(device="can0", dbc=MOTOR_DBC, **params))


class Frames(Node):
    """Another node on can0: sends ``frames`` at its first step (t = 0)."""

    def __init__(self, name, frames):
        super().__init__(name)
        self.frames = frames

    def setup(self):
        self.port = self.device("can0", "can", log=False)

    def step(self, t):
        if t == 0:
            for f in self.frames:
                self.port.send(f, t)


def test_ports_follow_the_dbc_node():
    br = CanBridge("br", CanBridge.Params(device="can0", dbc=MOTOR_DBC, node="ControllerECU"),
                   NodeContext("br", devices=emulated_devices(CAN0)))
    br.setup()
    assert set(br.inputs) == {"MotorCommand.Voltage", "MotorCommand.Enable"}
    assert {n for n in br.outputs if n not in ("stats", "bus_state", "log")} == {"EncoderFeedback.Count", "EncoderFeedback.Fault",
                                                        "EncoderFeedback.Counter", "EncoderFeedback.stamp"}
    assert br.inputs["MotorCommand.Voltage"].unit == "V"
    assert br.outputs["EncoderFeedback.Count"].unit == "counts"
    assert br.outputs["stats"].schema is Record
    assert br.devices == {"can0": br.port} and br.port.bus is None  # declared in setup, not opened


def test_unknown_message_name_is_a_clear_error():
    br = CanBridge("br", CanBridge.Params(device="can0", dbc=MOTOR_DBC, tx=["Nope"]),
                   NodeContext("br", devices=emulated_devices(CAN0)))
    with pytest.raises(ValueError, match=r"tx names 'Nope'.*messages: EncoderFeedback, MotorCommand"):
        br.setup()
    # run by the framework, the same error names the node
    with pytest.raises(NodeError, match=r"node 'br' \(CanBridge\) failed in setup.*ValueError.*tx names 'Nope'"):
        Harness(bridge(tx=["Nope"]), devices=CAN0)


def test_bad_frames_are_counted_not_fatal():
    br = bridge(rx=["EncoderFeedback"], stats_period="1ms")
    fb = load(MOTOR_DBC).get_message_by_name("EncoderFeedback")
    good = fb.encode({"Count": 16383, "Fault": 0, "Counter": 3})
    src = Frames("src", [
        can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b"\x01\x02"),  # unknown id
        can.Message(arbitration_id=0x181, is_extended_id=False, data=good[:3]),  # wrong length
        can.Message(arbitration_id=0x101, is_extended_id=False, data=bytes(4)),  # known, not in rx
        can.Message(arbitration_id=0x181, is_extended_id=False, data=good),
    ])
    with Harness([src, br], devices=CAN0) as h:
        h.run(until=1_000_000 + 1)  # src sends at 0; the bridge sees the 4 frames at its step at 1 ms
        assert br.stats["unknown_id"] == 1 and br.stats["wrong_length"] == 1 and br.stats["ignored"] == 1
        assert br.stats["received"] == 4
        assert h.values("br/EncoderFeedback.Count") == [16383.0]
        assert h.published("br/EncoderFeedback.Counter")[0] == (1_000_000, Scalar(value=3.0))
        stats = h.last("br/stats").fields  # published every stats_period
        assert stats["unknown_id"] == 1 and stats["wrong_length"] == 1 and stats["received"] == 4


def test_tx_uses_inputs_and_dbc_initial_values_and_clamps():
    br = bridge(node="ControllerECU")
    with Harness(br, devices=CAN0) as h:
        rx = CanPort("can0", br.ctx.devices["can0"].settings).open()  # a listener outside the harness
        cmd = br.db.get_message_by_name("MotorCommand")

        def sent_at(t):
            h.run(until=t + 1)  # the bridge's step at t
            rx.sync(br.port.sent, 1.0, t + 1)
            return [cmd.decode(m.data, decode_choices=False) for m in rx.receive()]

        try:
            # no input yet: Voltage 0 and Enable 1 from GenSigStartValue
            assert sent_at(0) == [{"Voltage": 0.0, "Enable": 1}]
            h.feed("MotorCommand.Voltage", -7.25, at=0)
            assert sent_at(1_000_000) == [{"Voltage": -7.25, "Enable": 1}]
            h.feed("MotorCommand.Voltage", 99.0, at=1_000_000)  # out of the DBC range [-24, 24]
            assert sent_at(2_000_000) == [{"Voltage": 24.0, "Enable": 1}] and br.stats["encode_clamped"] == 1
            # NaN cannot be sent, nor clamped. Nor can the bus carry it (JSON: a NaN is null, a decode error),
            # so it is written into the input as a driver's own code could leave it.
            br.inputs["MotorCommand.Voltage"].msg = Scalar(value=math.nan)
            assert sent_at(3_000_000) == [] and br.stats["encode_error"] == 1
            assert br.stats["sent"] == 3
        finally:
            rx.close()


def test_tx_waits_until_every_signal_has_a_value():
    br = bridge(node="MotorECU")  # EncoderFeedback has no initial values
    with Harness(br, devices=CAN0) as h:
        h.feed("EncoderFeedback.Count", 5, at=0)
        h.feed("EncoderFeedback.Fault", 0, at=0)
        h.run(until=1_000_000 + 1)
        assert br.port.sent == 0
        h.feed("EncoderFeedback.Counter", 1, at=1_000_000)
        h.run(until=2_000_000 + 1)
        assert br.port.sent == 1
