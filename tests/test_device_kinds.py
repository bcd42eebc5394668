"""The device base's contract, kind by kind: ``hil.testing.check_device_kind`` (a sender and a receiver on one
device, in one process and across processes: the batches the receiver is handed are identical step by step)
on the example kind of the guide (docs/examples/udp_datagram.py), on can and on mavlink; and the check shown
able to fail on a kind that breaks the contract."""

from typing import Literal

import can
import msgspec
import pytest

from docs.examples.udp_datagram import UdpDatagramDevice
from hil import devices
from hil.exchange import Datagrams
from hil.node import StallError
from hil.testing import _compare_batches, check_device_kind

#: The kinds these tests register (for this module's tests only: other tests list the kinds hil knows).
KINDS = {"udp_datagram": "docs.examples.udp_datagram:UdpDatagramDevice",
         "udp_uncarried": "tests.test_device_kinds:UdpNotCarried",
         "bad_address": "tests.test_device_kinds:BadAddress",
         "plain_refusing": "tests.test_device_kinds:PlainRefusing"}


@pytest.fixture(autouse=True)
def registered(monkeypatch):
    """The kinds above, registered as a plugin author would (inherited by the node processes), then gone."""
    monkeypatch.setattr(devices, "_REGISTERED", dict(devices._REGISTERED))
    monkeypatch.setattr(devices, "_LOADED", dict(devices._LOADED))
    monkeypatch.setenv(devices.REGISTERED_ENV, "")
    for name, target in KINDS.items():
        devices.register(name, target)


def datagram(i, k):
    return f"{i}:{k}".encode()


def described(d):
    return [d.t_ns, d.sender, d.payload.decode()]


def test_the_example_kind_is_deterministic_across_layouts():
    check_device_kind({"udp_datagram": "emulated"}, "tests.test_device_kinds:datagram",
                      describe="tests.test_device_kinds:described", senders=2, count=3)


class UncarriedConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    udp_uncarried: Literal["emulated"]


class UdpNotCarried(UdpDatagramDevice):
    """The example with its traffic on the multicast group across processes (the framework carries nothing):
    hold-back and the order by stamp and sender are what make it deterministic."""

    name, Config = "udp_uncarried", UncarriedConfig

    def handle(self, device, node, **options):
        h = super().handle(device, node, **options)
        h.carries = False
        return h




def test_the_example_kind_on_its_own_sockets_across_processes():
    check_device_kind({"udp_uncarried": "emulated"}, "tests.test_device_kinds:datagram",
                      describe="tests.test_device_kinds:described", senders=2, count=3)


def can_frame(i, k):
    return can.Message(arbitration_id=0x100 + i, is_extended_id=False, data=bytes([k % 256, i]))


def can_described(m):
    return [m.arbitration_id, m.data.hex(), round(m.timestamp * 1e9)]


def test_can_is_deterministic_across_layouts():
    check_device_kind({"can": "emulated"}, "tests.test_device_kinds:can_frame",
                      describe="tests.test_device_kinds:can_described", senders=2, count=2)


def mavlink_heartbeat(i, k):
    from pymavlink.dialects.v20 import common as mavlink

    mav = mavlink.MAVLink(None, 1, 1)
    mav.seq = k % 256
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, k, 0, 3).pack(mav)


def mavlink_described(unit):
    return [[m.get_type(), m.get_seq(), m.custom_mode] for m in unit]


def test_mavlink_is_deterministic_across_layouts():
    check_device_kind({"mavlink": "emulated"}, "tests.test_device_kinds:mavlink_heartbeat",
                      describe="tests.test_device_kinds:mavlink_described", count=2,
                      sender_options={"role": "vehicle"}, receiver_options={"role": "driver"})


def test_the_check_names_the_first_differing_step():
    a = [(0, []), (1_000_000, [[0, "s", "x"]]), (2_000_000, [[1_000_000, "s", "y"]])]
    b = [(0, []), (1_000_000, [[0, "s", "x"]]), (2_000_000, [])]
    with pytest.raises(AssertionError, match=r"step 2 \(t=2000000 ns\) differs between layouts inproc and procs"):
        _compare_batches({"inproc": a, "procs": b}, per_step=1)
    with pytest.raises(AssertionError, match="handed 1 messages, not the 2 sent before the last step"):
        _compare_batches({"inproc": b, "procs": b}, per_step=1)


class BadAddressConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    bad_address: str


class BadAddress(UdpDatagramDevice):
    """A kind whose resolve fails on the address it is given, and whose handle fails to open on "refuse"."""

    name, Config = "bad_address", BadAddressConfig

    def resolve(self, device, config, run):
        if config.bad_address == "nowhere":
            raise ValueError("cannot resolve host 'nowhere'")
        return super().resolve(device, config, run)

    def handle(self, device, node, **options):
        h = super().handle(device, node, **options)
        h._open = lambda: (_ for _ in ()).throw(OSError("address already in use"))
        return h



class PlainRefusingConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    plain_refusing: str


class PlainRefusing(UdpDatagramDevice):
    """A kind whose own ``open`` (not the device base's) fails: the framework names node and device alike."""

    name, Config = "plain_refusing", PlainRefusingConfig

    def open(self, handle):
        raise OSError("no such serial port")


GUARDED = """name: guarded
duration: 5ms
rig:
  devices:
    dev: {{bad_address: {address}}}
  nodes:
    - {{name: tx, type: "hil.testing:ConformanceSender", period: 1ms,
       params: {{device: dev, message: "tests.test_device_kinds:datagram"}}}}
"""


def test_a_bad_address_is_a_scenario_error_at_the_device_and_a_failed_open_names_node_and_device(write_scenario):
    from tests.conftest import hil_cli

    bad = hil_cli("validate", write_scenario(GUARDED.format(address="nowhere")))
    assert bad.returncode == 2, bad.stderr
    assert "s.yaml:5" in bad.stderr and "cannot resolve host 'nowhere'" in bad.stderr, bad.stderr
    assert "Traceback" not in bad.stderr
    failed = hil_cli("run", write_scenario(GUARDED.format(address="refuse")), "-q")
    assert failed.returncode == 3, failed.stderr
    assert "node 'tx' failed opening device 'dev': OSError: address already in use" in failed.stdout + failed.stderr
    plain = hil_cli("run", write_scenario(GUARDED.format(address="x").replace("bad_address", "plain_refusing")), "-q")
    assert plain.returncode == 3, plain.stderr
    assert "node 'tx' failed opening device 'dev': OSError: no such serial port" in plain.stdout + plain.stderr


class Bus(list):
    """An in-process broadcast medium: every handle's inbox gets every message, the sender's too (echoes)."""


class OnBus(Datagrams):
    echoes = True

    def __init__(self, bus, owner):
        super().__init__("bus0", owner=owner)
        self.bus, self.inbox = bus, []
        bus.append(self)

    def _write(self, data):
        for h in self.bus:
            h.inbox.append(data)
        return True

    def _read(self, timeout_s):
        return self.inbox.pop(0) if self.inbox else None

    def _more(self):
        return False  # in memory: what was sent is in


def test_the_base_counts_holds_back_drops_echoes_orders_and_stalls():
    bus = Bus()
    a, b, r = OnBus(bus, "a"), OnBus(bus, "b"), OnBus(bus, "r")
    b.send(b"b0", 0)
    a.send(b"a1", 1_000_000)  # a is already at the next step: it arrives first, but waits for it
    a.send(b"a0", 0)  # (out of order on purpose: a late message of the previous step)
    r.send(b"r0", 0)  # r's own: an echo, counted, never handed over
    r.sync(2, 1.0, t_ns=1_000_000)  # the others had sent 2 before this step (b0, and one of a's)
    assert [(d.t_ns, d.sender, d.payload) for d in r.receive()] == [(0, "a", b"a0"), (0, "b", b"b0")]
    assert r.taken == 3 and r.sent == 1  # two of the others' and its echo
    r.sync(3, 1.0, t_ns=2_000_000)
    assert [d.payload for d in r.receive()] == [b"a1"]
    with pytest.raises(StallError, match=r"waiting for 1 more messages on device 'bus0' \(have 4 of 5, own echoes "):
        r.sync(4, 1.0, t_ns=3_000_000)
    b.inbox.append(b"not a frame")  # (b's inbox also holds what everybody sent: it never synced)
    b.sync(1, 1.0, t_ns=1_000_000)
    assert b.bad == 0 and [d.payload for d in b.receive()] == [b"a0"]  # its own b0 dropped as an echo
    b.sync(3, 1.0, t_ns=2_000_000)
    assert [d.payload for d in b.receive()] == [b"r0", b"a1"]  # by stamp (r0 at 0, a1 at 1 ms)
    with pytest.raises(StallError):
        b.sync(4, 1.0, t_ns=3_000_000)
    assert b.bad == 1  # a datagram that is not a frame: counted, skipped


def test_carried_traffic_is_delivered_as_counted_and_held_back_by_its_stamps():
    bus = Bus()
    a, r = OnBus(bus, "a"), OnBus(bus, "r")
    assert a.carry() and r.carry()
    a.send(b"x", 0)
    a.send(b"y", 1_000_000)
    data = a.carried()
    assert a.carried() is None  # taken
    with pytest.raises(ValueError, match="2 messages where 'a' counts 3"):
        r.deliver("a", data, 3)
    with pytest.raises(ValueError):
        r.deliver("a", b"[[0, 1]]", 1)
    r.deliver("a", data, 2)
    r.sync(1, 1.0, t_ns=1_000_000)  # what the group still brings (a's own datagrams) is no part of it
    assert [(d.t_ns, d.sender, d.payload) for d in r.receive()] == [(0, "a", b"x")]
    r.sync(2, 1.0, t_ns=2_000_000)
    assert [d.payload for d in r.receive()] == [b"y"]
    with pytest.raises(StallError, match="counted by the other nodes' acknowledgements were not in them"):
        r.sync(3, 1.0, t_ns=3_000_000)
