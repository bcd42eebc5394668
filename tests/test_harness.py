"""hil.testing: the public harness with real nodes (PID, encoder.speed, the CAN bridge and the emulated motor
ECU on an emulated can0): sampled-data visibility and latency, recorded outputs, clear errors, devices
opened for the run and closed after it."""

import math

import pytest

from hil.bus.schemas import Record, Scalar
from hil.control.pid import PID
from hil.devices import ResolvedDevice
from hil.drivers.can.bridge import CanBridge
from hil.drivers.can.dbc import MOTOR_DBC
from hil.drivers.can.motor_encoder import MotorEncoder
from hil.estimation.encoder import EncoderSpeed
from hil.node import NodeContext, NodeError
from hil.testing import Harness, emulated_devices

CAN0 = {"can0": {"can": "emulated"}}
MS = 1_000_000


def p_controller(kp=2.0):
    return PID("pid", PID.Params(kp=kp))


def slice_nodes():
    ctl = CanBridge("ctl", CanBridge.Params(device="can0", dbc=MOTOR_DBC, node="ControllerECU"))
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0"))
    return ctl, me


# -- visibility ------------------------------------------------------------------------------------


def test_a_sample_fed_at_t_is_visible_from_the_next_step():
    with Harness(p_controller()) as h:
        h.feed("setpoint", 1.0, at=0)
        h.feed("measurement", 0.25, at=0)
        h.run(until="3ms")  # steps at 0, 1 and 2 ms
        assert h.published("u") == [(1 * MS, Scalar(value=1.5)), (2 * MS, Scalar(value=1.5))]  # none at 0


def test_a_sample_fed_at_a_step_time_is_not_visible_to_that_step():
    with Harness(p_controller()) as h:
        h.feed("setpoint", 1.0, at=0)
        h.feed("measurement", 0.25, at=0)
        h.feed("measurement", 0.75, at=2 * MS)  # at the step at 2 ms: seen from 3 ms on
        h.feed("measurement", 0.5, at=3 * MS + 1)  # between steps: seen from 4 ms on
        h.run(until=5 * MS)
        assert h.values("u") == [1.5, 1.5, 0.5, 1.0]  # steps at 1, 2, 3, 4 ms
        assert [t for t, _ in h.published("u")] == [1 * MS, 2 * MS, 3 * MS, 4 * MS]


def test_latency_is_respected():
    pid = p_controller()
    with Harness(pid) as h:
        h.feed("setpoint", 1.0, at=0)
        h.feed("measurement", 0.25, at=0)
        h.feed("measurement", 0.75, at=1 * MS, latency="2ms")  # visible at 1 + 2 = 3 ms
        h.run(until=3 * MS)
        assert h.values("u") == [1.5, 1.5]  # 1 and 2 ms: still 0.25
        assert pid.measurement.t_ns == 0 and not pid.measurement.fresh  # nothing new at 2 ms
        h.run(until=4 * MS)  # continues where it stopped: the step at 3 ms
        assert h.published("u")[-1] == (3 * MS, Scalar(value=0.5))
        assert pid.measurement.fresh and pid.measurement.t_ns == 1 * MS  # stamped when published
        assert pid.measurement.value == 0.75


def test_samples_of_one_step_arrive_together_in_order():
    pid = p_controller()
    with Harness(pid) as h:
        for k, v in enumerate((0.1, 0.2, 0.3)):
            h.feed("measurement", v, at=k * 100_000)  # 0, 0.1 and 0.2 ms: all seen at the step at 1 ms
        h.run(until=1 * MS + 1)
        assert [(hd.t_ns, msg.value) for hd, msg in pid.measurement.samples] == [(0, 0.1), (100_000, 0.2),
                                                                                 (200_000, 0.3)]
        assert pid.measurement.value == 0.3
        assert h.published("u") == []  # no setpoint yet: the PID publishes nothing


def test_periods_and_the_class_default():
    pid = p_controller()
    with Harness(pid, periods={"pid": "2ms"}) as h:
        h.feed("setpoint", 1.0, at=0)
        h.feed("measurement", 0.0, at=0)
        h.run(until=7 * MS)
        assert [t for t, _ in h.published("u")] == [2 * MS, 4 * MS, 6 * MS]
        assert pid.ctx.period_ns == 2 * MS
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0"))
    with Harness(me, devices=CAN0) as h:  # MotorEncoder.period = "1ms"
        h.run(until=3 * MS)
        assert [t for t, _ in h.published("omega")] == [0, 1 * MS, 2 * MS]


# -- several nodes, wires, outputs -----------------------------------------------------------------


def test_wired_nodes_see_each_other_a_step_later_and_every_output_is_recorded():
    ctl, me = slice_nodes()
    sp = EncoderSpeed("speed")
    with Harness([ctl, me, sp], wires=["ctl/EncoderFeedback.Count -> speed/count"], devices=CAN0) as h:
        h.feed("ctl/MotorCommand.Voltage", 12.0, at=0)
        h.run(until="20ms")
        counts = h.published("ctl/EncoderFeedback.Count")
        angles = h.published("speed/angle")
        # the motor sends at every step from 0; the bridge decodes its frame a step later; encoder.speed sees
        # the count a step after that
        assert [t for t, _ in h.published("motor/omega")] == [k * MS for k in range(20)]
        assert [t for t, _ in counts] == [k * MS for k in range(1, 20)]
        assert [t for t, _ in angles] == [k * MS for k in range(2, 20)]
        for (_, count), (_, angle) in zip(counts, angles):
            assert angle.value == pytest.approx(count.value * 2 * math.pi / 16384)
        assert h.last("speed/angle") == angles[-1][1]
        assert h.values("motor/voltage")[-1] == 12.0  # the command fed at 0, sent at 1 ms, applied at 2 ms
        assert h.values("motor/voltage")[:2] == [0.0, 0.0]
        # the CAN traffic is synchronised like a run's: every frame sent before a step, and only those
        assert ctl.stats["received"] == 19 and me.stats["commands"] == 19
    assert h.last("speed/speed") is not None  # the record outlives close()


def test_last_is_none_before_anything_was_published():
    with Harness(p_controller()) as h:
        assert h.last("u") is None and h.published("u") == [] and h.values("u") == []


def test_missing_ports_and_nodes_are_clear_key_errors():
    with Harness(p_controller()) as h:
        with pytest.raises(KeyError, match=r"pid has no input 'nope' \(inputs: setpoint, measurement\)"):
            h.feed("nope", 1.0)
        with pytest.raises(KeyError, match=r"pid has no output 'nope' \(outputs: u, error, log\)"):
            h.published("nope")
        with pytest.raises(KeyError, match="pid has no output 'setpoint'"):  # an input is not an output
            h.values("setpoint")
        with pytest.raises(KeyError, match="pid has no input 'u'"):
            h.feed("u", 1.0)
    ctl, me = slice_nodes()
    with Harness([ctl, me], devices=CAN0) as h:
        with pytest.raises(KeyError, match="motor has no output 'speed'"):
            h.last("motor/speed")
        with pytest.raises(KeyError, match=r"no node 'ghost' \(nodes: ctl, motor\)"):
            h.published("ghost/u")
        with pytest.raises(KeyError, match=r"no node 'ghost'"):
            h.feed("ghost/u", 1.0)
        with pytest.raises(ValueError, match="name the node"):  # two nodes: a bare port name is ambiguous
            h.published("omega")


def test_a_wire_naming_a_missing_port_is_a_clear_key_error():
    with pytest.raises(KeyError, match=r"wire 'pid/u -> speed/cnt': speed has no input 'cnt'"):
        Harness([p_controller(), EncoderSpeed("speed")], wires=["pid/u -> speed/cnt"])
    with pytest.raises(KeyError, match=r"wire 'pid/y -> speed/count': pid has no output 'y'"):
        Harness([p_controller(), EncoderSpeed("speed")], wires=["pid/y -> speed/count"])


def test_feed_checks_the_schema_and_what_the_bus_can_carry():
    with Harness(p_controller()) as h:
        with pytest.raises(TypeError, match="pid/setpoint takes Scalar, not Record"):
            h.feed("setpoint", Record(fields={}))
        with pytest.raises(ValueError, match="pid/setpoint.*cannot be sent on the bus"):
            h.feed("setpoint", math.nan)  # JSON on the bus: a NaN is null
        h.run(until="2ms")  # nothing half-fed is left behind
        assert h.published("u") == []


# -- devices ---------------------------------------------------------------------------------------


def test_devices_are_opened_for_the_run_and_closed_after_close():
    ctl, me = slice_nodes()
    h = Harness([ctl, me], devices=CAN0)
    dev = ctl.ctx.devices["can0"]
    assert isinstance(dev, ResolvedDevice) and dev.emulated and dev["interface"] == "hil_virtual"
    assert me.ctx.devices["can0"] is dev  # one device, shared
    assert ctl.devices == {"can0": ctl.port} and me.devices == {"can0": me.port}
    assert ctl.port.bus is None and me.port.bus is None  # declared in setup, not open yet
    with h:
        h.run(until="3ms")
        assert ctl.port.bus is not None and me.port.bus is not None
        assert ctl.port.stats["sent"] == 3 and me.port.stats["sent"] == 3
    assert ctl.port.bus is None and me.port.bus is None
    h.close()  # twice is fine


def test_a_failure_while_opening_closes_what_was_opened():
    me = MotorEncoder("motor", MotorEncoder.Params(device="can0", fmu="no_such_plant"))
    h = Harness(me, devices=CAN0)
    with pytest.raises(NodeError, match="FMU 'no_such_plant'"):
        h.run(until="1ms")
    assert me.port.bus is None  # opened before the node's open() failed, closed again


def test_a_missing_device_is_a_node_error_naming_it():
    with pytest.raises(NodeError, match=r"node 'motor': no device 'can0' in the rig \(devices: none\)"):
        Harness(MotorEncoder("motor", MotorEncoder.Params(device="can0")))
    with pytest.raises(NodeError, match=r"no device 'can0' in the rig \(devices: can1\)"):
        Harness(MotorEncoder("motor", MotorEncoder.Params(device="can0")), devices={"can1": {"can": "emulated"}})
    with pytest.raises(NodeError, match=r"device 'can0' is a 'mavlink' device, not 'can'"):
        Harness(MotorEncoder("motor", MotorEncoder.Params(device="can0")), devices={"can0": {"mavlink": "emulated"}})


def test_emulated_devices_are_isolated_per_run():
    a = emulated_devices(CAN0)["can0"]
    b = emulated_devices(CAN0)["can0"]
    assert a.kind == "can" and a.emulated and a["interface"] == "hil_virtual"
    assert a["channel"] != b["channel"]  # two harnesses never hear each other
    assert emulated_devices(CAN0, "r1")["can0"]["channel"] == emulated_devices(CAN0, "r1")["can0"]["channel"]
    ctx = NodeContext("x", devices=emulated_devices(CAN0))
    assert ctx.devices["can0"].get("fd") is False


@pytest.mark.parametrize("cls", [MotorEncoder, CanBridge, EncoderSpeed])
def test_a_node_types_params_declared_beside_it_keep_the_nested_name(cls):
    """The slice's nodes declare their Params beside the class (compiled, a class body cannot hold one):
    ``cls.Params`` is named as if nested -- what the schema export, ``hil list`` and pickling read."""
    import pickle

    p = cls.Params
    assert (p.__name__, p.__qualname__, p.__module__) == ("Params", f"{cls.__name__}.Params", cls.__module__)
    params = p(**{f: "x" for f in ("device", "dbc") if f in p.__struct_fields__})
    assert pickle.loads(pickle.dumps(params)) == params
