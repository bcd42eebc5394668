"""MAVLink over a real serial line without hardware: two pseudo-terminals joined by socat (tests/ptys.py),
the emulated X3D served on one end (``serve: serial:/dev/pts/M:921600``), and on the other hil's own driver
(``mavlink: serial:/dev/pts/N:921600``), a raw pymavlink ground station, or MAVSDK. Everything goes through
the kernel's tty layer: raw mode, the baud rate, MAVLink frames split across reads, a line that hangs up.
Real runs are the real ``hil run`` in real time; each waits under a watchdog timeout."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import termios
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from hil.drivers.mavlink.endpoint import MavEndpoint
from hil.drivers.mavlink.link import LinkError, SerialTransport, open_link
from hil.record import iter_messages, read_samples
from tests.conftest import ROOT, hil_cli, real_time_run
from tests.ptys import PtyPair

BAUD = 921600


@pytest.fixture
def pair():
    with PtyPair() as p:
        yield p


def _frame(seq: int = 0) -> bytes:
    mav = M.MAVLink(None, 1, 1)
    mav.seq = seq
    return M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 0, 0, M.MAV_STATE_STANDBY,
                                       3).pack(mav)


def _drain(ep: MavEndpoint, wait_s: float = 0.3) -> list:
    """Poll until something arrives (bounded), then what the endpoint parsed."""
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline and not ep.poll():
        time.sleep(0.005)
    ep.poll()
    return ep.take(0)


def test_serial_line_is_raw_at_the_baud_rate(pair):
    t = open_link(f"serial:{pair.a}:{BAUD}")
    try:
        assert isinstance(t, SerialTransport) and not t.datagram
        iflag, oflag, cflag, lflag, ispeed, ospeed, cc = termios.tcgetattr(t.fileno())
        assert not lflag & (termios.ICANON | termios.ECHO | termios.ECHONL | termios.ISIG | termios.IEXTEN)
        assert not oflag & termios.OPOST  # no \n -> \r\n on the way out
        assert not iflag & (termios.ICRNL | termios.INLCR | termios.IXON | termios.ISTRIP)  # bytes as sent
        assert cflag & termios.CSIZE == termios.CS8 and not cflag & termios.PARENB
        assert ispeed == ospeed == termios.B921600
        assert cc[termios.VMIN] == 0 and cc[termios.VTIME] == 0  # reads never block
        with pytest.raises(LinkError, match=pair.a):  # opened exclusively: a second program would take bytes
            open_link(f"serial:{pair.a}:{BAUD}")
    finally:
        t.close()


def test_frames_split_across_reads_and_garbage_between_them(pair):
    """A frame arrives in pieces (a UART hands over what it has): it is parsed once whole, never early; two
    frames in one read are two messages; bytes between frames are counted, and the next frame still parses."""
    ep = MavEndpoint(open_link(f"serial:{pair.a}:{BAUD}"), device="line", system_id=255, component_id=190,
                     virtual=False)
    fd = os.open(pair.b, os.O_RDWR | os.O_NOCTTY)
    try:
        f0 = _frame(0)
        os.write(fd, f0[:5])
        assert _drain(ep, 0.2) == []
        os.write(fd, f0[5:11])
        assert _drain(ep, 0.2) == []
        os.write(fd, f0[11:])
        got = _drain(ep)
        assert [m.get_type() for m in got] == ["HEARTBEAT"] and got[0].get_seq() == 0
        os.write(fd, _frame(1) + b"\x00garbage\xff\x13" + _frame(2))
        got = _drain(ep)
        time.sleep(0.05)
        got += _drain(ep, 0.05)
        assert [m.get_seq() for m in got] == [1, 2]
        stats = ep.stats()
        assert stats.packets_rx == 3 and stats.bad_prefix + stats.bad_length > 0 and stats.bad_crc == 0
        assert stats.bytes_rx == 3 * len(f0) + 10
        # and the other way: what we send arrives byte for byte (no CR/LF translation on a raw line)
        out = _frame(7) + b"\r\n\n\r"
        assert ep.transport.send(out)
        back = b""
        deadline = time.monotonic() + 2
        while len(back) < len(out) and time.monotonic() < deadline:
            back += os.read(fd, 1024)
        assert back == out
    finally:
        os.close(fd)
        ep.close()


def test_a_line_that_hangs_up_is_an_error_naming_the_device(pair):
    t = open_link(f"serial:{pair.a}:{BAUD}")
    try:
        assert t.recv() is None  # empty, not gone
        pair.hang_up()
        with pytest.raises(LinkError, match=f"serial device {pair.a} is gone"):
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline:
                t.recv()
                time.sleep(0.01)
        with pytest.raises(LinkError, match=pair.a):
            t.send(_frame())
    finally:
        t.close()
    with pytest.raises(LinkError, match=f"cannot open serial port {pair.a}"):  # gone for good
        open_link(f"serial:{pair.a}:{BAUD}")


def _serial_run(pair, out, *extra):
    return hil_cli("run", ROOT / "scenarios/x3d_hover_serial.yaml", "--out", out, "-q",
                   "--set", f"rig.devices.sim.serve=serial:{pair.a}:{BAUD}",
                   "--set", f"rig.devices.x3d.mavlink=serial:{pair.b}:{BAUD}",
                   "--set", "realtime.max_late_steps=100%", *extra, timeout=120)  # (the line, not the pacing)


def test_hil_driver_flies_the_emulated_x3d_over_a_serial_line_in_real_time(tmp_path):
    """scenarios/x3d_hover_serial.yaml: arm, takeoff, offboard hold, every message through two ttys."""
    def attempt(i):
        with PtyPair() as pair:
            return _serial_run(pair, tmp_path / f"run{i}")

    res = real_time_run(attempt, lambda r: r.returncode == 0)
    assert res.returncode == 0, res.stdout + res.stderr
    out = next(p for p in sorted(tmp_path.iterdir()) if (p / "recording.mcap").exists() and
               "PASSED" in (p / "report.md").read_text())
    samples = read_samples(str(out / "recording.mcap"), keep=lambda t: t in ("fc/stats", "x3d/stats"))
    fc, x3d = (json.loads(samples[t][-1][2]) for t in ("fc/stats", "x3d/stats"))
    for s in (fc, x3d):  # a clean line: nothing lost, nothing corrupt, whatever the reads cut
        assert s["packets_rx"] > 100 and s["bad_crc"] == s["bad_prefix"] == s["bad_length"] == 0, s
        assert s["seq_lost"] == 0 and s["truncated"] == 0, s
    assert x3d["packets_rx"] > 300 and fc["packets_rx"] > 500, (fc, x3d)  # setpoints 50 Hz; telemetry ~200/s
    assert (out / "mavlink" / "fc.tlog").stat().st_size > 10_000


def test_a_vanished_line_ends_the_run_with_a_fault_naming_the_device(tmp_path):
    with PtyPair() as pair:
        proc = subprocess.Popen(
            [sys.executable, "-m", "hil.cli", "run", str(ROOT / "scenarios/x3d_hover_serial.yaml"),
             "--out", str(tmp_path / "run"), "-q", "--set", "duration=60s",
             "--set", f"rig.devices.sim.serve=serial:{pair.a}:{BAUD}",
             "--set", f"rig.devices.x3d.mavlink=serial:{pair.b}:{BAUD}"],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            # Flying once the recording has its first chunk (a fixed 3 s wait was too short under load).
            rec, deadline = tmp_path / "run" / "recording.mcap", time.monotonic() + 60
            while not (rec.exists() and next(iter_messages(str(rec)), None)):
                assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()[0]
                time.sleep(0.05)
            pair.hang_up()  # the cable pulled: both ends hang up
            output = proc.communicate(timeout=30)[0]
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert proc.returncode == 3, output
    assert "is gone" in output and (pair.a in output or pair.b in output), output
    assert "Traceback" not in output, output


SERVED = """\
name: served
duration: {duration}
clock: realtime
realtime: {{max_late_steps: 100%}}  # (the line, not the pacing)
rig:
  devices:
    x3d: {{mavlink: emulated, serve: "serial:{path}:921600"}}
  nodes:
    - {{name: x3d, type: mavlink.x3d, emulates: x3d, period: 5ms, params: {{device: x3d, tlog: true}}}}
"""


class ServedX3D:
    """``hil run`` with the emulated X3D alone, served on ``path``; ``stop()`` ends it (SIGTERM, or waits for it
    to end by itself) and returns its exit code and output."""

    def __init__(self, tmp_path, path, duration="120s"):
        scn = tmp_path / "served.yaml"
        scn.write_text(SERVED.format(path=path, duration=duration))
        self.out = tmp_path / "run"
        self.proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "run", str(scn), "--out", str(self.out), "-q"],
                                     cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    def stop(self, terminate: bool = True) -> tuple[int, str]:
        if terminate and self.proc.poll() is None:
            self.proc.terminate()
        try:
            output = self.proc.communicate(timeout=30)[0]
        except subprocess.TimeoutExpired:
            self.proc.kill()
            output = self.proc.communicate()[0]
        return self.proc.returncode, output


def _recv(gcs, kind, pred=lambda m: True, timeout=15.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = gcs.recv_match(type=kind, blocking=True, timeout=0.2)
        if m is not None and pred(m):
            return m
        if time.monotonic() - getattr(gcs, "_hb_t", 0) > 0.5:  # a GCS heartbeat twice a second
            gcs.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            gcs._hb_t = time.monotonic()
    raise AssertionError(f"no {kind} within {timeout} s")


def test_pymavlink_ground_station_flies_the_emulated_x3d_over_a_pty(pair, tmp_path):
    """The emulated X3D on one tty, pymavlink (its own serial link, mavserial) on the other: parameters,
    arm, takeoff, telemetry, land; then the line hangs up and the run ends as a fault naming the device."""
    veh = ServedX3D(tmp_path, pair.a)
    gcs = None
    try:
        gcs = mavutil.mavlink_connection(pair.b, baud=BAUD, source_system=255, source_component=190,
                                         dialect="common")
        hb = _recv(gcs, "HEARTBEAT", lambda m: m.autopilot == M.MAV_AUTOPILOT_PX4, timeout=30)
        assert hb.type == M.MAV_TYPE_QUADROTOR
        gcs.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
        p = _recv(gcs, "PARAM_VALUE", lambda m: m.param_id == "MIS_TAKEOFF_ALT")
        assert abs(p.param_value - 2.5) < 1e-6
        gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 2.0, M.MAV_PARAM_TYPE_REAL32)
        assert _recv(gcs, "PARAM_VALUE", lambda m: m.param_id == "MIS_TAKEOFF_ALT").param_value == 2.0
        gcs.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = _recv(gcs, "COMMAND_ACK", lambda m: m.command == M.MAV_CMD_COMPONENT_ARM_DISARM)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        gcs.mav.command_long_send(1, 1, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
        ack = _recv(gcs, "COMMAND_ACK", lambda m: m.command == M.MAV_CMD_NAV_TAKEOFF)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        _recv(gcs, "LOCAL_POSITION_NED", lambda m: m.z < -1.9, timeout=20)  # NED: 2 m up
        gcs.mav.command_long_send(1, 1, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
        _recv(gcs, "EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_ON_GROUND, timeout=30)
        _recv(gcs, "HEARTBEAT", lambda m: m.autopilot == M.MAV_AUTOPILOT_PX4 and
              not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, timeout=15)  # disarmed by itself after landing
        assert veh.proc.poll() is None
        pair.hang_up()
        code, output = veh.stop(terminate=False)  # it ends by itself
    finally:
        if gcs is not None:
            gcs.close()
        veh.stop()
    assert code == 3, output
    assert f"serial device {pair.a} is gone" in output and "Traceback" not in output, output
    assert (veh.out / "mavlink" / "x3d.tlog").stat().st_size > 10_000  # what came before the fault is kept


def test_mavsdk_flies_the_emulated_x3d_over_a_pty(pair, tmp_path):
    """MAVSDK's native core on its own serial connection (serial:///dev/pts/N:921600)."""
    pytest.importorskip("mavsdk")
    import asyncio

    from mavsdk import ComponentType, Configuration
    from mavsdk.asyncio import Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    async def until(stream, pred, timeout):
        async def wait():
            async for v in stream:
                if pred(v):
                    return v
        return await asyncio.wait_for(wait(), timeout)

    async def fly():
        async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as m:
            await m.add_any_connection(f"serial://{pair.b}:{BAUD}")
            system = await m.first_autopilot(timeout_s=30.0)
            assert system is not None, "MAVSDK saw no autopilot on the serial line"
            tel, action = TelemetryAsync(system), ActionAsync(system)
            await until(tel.subscribe_health(), lambda h: h.is_armable, 20)
            await action.set_takeoff_altitude(1.5)
            await action.arm()
            await action.takeoff()
            pos = await until(tel.subscribe_position(), lambda p: p.relative_altitude_m > 1.4, 30)
            await action.land()
            await until(tel.subscribe_in_air(), lambda a: not a, 40)
            return pos

    veh = ServedX3D(tmp_path, pair.a)
    loop = asyncio.new_event_loop()
    try:
        pos = loop.run_until_complete(asyncio.wait_for(fly(), 120))
    finally:
        loop.close()
        code, output = veh.stop()
    assert pos.relative_altitude_m > 1.4
    assert code == 130, output  # ended by us (SIGTERM), not a fault


def _hover(out, *extra):
    return hil_cli("run", ROOT / "scenarios/x3d_hover.yaml", "--out", out, "-q", "--set", "duration=3s",
                   "--set", "checks=[]", *extra, timeout=180)


def test_virtual_time_over_a_serial_line_is_bit_identical_to_udp_and_across_layouts(tmp_path):
    """Both ends of one device on a tty pair (``serve`` and ``connect``): the exchange counts frames on the byte
    stream, so x3d_hover's recording through the kernel's ttys is the one it makes over UDP (in memory, inproc),
    byte for byte, in one process and with the vehicle and its driver in processes of their own."""
    res = _hover(tmp_path / "udp")
    assert res.returncode == 0, res.stdout + res.stderr
    for layout in ("inproc", "procs"):
        with PtyPair() as pair:
            line = f'{{mavlink: emulated, serve: "serial:{pair.a}:{BAUD}", connect: "serial:{pair.b}:{BAUD}"}}'
            res = _hover(tmp_path / layout, "--layout", layout, "--set", f"rig.devices.x3d={line}")
        assert res.returncode == 0, res.stdout + res.stderr
        assert (tmp_path / layout / "recording.mcap").read_bytes() == (tmp_path / "udp/recording.mcap").read_bytes(), \
            layout
    samples = read_samples(str(tmp_path / "procs/recording.mcap"), keep=lambda t: t == "x3d/z_enu")
    assert json.loads(samples["x3d/z_enu"][-1][2])["value"] > 0.9  # it flew (took off to 1 m)


def test_a_served_vehicle_names_what_is_missing(pair, tmp_path):
    served = f'{{mavlink: emulated, serve: "serial:{pair.a}:{BAUD}"}}'
    res = _hover(tmp_path / "v", "--set", f"rig.devices.x3d={served}")
    assert res.returncode == 3 and "give the driver's end as connect" in res.stderr, res.stderr
    res = _hover(tmp_path / "r", "--clock", "realtime", "--set", f"rig.devices.x3d={served}")
    assert res.returncode == 3 and "a driver connects to the other end of that link" in res.stderr, res.stderr
    res = hil_cli("validate", ROOT / "scenarios/x3d_hover.yaml", "--set",
                  f'rig.devices.x3d={{mavlink: "udpin:127.0.0.1:0", serve: "serial:{pair.a}"}}')
    assert res.returncode == 2 and "serve is for an emulated vehicle" in res.stderr + res.stdout
