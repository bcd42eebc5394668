"""Generic controllers, each a node type: ``pid`` (discrete PID with anti-windup, ``pid.py``), ``position`` (a
multirotor position loop, ``position.py``) and ``holonomic.drive`` (body-frame commands to a holonomic
chassis, ``holonomic.py``). The X3D paper's four (``lqr``, ``x3d.pid``, ``x3d.fuzzy``, ``x3d.mrac``) are its
system's: :mod:`hil.systems.x3d`."""
