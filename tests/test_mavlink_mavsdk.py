"""MAVSDK — a standard MAVLink API with its own native core, not our code — as a ground station of the
emulated X3D (``scenarios/x3d_gcs.yaml`` in real time over UDP on loopback): health and GPS, parameters of
both types, a mission uploaded, downloaded and flown, goto, offboard in every frame, return to launch and
kill, and the vehicle's tlog. One vehicle and one MAVSDK connection serve the module; the tests run in
order, each starting where the one before left the vehicle."""

from __future__ import annotations

import asyncio
import math
import subprocess
import sys
import time

import pytest

from tests.conftest import ROOT, free_udp_port

mavsdk = pytest.importorskip("mavsdk")

HOME = (47.397742, 8.545594, 488.0)


def _offset(north: float, east: float) -> tuple[float, float]:
    return (HOME[0] + math.degrees(north / 6_378_137.0),
            HOME[1] + math.degrees(east / (6_378_137.0 * math.cos(math.radians(HOME[0])))))


class Gcs:
    """The vehicle process, a MAVSDK connection to it, and one event loop for the module's coroutines."""

    def __init__(self, out, scenario=ROOT / "scenarios/x3d_gcs.yaml", duration="150s"):
        """``scenario`` runs in real time with its node ``x3d`` mirroring its link to MAVSDK."""
        self.out = out
        self.started = time.time()
        port = free_udp_port()  # the vehicle mirrors its link there; MAVSDK listens on it
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "hil.cli", "run", str(scenario), "--set", f"duration={duration}",
             "--set", f'rig.nodes.x3d.params.mirrors=["udpout:127.0.0.1:{port}"]',
             "--set", "rig.devices.x3d.options={}",  # not the scenario's fixed link ports 14580/14570
             "--out", str(out), "-q"],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.loop = asyncio.new_event_loop()
        self.output = ""
        try:
            self.run(self._connect(port), 30)
        except BaseException:
            self.close()
            raise

    async def _connect(self, port):
        from mavsdk import ComponentType, Configuration
        from mavsdk.asyncio import Mavsdk
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.mission import MissionAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync
        from mavsdk.asyncio.plugins.param import ParamAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        self.mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        m = await self.mavsdk.__aenter__()
        await m.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await m.first_autopilot(timeout_s=20.0)
        assert system is not None, "MAVSDK saw no autopilot"
        self.system = system
        self.tel, self.action, self.param = TelemetryAsync(system), ActionAsync(system), ParamAsync(system)
        self.mission, self.offboard = MissionAsync(system), OffboardAsync(system)

    def run(self, coro, timeout):
        return self.loop.run_until_complete(asyncio.wait_for(coro, timeout))

    async def first(self, stream):
        async for v in stream:
            return v

    async def until(self, stream_fn, pred, timeout):
        async def wait():
            async for v in stream_fn():
                if pred(v):
                    return v
        return await asyncio.wait_for(wait(), timeout)

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.terminate()
            self.output = self.proc.communicate(timeout=30)[0]
        return self.output

    def close(self):
        try:
            if hasattr(self, "mavsdk"):
                self.loop.run_until_complete(self.mavsdk.__aexit__(None, None, None))
        finally:
            self.loop.close()
            self.stop()


@pytest.fixture(scope="module")
def gcs(tmp_path_factory):
    g = Gcs(tmp_path_factory.mktemp("mavsdk") / "run")
    yield g
    g.close()


def test_health_gps_home_and_battery(gcs):
    async def go():
        health = await gcs.until(gcs.tel.subscribe_health, lambda h: h.is_armable, 10)
        assert health.is_global_position_ok and health.is_home_position_ok
        gps = await gcs.until(gcs.tel.subscribe_gps_info, lambda g: g.num_satellites > 0, 10)
        assert gps.fix_type.name == "FIX_3D"
        home = await gcs.first(gcs.tel.subscribe_home())
        assert abs(home.latitude_deg - HOME[0]) < 1e-6 and abs(home.absolute_altitude_m - HOME[2]) < 0.01
        battery = await gcs.until(gcs.tel.subscribe_battery, lambda b: b.remaining_percent > 0, 10)
        assert 14 < battery.voltage_v < 17
    gcs.run(go(), 30)


def test_parameters_of_both_types(gcs):
    from mavsdk.plugins.param import ParamError

    async def go():
        p = gcs.param
        assert await p.get_param_int("NAV_DLL_ACT") == 3
        await p.set_param_int("NAV_DLL_ACT", 2)  # the link-loss failsafe: return
        assert await p.get_param_int("NAV_DLL_ACT") == 2
        with pytest.raises(ParamError):
            await p.set_param_float("NAV_DLL_ACT", 1.0)  # the wrong type
        assert await p.get_param_int("NAV_DLL_ACT") == 2
        await p.set_param_float("MPC_XY_CRUISE", 4.0)
        assert abs(await p.get_param_float("MPC_XY_CRUISE") - 4.0) < 1e-6
        with pytest.raises(ParamError):
            await p.set_param_int("MPC_XY_CRUISE", 3)
        await p.set_param_int("NAV_DLL_ACT", 3)
    gcs.run(go(), 30)


def test_mission_uploaded_downloaded_and_flown(gcs):
    from mavsdk.plugins.mission import MissionItem, MissionPlan

    def item(north, east, alt, action=MissionItem.VehicleAction.NONE, speed=None):
        lat, lon = _offset(north, east)
        return MissionItem(lat, lon, alt, speed, False, None, None, MissionItem.CameraAction.NONE, None, None, 0.5,
                           None, None, action)

    plan = MissionPlan([item(0, 0, 2.0, MissionItem.VehicleAction.TAKEOFF), item(3, 0, 2.0, speed=3.0),
                        item(3, 2, 2.5)])

    async def go():
        await gcs.mission.clear_mission()
        await gcs.mission.upload_mission(plan)
        back = await gcs.mission.download_mission()
        assert len(back.mission_items) == 3
        assert abs(back.mission_items[2].relative_altitude_m - 2.5) < 1e-3
        await gcs.action.arm()
        await gcs.mission.start_mission()
        await gcs.until(gcs.mission.subscribe_mission_progress, lambda p: p.current == p.total, 30)
        for _ in range(100):
            if await gcs.mission.is_mission_finished():
                break
            await asyncio.sleep(0.1)
        pos = await gcs.first(gcs.tel.subscribe_position_velocity_ned())
        assert abs(pos.position.north_m - 3) < 0.6 and abs(pos.position.east_m - 2) < 0.6, pos
        assert await gcs.mission.is_mission_finished()
    gcs.run(go(), 45)


def test_mission_with_loiter_time_holds_there(gcs):
    """MAVSDK turns ``loiter_time_s`` into a MAV_CMD_NAV_DELAY item after the waypoint (MAV_FRAME_MISSION);
    PX4 flies it by holding the waypoint for param1 seconds."""
    from mavsdk.plugins.mission import MissionItem, MissionPlan

    def item(north, east, alt, loiter=None):
        lat, lon = _offset(north, east)
        return MissionItem(lat, lon, alt, None, False, None, None, MissionItem.CameraAction.NONE, loiter, None, 0.3,
                           None, None, MissionItem.VehicleAction.NONE)

    async def go():
        await gcs.mission.upload_mission(MissionPlan([item(3, 2, 2.5), item(1, 2, 2.5, loiter=3.0)]))
        await gcs.mission.start_mission()
        loop = asyncio.get_running_loop()
        await gcs.until(gcs.tel.subscribe_position_velocity_ned,
                        lambda p: math.hypot(p.position.north_m - 1, p.position.east_m - 2) < 0.3, 20)
        arrived = loop.time()
        while not await gcs.mission.is_mission_finished():
            pos = (await gcs.first(gcs.tel.subscribe_position_velocity_ned())).position
            assert math.hypot(pos.north_m - 1, pos.east_m - 2) < 0.5, pos  # holding there meanwhile
            await asyncio.sleep(0.1)
        assert loop.time() - arrived > 2.5  # (the waypoint is reached within 0.3 m; the delay then runs 3 s)
    gcs.run(go(), 30)


def test_goto_location(gcs):
    async def go():
        lat, lon = _offset(-1.0, 0.0)
        await gcs.action.goto_location(lat, lon, HOME[2] + 3.0, 0.0)
        pos = await gcs.until(gcs.tel.subscribe_position_velocity_ned,
                              lambda p: math.hypot(p.position.north_m + 1, p.position.east_m) < 0.3
                              and abs(p.position.down_m + 3) < 0.3, 20)
        assert pos.position.down_m < -2.5
    gcs.run(go(), 25)


def test_offboard_in_every_frame(gcs):
    from mavsdk.plugins.offboard import (AccelerationNed, Attitude, AttitudeRate, PositionGlobalYaw, PositionNedYaw,
                                         VelocityBodyYawspeed, VelocityNedYaw)

    async def active():
        await asyncio.sleep(1.0)
        assert await gcs.offboard.is_active()
        mode = await gcs.first(gcs.tel.subscribe_flight_mode())
        assert mode.name == "OFFBOARD", mode

    async def go():
        o = gcs.offboard
        await o.set_position_ned(PositionNedYaw(-1.0, 0.0, -3.0, 0.0))
        await o.start()
        await active()
        start = (await gcs.first(gcs.tel.subscribe_position_velocity_ned())).position
        await o.set_velocity_body(VelocityBodyYawspeed(1.0, 0.0, 0.0, 0.0))  # heading north: forward is north
        await active()
        moved = (await gcs.first(gcs.tel.subscribe_position_velocity_ned())).position
        assert moved.north_m - start.north_m > 0.4 and abs(moved.east_m - start.east_m) < 0.3
        await o.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
        await active()
        lat, lon = _offset(0.0, 0.0)
        await o.set_position_global(PositionGlobalYaw(lat, lon, 3.0, 0.0, PositionGlobalYaw.AltitudeType.REL_HOME))
        await active()
        await o.set_acceleration_ned(AccelerationNed(0.0, 0.0, 0.0))
        await active()
        await o.set_attitude(Attitude(0.0, 0.0, 0.0, 0.5))
        await active()
        await o.set_attitude_rate(AttitudeRate(0.0, 0.0, 0.0, 0.5))
        await active()
        await o.set_position_ned(PositionNedYaw(0.0, 0.0, -3.0, 0.0))
        await active()
        await o.stop()
    gcs.run(go(), 30)


def test_return_to_launch_climbs_to_its_altitude_lands_and_disarms(gcs):
    """PX4's RTL_RETURN_ALT (MAVSDK's get/set_return_to_launch_altitude): the return climbs to it where the
    vehicle is, flies home at that altitude, lands and disarms."""
    async def go():
        assert await gcs.action.get_return_to_launch_altitude() == pytest.approx(60.0)  # PX4's default
        await gcs.action.set_return_to_launch_altitude(5.0)
        assert await gcs.action.get_return_to_launch_altitude() == pytest.approx(5.0)
        lat, lon = _offset(3.0, 0.0)
        await gcs.action.goto_location(lat, lon, HOME[2] + 3.0, 0.0)
        start = (await gcs.until(gcs.tel.subscribe_position_velocity_ned,
                                 lambda p: math.hypot(p.position.north_m - 3, p.position.east_m) < 0.2, 20)).position
        await gcs.action.return_to_launch()
        highest = None  # the track: still over the start while below the return altitude
        async for p in gcs.tel.subscribe_position_velocity_ned():
            pos = p.position
            if -pos.down_m < 4.0 and highest is None:
                assert math.hypot(pos.north_m - start.north_m, pos.east_m - start.east_m) < 0.5, pos
            if -pos.down_m > 4.5:
                highest = max(highest or 0.0, -pos.down_m)
            if highest is not None and math.hypot(pos.north_m, pos.east_m) < 0.5:
                break
        assert highest > 4.5
        # over home it descends and lands in RETURN, as PX4 (no LAND mode on the way: was LAND before)
        assert (await gcs.first(gcs.tel.subscribe_flight_mode())).name == "RETURN_TO_LAUNCH"
        await gcs.until(gcs.tel.subscribe_armed, lambda armed: not armed, 30)
        pos = (await gcs.first(gcs.tel.subscribe_position_velocity_ned())).position
        assert math.hypot(pos.north_m, pos.east_m) < 0.5 and abs(pos.down_m) < 0.1
    gcs.run(go(), 45)


def test_kill_during_takeoff_and_the_next_arm_stays_on_the_ground(gcs):
    """Killed while still climbing in TAKEOFF, the vehicle drops, disarmed, back in the mode it was in before
    the takeoff (PX4 since PR 25735: takeoff is never the mode after disarming), so a plain arm does not climb."""
    async def go():
        await gcs.action.set_takeoff_altitude(1.5)
        await gcs.action.arm()
        await gcs.action.takeoff()
        await gcs.until(gcs.tel.subscribe_position, lambda p: p.relative_altitude_m > 1.0, 15)
        assert (await gcs.first(gcs.tel.subscribe_flight_mode())).name == "TAKEOFF"
        await gcs.action.kill()
        await gcs.until(gcs.tel.subscribe_armed, lambda armed: not armed, 3)
        await gcs.until(gcs.tel.subscribe_position, lambda p: p.relative_altitude_m < 0.05, 5)
        mode = await gcs.until(gcs.tel.subscribe_flight_mode, lambda m: m.name != "TAKEOFF", 3)
        assert mode.name == "HOLD", mode
        await gcs.action.arm()
        await asyncio.sleep(2.0)
        assert (await gcs.first(gcs.tel.subscribe_position())).relative_altitude_m < 0.1
        await gcs.action.disarm()
    gcs.run(go(), 30)


def test_the_vehicle_wrote_a_tlog_and_no_fault(gcs):
    from pymavlink import mavutil

    out = gcs.stop()
    assert "fault" not in out, out
    # the vehicle's refusals reach the console (one line a kind, with the count), as CAN warnings do
    assert "warning: MAVLink device 'x3d': PARAM_SET refused 2 times (first: NAV_DLL_ACT is INT32" in out, out
    log = mavutil.mavlink_connection(str(gcs.out / "mavlink" / "x3d.tlog"), dialect="common")
    kinds, stamps = set(), []
    while (m := log.recv_match()) is not None:
        kinds.add(m.get_type())
        stamps.append(m._timestamp)
    # a real-time run's tlog is stamped with the wall clock, as MAVProxy's (not simulated time from 1970)
    assert gcs.started - 5 < stamps[0] <= stamps[-1] < time.time() + 1, (stamps[0], stamps[-1], gcs.started)
    # what MAVSDK sent and what the vehicle answered, both in the vehicle's own log
    assert {"PARAM_SET", "MISSION_ITEM_INT", "SET_POSITION_TARGET_LOCAL_NED", "COMMAND_LONG"} <= kinds, kinds
    assert {"HEARTBEAT", "MISSION_ITEM_REACHED", "GPS_RAW_INT", "BATTERY_STATUS"} <= kinds, kinds
