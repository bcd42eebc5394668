"""A node type states the devices it uses as data (``Node.devices_for(params)``: name -> kind), which
``hil list TYPE`` and ``hil.testing.emulated_rig`` read; it must name exactly what the node's setup asks
``self.device`` for (the manifest validation keeps)."""

from __future__ import annotations

import pytest

from hil.drivers.can.motor_encoder import MotorEncoder
from hil.drivers.fmu.build import fmu_path
from hil.drivers.fmu.node import FmuNode
from hil.node import Node
from hil.scenario import load
from hil.testing import Harness, emulated_rig
from tests.conftest import ROOT, hil_cli

SCENARIOS = ROOT / "scenarios"

SHIPPED = ["motor_speed_pid", "motor_speed_pid_fmu", "x3d_hover", "odometry/square", "force_feedback/trial",
           "can/motor_speed_slcan", "can/bus_faults"]


@pytest.mark.parametrize("name", SHIPPED)
def test_every_node_states_the_devices_its_setup_declares(name):
    loaded = load(SCENARIOS / f"{name}.yaml")
    users = 0
    for spec in loaded.active_nodes:
        stated = loaded.node_classes[spec.name].devices_for(loaded.node_params[spec.name])
        assert stated == loaded.manifests[spec.name]["devices"], spec.name
        users += bool(stated)
    assert users, f"{name}: no node of it uses a device"


def test_an_fmu_states_its_device_and_the_can_devices_of_its_bus_terminals():
    p = FmuNode.Params(device="plant", fmu="dc_motor", bus={"CanChannel": "can0", "Other": "can1"})
    assert FmuNode.devices_for(p) == {"plant": "fmu", "can0": "can", "can1": "can"}
    assert FmuNode.devices_for(FmuNode.Params(fmu="dc_motor")) == {}
    assert Node.devices_for(Node.Params()) == {}


def test_the_harness_emulates_what_a_node_states():
    me = MotorEncoder("motor", MotorEncoder.Params(device="can7"))
    assert emulated_rig(me) == {"can7": {"can": "emulated"}}
    with Harness(me, devices=emulated_rig(me)) as h:
        h.run(until="3ms")
        assert me.manifest()["devices"] == {"can7": "can"} and len(h.published("omega")) == 3  # steps at 0, 1 and 2 ms


def test_hil_list_shows_a_types_devices_and_the_ports_they_give(tmp_path):
    proc = hil_cli("list", "can.motor_encoder", "--param", "device=can3")
    assert proc.returncode == 0, proc.stderr
    devices = proc.stdout[proc.stdout.index("devices"):proc.stdout.index("ports")]
    assert "can3" in devices and "can " in devices
    assert "omega" in proc.stdout[proc.stdout.index("ports"):]
    fmu = hil_cli("list", "fmu", "--param", f"fmu={fmu_path('dc_motor')}")
    assert fmu.returncode == 0 and "devices" not in fmu.stdout and "omega" in fmu.stdout
