"""An FMU's own noise follows the run seed: the x3d plant's ``seed`` parameter is drawn from the node's
``ctx.rng`` unless the scenario sets it, in the ``fmu`` node and in ``mavlink.x3d`` alike, the same in every
layout (drivers/plant/seed.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hil.drivers.plant.build import fmu_path
from hil.drivers.plant.model import FmuModel, load_model_description, read_variables
from hil.drivers.plant.seed import SEED, fmu_seed, with_run_seed
from hil.drivers.plant.variables import Variable
from hil.node import NodeContext
from hil.record.reader import RecordingSignals
from hil.runner import FAILED, PASSED, run
from hil.scenario import load
from tests.conftest import ROOT

WIRED = ROOT / "scenarios" / "x3d_wired.yaml"
LQG = ROOT / "scenarios" / "x3d_lqg.yaml"


def _x3d_variables():
    return read_variables(load_model_description(str(fmu_path("x3d"))))


def test_the_seed_parameter_takes_the_run_seed_unless_the_start_values_set_it():
    v = _x3d_variables()
    assert with_run_seed(v, {"mass": 0.5}, 1234) == {"mass": 0.5, SEED: 1234}
    assert with_run_seed(v, {SEED: 7}, 1234) == {SEED: 7}      # the scenario's own seed wins
    assert with_run_seed(v, {}, None) == {}                     # no run seed: the FMU's start value
    dc = read_variables(load_model_description(str(fmu_path("dc_motor"))))
    assert with_run_seed(dc, {"R": 2.0}, 1234) == {"R": 2.0}  # no seed parameter: nothing added
    deck = read_variables(load_model_description(str(fmu_path("odometer_deck"))))
    assert "wave_seed" in deck and SEED not in with_run_seed(deck, {}, 1234)  # only the name `seed`
    narrow = {SEED: Variable(SEED, "UInt8", "parameter", "fixed", "", 1, "", 1, "exact")}
    assert with_run_seed(narrow, {}, 1234) == {SEED: 1234 % 256}
    real = {SEED: Variable(SEED, "Real", "parameter", "fixed", "", 1.0, "", 1, "exact")}
    assert with_run_seed(real, {}, 1234) == {}


def test_the_node_seed_depends_on_the_run_seed_and_the_node_name():
    a, b = NodeContext(name="plant", seed=1), NodeContext(name="plant", seed=2)
    assert fmu_seed(a) == fmu_seed(NodeContext(name="plant", seed=1))
    assert fmu_seed(a) != fmu_seed(b) and fmu_seed(a) != fmu_seed(NodeContext(name="x3d", seed=1))
    assert 0 <= fmu_seed(a) < 2**31
    m = FmuModel(fmu_path("x3d"), start_values={}, seed=fmu_seed(a))
    try:
        assert m.get(SEED) == fmu_seed(a)
    finally:
        m.close()


def _imu(path, out, seed, layout="inproc", sets=()):
    res = run(load(str(path), overrides=["duration=0.3s", f"seed={seed}", *sets]), layout=layout, out_dir=str(out))
    assert res.exit_code in (PASSED, FAILED) and not res.error, res.error  # (0.3 s: the flight checks fail)
    return (out / "recording.mcap").read_bytes(), RecordingSignals.from_file(str(out / "recording.mcap"))


NOISY_PLANT = ["rig.nodes.plant.params.parameters={accel_noise_std: 0.2, gyro_noise_std: 0.02}"]


def test_the_fmu_nodes_imu_noise_differs_by_seed_and_repeats_across_layouts(tmp_path):
    """x3d_wired's plant at rest on the ground: its accelerometer's x and its gyro read the noise alone."""
    one, rec1 = _imu(WIRED, tmp_path / "1", 1, sets=NOISY_PLANT)
    _, rec2 = _imu(WIRED, tmp_path / "2", 2, sets=NOISY_PLANT)
    for n, std in (("ax", 0.2), ("gx", 0.02)):
        a, b = rec1.series(f"plant/{n}")[1], rec2.series(f"plant/{n}")[1]
        assert 0.5 * std < np.std(a) < 2 * std and 0.5 * std < np.std(b) < 2 * std, n  # the noise alone
        assert not np.array_equal(a, b), f"plant/{n}: the same noise on seeds 1 and 2"
    procs, _ = _imu(WIRED, tmp_path / "p", 1, layout="procs", sets=NOISY_PLANT)
    assert one == procs


@pytest.mark.parametrize("explicit", [False, True])
def test_the_emulated_x3ds_imu_noise_follows_the_seed_unless_fmu_params_set_it(tmp_path, explicit):
    """x3d_lqg (accelerometer noise 0.2 m/s^2) on the ground before take-off: the telemetry's ax is the
    noise; with ``fmu_params.seed`` the scenario fixes it on every run seed."""
    sets = ["rig.nodes.x3d.params.fmu_params={accel_noise_std: 0.2, seed: 5}"] if explicit else []
    _, rec1 = _imu(LQG, tmp_path / "1", 1, sets=sets)
    _, rec2 = _imu(LQG, tmp_path / "2", 2, sets=sets)
    a, b = rec1.series("fc/ax")[1], rec2.series("fc/ax")[1]
    assert len(a) > 10 and np.std(a) > 0.1
    assert np.array_equal(a, b) == explicit
