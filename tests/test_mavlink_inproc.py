"""The emulated MAVLink link inside one process: both ends join in memory in virtual time (the same frames,
no socket), an end alone stays on UDP; and a datagram of one frame decoded at once counts exactly as
pymavlink's byte-by-byte framing would."""

from __future__ import annotations

import socket
import time
from unittest import mock

from pymavlink.dialects.v20 import common as M

from hil.drivers.mavlink import codec
from hil.drivers.mavlink.endpoint import VIRTUAL_SIGNING_EPOCH, MavEndpoint
from hil.drivers.mavlink.link import MemoryTransport, UdpTransport
from hil.drivers.mavlink.vehicle import MavlinkVehicle
from hil.drivers.mavlink.x3d import EmulatedX3D
from hil.testing import Harness

KEY = bytes(range(32))


def _pair(run_id, **vehicle):
    veh = EmulatedX3D("x3d", EmulatedX3D.Params(device="x3d", **vehicle))
    drv = MavlinkVehicle("fc", MavlinkVehicle.Params(device="x3d", arm=True, tlog=False))
    h = Harness([veh, drv], devices={"x3d": {"mavlink": "emulated"}}, run_id=run_id,
                periods={"x3d": "5ms", "fc": "10ms"})
    return veh, drv, h


def test_both_ends_in_one_process_join_in_memory_and_free_their_ports():
    veh, drv, h = _pair(f"mem-{time.monotonic_ns()}")
    try:
        h.run(until="2s")
        assert isinstance(veh.ep.transport, MemoryTransport) and isinstance(drv.ep.transport, MemoryTransport)
        # the real protocol all the same: the driver found the vehicle, armed it, counted every frame
        assert drv.target_sys == 1 and veh.pilot.armed and drv.link_ok
        assert drv.ep.counts["packets_rx"] > 300 and veh.ep.counts["packets_rx"] >= 3
        assert drv.ep.counts["seq_lost"] == 0 and veh.ep.counts["seq_lost"] == 0
        assert drv.ep.counts["packets_rx"] == veh.ep.counts["packets_tx"] - len(veh.ep.transport.other.inbox)
        # the UDP sockets were closed: the ports are free again
        vport, dport = veh.ctx.devices["x3d"]["vehicle_port"], veh.ctx.devices["x3d"]["driver_port"]
        for port in (vport, dport):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", port))
            s.close()
    finally:
        h.close()


def test_signed_frames_cross_the_memory_link_and_a_bad_key_is_still_refused():
    veh, drv, h = _pair(f"memsig-{time.monotonic_ns()}", signing_key="both-ends-passphrase")
    drv.params.signing_key = "both-ends-passphrase"
    try:
        h.run(until="1s")
        assert isinstance(drv.ep.transport, MemoryTransport)
        assert drv.ep.mav.signing.goodsig_count > 100 and drv.ep.counts["bad_signature"] == 0
        assert veh.pilot.armed
    finally:
        h.close()
    veh, drv, h = _pair(f"memsig2-{time.monotonic_ns()}", signing_key="the vehicle's key")
    drv.params.signing_key = "another key"
    try:
        h.run(until="1s")
        assert drv.ep.counts["bad_signature"] > 100 and drv.ep.counts["packets_rx"] == 0
        assert not veh.pilot.armed and drv.target_sys == 0
    finally:
        h.close()


def test_an_end_alone_in_its_process_stays_on_udp():
    drv = MavlinkVehicle("fc", MavlinkVehicle.Params(device="x3d", tlog=False))
    h = Harness(drv, devices={"x3d": {"mavlink": "emulated"}}, run_id=f"alone-{time.monotonic_ns()}",
                periods={"fc": "10ms"})
    try:
        h.run(until="50ms")
        assert isinstance(drv.ep.transport, UdpTransport)
    finally:
        h.close()


def _datagrams() -> list[bytes]:
    """Good, signed and broken datagrams, as a vehicle (system 1) would send them."""
    a = M.MAVLink(None, 1, 1)
    signed = M.MAVLink(None, 1, 1)
    signed.signing.secret_key, signed.signing.sign_outgoing, signed.signing.timestamp = KEY, True, VIRTUAL_SIGNING_EPOCH + 10
    wrong = M.MAVLink(None, 1, 1)
    wrong.signing.secret_key, wrong.signing.sign_outgoing, wrong.signing.timestamp = b"\x07" * 32, True, VIRTUAL_SIGNING_EPOCH + 20
    hb = M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 0, 0, 3, 3)
    att = M.MAVLink_attitude_message(1, 0.1, -0.2, 0.3, 0, 0, 0)
    pos = M.MAVLink_local_position_ned_message(2, 1.5, 2.5, -3.0, 0.1, 0, 0)
    out = [hb.pack(a), att.pack(a)]
    bad_crc = bytearray(pos.pack(a))
    bad_crc[-1] ^= 0xFF
    unknown = bytearray(hb.pack(a))
    unknown[7:10] = b"\xff\xff\x7f"
    bad_flags = bytearray(att.pack(a))
    bad_flags[2] = 0x02
    long_len = bytearray(att.pack(a))
    long_len[1] += 1  # the header says one byte more than the datagram has
    out += [bytes(bad_crc), bytes(unknown), bytes(bad_flags), bytes(long_len), pos.pack(a)[:15],
            b"\x00garbage\xff" * 2, att.pack(a) + pos.pack(a), hb.pack(signed), att.pack(signed), pos.pack(wrong),
            M.MAVLink_attitude_message(3, 0, 0, 0, 0, 0, 0).pack(a, force_mavlink1=True), pos.pack(a)]
    return out


def _feed_all(one_frame: bool, key: bytes | None) -> MavEndpoint:
    ep = MavEndpoint(MemoryTransport("test"), device="x3d", system_id=255, component_id=190, key=key,
                     accept_unsigned=False)
    decode_frame = real_decode = codec.decode
    if not one_frame:
        ep._one_frame = lambda data: None  # every datagram through pymavlink's framing (and not the codec's)
    else:
        decode, ep.decoded = ep._one_frame, 0

        def counted(data):
            got = decode(data)
            ep.decoded += got is not None
            return got

        def decode_frame(mav, data, unpack=None):  # (the codec's short way: one good frame)
            got = real_decode(mav, data, unpack)
            ep.decoded += got is not None
            return got

        ep._one_frame = counted
    with mock.patch.object(codec, "ENABLED", one_frame), mock.patch.object(codec, "decode", decode_frame):
        for d in _datagrams():
            ep._feed(d, True)
    return ep


def test_one_frame_decoded_at_once_counts_exactly_as_the_framing():
    for key in (None, KEY):
        fast, framed = _feed_all(True, key), _feed_all(False, key)
        assert fast.counts == framed.counts, key
        assert [(m.get_type(), m.get_seq(), m.to_dict(), bytes(m.get_msgbuf())) for m in fast.inbox] == \
               [(m.get_type(), m.get_seq(), m.to_dict(), bytes(m.get_msgbuf())) for m in framed.inbox]
        c = fast.counts
        assert c["bad_crc"] == 1 and c["unknown_id"] == 1 and c["truncated"] >= 1 and c["bad_prefix"] >= 1
        assert fast.decoded == 8  # the datagrams of exactly one MAVLink 2 frame (bad CRC and signature too)
    assert _feed_all(True, None).counts["packets_rx"] == 9  # no key: every well-formed frame, signed or not
    signed = _feed_all(True, KEY).counts
    assert signed["packets_rx"] == 2 and signed["bad_signature"] == 1  # only the well-signed frames


def test_a_process_group_holding_both_ends_records_what_one_process_does(tmp_path):
    """procs with the vehicle and its driver in one process group (joined in memory there): the recording is
    bit-identical to the inproc run's."""
    from hil.runner import PASSED, run
    from hil.scenario import load
    from tests.conftest import ROOT

    text = (ROOT / "scenarios" / "x3d_hover.yaml").read_text()
    text = text.replace("period: 5ms, params: {device: x3d}}", "period: 5ms, process: mav, params: {device: x3d}}")
    text = text.replace("      type: mavlink.vehicle\n      period: 10ms\n",
                        "      type: mavlink.vehicle\n      period: 10ms\n      process: mav\n")
    text = text.replace("duration: 10s", "duration: 3s")
    text = "\n".join(line for line in text.splitlines() if not line.startswith("  - {name:") or "link up" in line)
    assert text.count("process: mav") == 2
    path = tmp_path / "group.yaml"
    path.write_text(text)
    one = run(load(str(path)), layout="inproc", out_dir=str(tmp_path / "inproc"))
    grouped = run(load(str(path)), layout="procs", out_dir=str(tmp_path / "procs"))
    assert one.exit_code == PASSED and grouped.exit_code == PASSED, (one.error, grouped.error)
    assert (tmp_path / "inproc" / "recording.mcap").read_bytes() == (tmp_path / "procs" / "recording.mcap").read_bytes()
