"""The X3D quadrotor of Shakeel et al. 2022: the four controllers (``lqr``, ``x3d.pid``, ``x3d.fuzzy``,
``x3d.mrac``) on what they share (``quad.py``), and the paper report (``hil report x3d``, ``report.py``)."""
