"""MAVSDK — a standard MAVLink API with its own native core, not our code — flies the emulated X3D:
connect, arm, take off to 1.5 m, land and disarm, in real time over UDP on loopback."""

from __future__ import annotations

import asyncio
import subprocess
import sys

import pytest

from tests.conftest import ROOT

mavsdk = pytest.importorskip("mavsdk")


def _free_udp_port() -> int:
    """A loopback UDP port the OS had free a moment ago (the machine is shared: no fixed ports)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def _fly(port: int) -> dict:
    from mavsdk import ComponentType, Configuration
    from mavsdk.asyncio import Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    seen: dict = {}
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as m:
        await m.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await m.first_autopilot(timeout_s=20.0)
        assert system is not None, "MAVSDK saw no autopilot"
        seen["vehicle"] = await system.vehicle_type()
        tel, act = TelemetryAsync(system), ActionAsync(system)
        await act.set_takeoff_altitude(1.5)
        await act.arm()
        async for armed in tel.subscribe_armed():
            seen["armed"] = armed
            break
        await act.takeoff()
        await asyncio.sleep(7.0)
        async for pos in tel.subscribe_position():
            seen["altitude"] = pos.relative_altitude_m
            break
        await act.land()
        for _ in range(100):
            await asyncio.sleep(0.2)
            async for armed in tel.subscribe_armed():
                seen["armed_after_landing"] = armed
                break
            if not seen["armed_after_landing"]:
                break
    return seen


def test_mavsdk_arms_takes_off_and_lands(tmp_path):
    port = _free_udp_port()  # the vehicle mirrors its link there; MAVSDK listens on it
    vehicle = subprocess.Popen([sys.executable, "-m", "hil.cli", "run", str(ROOT / "scenarios/x3d_gcs.yaml"),
                                "--set", "duration=45s", "--set", f'rig.nodes.x3d.params.mirrors=["udpout:127.0.0.1:{port}"]',
                                "--out", str(tmp_path / "run"), "-q"], cwd=ROOT,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        seen = asyncio.run(asyncio.wait_for(_fly(port), 40))
    finally:
        vehicle.terminate()
        out = vehicle.communicate(timeout=30)[0]
    assert "fault" not in out, out
    assert seen["armed"] is True
    assert 1.3 < seen["altitude"] < 1.7, seen
    assert seen["armed_after_landing"] is False
