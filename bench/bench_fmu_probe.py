"""What checking an FMU's library before loading it costs (``hil.drivers.plant.binary``).

    python bench/bench_fmu_probe.py [--repeats 15]

Per library (the ``dc_motor`` FMU's), median of ``--repeats`` (min in brackets):

(a) ``elf_problem``: reading the ELF header and the program header table;
(b) the child-process load (``load_problem`` without its cache): a fresh ``python -S`` that only dlopens it;
(c) opening a whole ``FmuModel`` (extract, checks, load, instantiate) and closing it, with the probe
    cached as in a run after the first instance, and (d) the first one in a process, which pays (b).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
import zipfile


def _timed(fn, repeats: int) -> tuple[float, float]:
    xs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        xs.append(time.perf_counter() - t0)
    return statistics.median(xs), min(xs)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=15)
    a = ap.parse_args()
    from hil.drivers.plant import binary
    from hil.drivers.plant.build import fmu_path
    from hil.drivers.plant.model import FmuModel

    fmu = str(fmu_path("dc_motor"))
    with tempfile.TemporaryDirectory() as tmp:
        lib = zipfile.ZipFile(fmu).extract("binaries/linux64/dc_motor.so", tmp)

        def probe():
            binary._VERDICTS.clear()
            assert binary.load_problem(lib) is None

        rows = [("(a) ELF header check", _timed(lambda: binary.elf_problem(lib), a.repeats)),
                ("(b) child-process load", _timed(probe, a.repeats)),
                ("(c) FmuModel open + close, probe cached", _timed(lambda: FmuModel(fmu).close(), a.repeats))]

        def first():
            binary._VERDICTS.clear()
            FmuModel(fmu).close()

        rows.append(("(d) FmuModel open + close, first in a process", _timed(first, a.repeats)))
    print(f"{'what':48} {'median ms':>10} {'min ms':>8}")
    for name, (med, lo) in rows:
        print(f"{name:48} {med * 1e3:10.3f} {lo * 1e3:8.3f}")
    print(f"({os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f})")


if __name__ == "__main__":
    main()
