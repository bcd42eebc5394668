"""The C sources of the built-in FMUs, shipped as package data (``hil.drivers.plant.sources``).

No code here: this file only makes the folder a regular package, so that ``importlib.resources`` finds it
in an editable install as in a wheel. ``python -m hil.drivers.plant.build`` compiles the folders beside it.
"""
