"""Moved to :mod:`hil.drivers.plant.build` (the plant-model layer the drivers share). This name stays for
``python -m hil.drivers.fmu.build``, the command the docs gave before, and for code that imports it."""

from hil.drivers.plant.build import *  # noqa: F401,F403
from hil.drivers.plant.build import main

if __name__ == "__main__":
    raise SystemExit(main())
