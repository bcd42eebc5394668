"""The X3D scenarios over MAVLink: they pass, and they are bit-identical across runs and layouts."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.runner import PASSED, run
from hil.scenario import load
from tests.conftest import ROOT

HOVER = ROOT / "scenarios" / "x3d_hover.yaml"
LQR = ROOT / "scenarios" / "x3d_step_lqr.yaml"


def _run(path, out, layout="inproc"):
    res = run(load(str(path)), layout=layout, out_dir=str(out))
    return res


def test_hover_passes_and_is_deterministic_across_runs_and_layouts(tmp_path):
    a = _run(HOVER, tmp_path / "a")
    assert a.exit_code == PASSED, a.error or [r for r in a.results if not r.passed]
    b = _run(HOVER, tmp_path / "b")
    c = _run(HOVER, tmp_path / "c", layout="procs")
    assert c.exit_code == PASSED, c.error
    rec = (tmp_path / "a" / "recording.mcap").read_bytes()
    assert rec == (tmp_path / "b" / "recording.mcap").read_bytes()
    assert rec == (tmp_path / "c" / "recording.mcap").read_bytes()
    tlog = (tmp_path / "a" / "mavlink" / "fc.tlog").read_bytes()
    assert len(tlog) > 10_000 and tlog == (tmp_path / "c" / "mavlink" / "fc.tlog").read_bytes()


def test_lqr_steps_pass_and_repeat(tmp_path):
    a = _run(LQR, tmp_path / "a")
    assert a.exit_code == PASSED, a.error or [r for r in a.results if not r.passed]
    b = _run(LQR, tmp_path / "b")
    assert (tmp_path / "a" / "recording.mcap").read_bytes() == (tmp_path / "b" / "recording.mcap").read_bytes()


def test_signed_link_in_virtual_time(tmp_path):
    text = HOVER.read_text().replace("x3d: {mavlink: emulated}",
                                     "x3d: {mavlink: emulated, options: {signing_key: hil-test-passphrase}}")
    text = text.replace("duration: 10s", "duration: 3s").replace("by: 4.5s", "by: 2.9s")
    text = "\n".join(l for l in text.splitlines() if "window: [5s" not in l and "by: 9s" not in l
                     and "window: [1.5s" not in l)
    path = tmp_path / "signed.yaml"
    path.write_text(text.replace("window: [1s, 10s]", "window: [1s, 3s]"))
    res = _run(path, tmp_path / "out")
    assert res.exit_code == PASSED, res.error or [r for r in res.results if not r.passed]
    raw = (tmp_path / "out" / "mavlink" / "fc.tlog").read_bytes()
    assert raw.count(b"\xfd") > 100  # MAVLink 2 frames


def test_the_drivers_telemetry_from_values_records_what_its_objects_do(tmp_path, monkeypatch):
    # the driver takes its telemetry as unpacked values (MavEndpoint.unpacked); from pymavlink's objects (the
    # path of a signed link, or of a frame the codec leaves to pymavlink) it publishes the same samples
    from hil.drivers.mavlink.vehicle import MavlinkVehicle

    text = HOVER.read_text().replace("duration: 10s", "duration: 6s")
    path = tmp_path / "hover.yaml"
    path.write_text(text.replace("by: 9s", "by: 5.9s").replace("10s]", "6s]"))
    a = _run(path, tmp_path / "a")
    opened = MavlinkVehicle.open

    def objects_only(self):
        opened(self)
        self.ep.unpacked = None

    monkeypatch.setattr(MavlinkVehicle, "open", objects_only)
    b = _run(path, tmp_path / "b")
    assert a.exit_code == b.exit_code == PASSED, (a.error, b.error)
    assert (tmp_path / "a" / "recording.mcap").read_bytes() == (tmp_path / "b" / "recording.mcap").read_bytes()
