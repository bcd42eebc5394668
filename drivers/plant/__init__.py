"""Plant models: the FMU layer the drivers share (``hil.drivers.plant``).

Drivers are independent of each other; a driver that steps a plant model (the ``fmu`` node, the CAN motor
ECU's FMU plant, the emulated X3D) imports it from here: :class:`~.model.FmuModel` (one FMU instance on
fmpy), the model description's variables and clocks, the library check before loading (``binary``), and
the built-in plants compiled from ``fmus/`` (``build``).
"""
