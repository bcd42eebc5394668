"""Protocol drivers and emulated devices, one subpackage a protocol: ``hil.drivers.can``,
``hil.drivers.mavlink``, ``hil.drivers.fmu``.

Their sources live in the repository's top-level ``drivers/`` folder; ``pyproject.toml`` maps each one
under ``hil.drivers`` (setuptools ``package-dir``), so an editable install and a built wheel hold the same
packages. A new driver folder gets a line there.
"""
