"""MAVLink benchmarks: the driver's parse-and-publish throughput, and the X3D hover scenario's speed in
virtual time. Prints a table. Usage: python bench/bench_mavlink.py [--quick]"""

from __future__ import annotations

import os
import platform
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from pymavlink.dialects.v20 import common as M  # noqa: E402

from hil.drivers.mavlink.vehicle import MavlinkVehicle  # noqa: E402
from hil.testing import Harness  # noqa: E402


def parse_publish(n: int = 60_000) -> float:
    # The driver on the framework's engine with its device emulated (opened by the harness, not stepped):
    # every sample is handed to the local transport as in a run without recording (nobody keeps it).
    drv = MavlinkVehicle("fc", MavlinkVehicle.Params(device="x3d", tlog=False))
    h = Harness(drv, devices={"x3d": {"mavlink": "emulated"}}, run_id=f"bench-{os.getpid()}", sync=False,
                keep=False).start()
    mav = M.MAVLink(None, 1, 1)
    drv.target_sys = 1
    frames = []
    for i in range(300):
        for msg in (M.MAVLink_attitude_message(i, 0.01, -0.02, 1.5, 0.0, 0.1, 0.0),
                    M.MAVLink_local_position_ned_message(i, 1.0, 2.0, -1.0, 0.1, 0.0, 0.0),
                    M.MAVLink_highres_imu_message(i * 1000, 0.1, 0.0, -9.8, 0, 0, 0, 0.2, 0, 0.4, 950, 0, 488, 25,
                                                  0x1FFF, 0)):
            frames.append(bytes(msg.pack(mav)))
            mav.seq = (mav.seq + 1) % 256
    ep = drv.ep
    t0 = time.perf_counter()
    done = 0
    while done < n:
        for f in frames:
            ep._feed(f, True)
        for m in ep.take(0):
            drv._handle(m, 0)
        done += len(frames)
    dt = time.perf_counter() - t0
    h.close()
    return done / dt


def hover(layout: str, record: bool) -> tuple[float, float]:
    import hil.runner
    import hil.scenario

    loaded = hil.scenario.load(os.path.join(os.path.dirname(__file__), "..", "scenarios", "x3d_hover.yaml"))
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        # reports=False: the figure is the run (stepping and recording), not the PNG plots written after it.
        res = hil.runner.run(loaded, layout=layout, out_dir=d if record else None, reports=False)
        wall = time.perf_counter() - t0
    assert res.exit_code == 0, res.error
    return res.sim_s, wall


def main() -> None:
    quick = "--quick" in sys.argv
    rows = []
    rate = max(parse_publish(20_000 if quick else 60_000) for _ in range(1 if quick else 3))
    rows.append(("driver parse + publish (ATTITUDE/LOCAL_POSITION_NED/HIGHRES_IMU, MAVLink 2)",
                 f"{rate:,.0f} msg/s", "target >= 20,000; 921.6 kbaud serial carries ~2,500"))
    for layout, record in (("inproc", False), ("inproc", True)) + ((("procs", True),) if not quick else ()):
        sim, wall = min((hover(layout, record) for _ in range(1 if quick or layout == "procs" else 3)),
                        key=lambda r: r[1])
        rows.append((f"x3d_hover, {layout}, {'with' if record else 'no'} recording ({sim:g} s simulated)",
                     f"{sim / wall:.1f}x real time", f"wall {wall:.2f} s incl. setup, no report; target >= 50x"))
    print(f"machine: {platform.machine()} {os.cpu_count()} CPUs, Python {platform.python_version()}, "
          f"{platform.system()} {platform.release()}")
    w = max(len(r[0]) for r in rows)
    print(f"{'benchmark':<{w}}  {'figure':>20}  note")
    for name, fig, note in rows:
        print(f"{name:<{w}}  {fig:>20}  {note}")


if __name__ == "__main__":
    main()
