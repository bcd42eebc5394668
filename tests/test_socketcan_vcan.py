"""SocketCAN through the kernel's virtual CAN driver (``vcan``), where the kernel has it: python-can's
``socketcan`` interface on a vcan interface made for the test, and the motor speed loop closed over it in
real time (the emulated motor ECU and hil's bridge on one kernel bus). Needs root and the vcan module; without
them every test here skips, saying why (this machine's kernel has no vcan module)."""

from __future__ import annotations

import os
import shutil
import subprocess

import can
import pytest

from tests.conftest import ROOT, hil_cli, real_time_run
from tests.motor_loop import check_motor_loop, loop_closed


@pytest.fixture(scope="module")
def vcan():
    if shutil.which("ip") is None:
        pytest.skip("no `ip` command (iproute2): cannot make a vcan interface")
    name = f"vcanh{os.getpid() % 100000}"  # (at most 15 characters) one per test process
    made = subprocess.run(["ip", "link", "add", "dev", name, "type", "vcan"], capture_output=True, text=True)
    if made.returncode != 0:
        pytest.skip(f"SocketCAN vcan unavailable: `ip link add dev {name} type vcan` says "
                    f"{(made.stderr or made.stdout).strip()!r} (no vcan module in this kernel, or not root)")
    try:
        subprocess.run(["ip", "link", "set", "up", name], check=True, capture_output=True)
        yield name
    finally:
        subprocess.run(["ip", "link", "del", name], capture_output=True)


def test_python_can_socketcan_frames_cross_the_kernel_bus(vcan):
    a = can.Bus(interface="socketcan", channel=vcan)
    b = can.Bus(interface="socketcan", channel=vcan)
    try:
        a.send(can.Message(arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False))
        a.send(can.Message(arbitration_id=0x18FEC900, data=bytes(8), is_extended_id=True))
        got = [b.recv(2.0), b.recv(2.0)]
        assert [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in got] == [
            (0x123, False, b"\x01\x02"), (0x18FEC900, True, bytes(8))]
        assert a.recv(0.1) is None  # a socket does not hear itself (receive_own_messages off)
    finally:
        a.shutdown()
        b.shutdown()


def test_motor_speed_loop_closes_over_socketcan_vcan_in_real_time(vcan, tmp_path):
    """scenarios/motor_speed_pid.yaml with its one-line swap to a real bus (``can0: socketcan``), the emulated
    motor ECU kept on it as a peer on the kernel bus."""
    def attempt(i):
        out = tmp_path / f"run{i}"
        res = hil_cli("run", ROOT / "scenarios/motor_speed_pid.yaml", "--clock", "realtime", "--out", out, "-q",
                      "--set", f"rig.devices.can0={{can: socketcan, channel: {vcan}}}",
                      "--set", "rig.nodes.motor.emulates=null",
                      "--set", "realtime.max_late_steps=100%", timeout=120)  # (the loop, not the pacing)
        assert res.returncode in (0, 1), res.stdout + res.stderr
        at10, at20, at5 = check_motor_loop(out, "can0.bridge", "can0.motor")
        print(f"motor_speed_pid over {vcan}: checks {'PASSED' if res.returncode == 0 else 'FAILED'}; motor speed "
              f"{at10:.2f} / {at20:.2f} / {at5:.2f} rad/s (refs 10 / 20 / 5)")
        return at10, at20, at5

    assert loop_closed(*real_time_run(attempt, lambda r: loop_closed(*r)))
