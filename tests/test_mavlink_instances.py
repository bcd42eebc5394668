"""Several emulated vehicles at once, as PX4 SITL's ``px4 -i N``: an emulated MAVLink device's ``instance: N``
offsets its fixed ports and the vehicle's mirrors as PX4's ``px4-rc.mavlink`` does (bound ports + N, the
offboard API's remote port 14540 + N up to 14549, the GCS port 14550 shared) and makes its system id 1 + N
(PX4's ``rcS``: MAV_SYS_ID = 1 + instance). Checked against PX4's px4-rc.mavlink (release/1.14) and its
multi-vehicle simulation docs (docs.px4.io, "Multi-Vehicle Simulation with JMAVSim")."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from hil.devices import RunInfo
from hil.drivers.mavlink import instance as px4
from hil.drivers.mavlink.device import MavlinkConfig, MavlinkDevice
from tests.conftest import ROOT


def test_instance_offsets_ports_as_px4_does():
    assert [px4.link("udpout:127.0.0.1:14540", n) for n in (0, 1, 9, 12)] == [
        "udpout:127.0.0.1:14540", "udpout:127.0.0.1:14541", "udpout:127.0.0.1:14549", "udpout:127.0.0.1:14549"]
    assert px4.link("udpout:127.0.0.1:14550", 3) == "udpout:127.0.0.1:14550"  # QGroundControl's, shared
    assert px4.link("udpin:127.0.0.1:18570", 2) == "udpin:127.0.0.1:18572"  # a port the vehicle binds
    assert px4.link("serial:/dev/ttyACM0:921600", 2) == "serial:/dev/ttyACM0:921600"
    assert px4.system_id(0) == 1 and px4.system_id(4) == 5
    kind = MavlinkDevice()
    fixed = MavlinkConfig(mavlink="emulated", instance=2, options={"vehicle_port": 14580, "driver_port": 14570})
    got = kind.resolve("x3d", fixed, RunInfo("r", "inproc"))
    assert (got["vehicle_port"], got["driver_port"], got["instance"]) == (14582, 14572, 2)
    chosen = kind.resolve("x3d", MavlinkConfig(mavlink="emulated", instance=2), RunInfo("r", "inproc"))
    assert chosen["instance"] == 2 and chosen["vehicle_port"] != 0  # the OS's free ports, already apart
    for bad in ({"mavlink": "emulated", "instance": 255}, {"mavlink": "emulated", "instance": -1},
                {"mavlink": "udpin:127.0.0.1:14540", "instance": 1}):
        with pytest.raises(ValueError, match="instance"):
            MavlinkConfig(**bad)


def _free_pairs(count: int, tries: int = 50) -> list[int]:
    """``count`` bases b from the OS with b and b + 1 both free (held together while checked)."""
    bases: list[int] = []
    held: list[socket.socket] = []
    try:
        for _ in range(tries):
            a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            a.bind(("127.0.0.1", 0))
            b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                b.bind(("127.0.0.1", a.getsockname()[1] + 1))
            except OSError:
                a.close()
                b.close()
                continue
            held += [a, b]
            bases.append(a.getsockname()[1])
            if len(bases) == count:
                return bases
    finally:
        for s in held:
            s.close()
    pytest.skip("the OS gave no free pair of adjacent loopback UDP ports")


def test_two_instances_of_x3d_gcs_run_at_once_each_on_its_ports_with_its_system_id(tmp_path):
    """Two ``x3d_gcs`` runs at once, instance 0 and 1 (before: the second ended rc 3, "cannot bind UDP"):
    a pymavlink ground station on each one's mirror port hears its own system id and gets its own answers."""
    vport, dport, mport = _free_pairs(3)  # the scenario's fixed ports, from the OS (+1 for instance 1)
    procs, gcs = [], []
    try:
        for n in (0, 1):
            gcs.append(mavutil.mavlink_connection(f"udpin:127.0.0.1:{mport + n}", source_system=255,
                                                  source_component=190, dialect="common"))
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "hil.cli", "run", str(ROOT / "scenarios/x3d_gcs.yaml"), "--set",
                 "duration=60s", "--set", f"rig.devices.x3d.instance={n}",
                 "--set", f"rig.devices.x3d.options={{vehicle_port: {vport}, driver_port: {dport}}}",
                 "--set", f'rig.nodes.x3d.params.mirrors=["udpout:127.0.0.1:{mport}"]',
                 "--out", str(tmp_path / f"i{n}"), "-q"],
                cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
        for n, g in enumerate(gcs):
            hb = g.recv_match(type="HEARTBEAT", blocking=True, timeout=40)
            assert hb is not None, f"instance {n}: no heartbeat ({procs[n].poll()})"
            assert hb.get_srcSystem() == 1 + n and hb.autopilot == M.MAV_AUTOPILOT_PX4
            g.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            g.mav.param_request_read_send(1 + n, 1, b"RTL_RETURN_ALT", -1)
            deadline = time.monotonic() + 10
            pv = None
            while pv is None and time.monotonic() < deadline:
                pv = g.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
            assert pv is not None and pv.get_srcSystem() == 1 + n and pv.param_id == "RTL_RETURN_ALT"
            # nothing of the other vehicle on this port
            for _ in range(50):
                m = g.recv_match(blocking=True, timeout=0.02)
                if m is not None and m.get_type() != "BAD_DATA":
                    assert m.get_srcSystem() == 1 + n, m
        for n, p in enumerate(procs):
            assert p.poll() is None, f"instance {n} ended: {p.communicate()[0]}"
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
            out = p.communicate(timeout=60)[0]
            assert "cannot bind" not in out, out
        for g in gcs:
            g.close()
