"""Controllers, each a node type: ``pid`` (discrete PID with anti-windup, ``pid.py``), ``position`` (a
multirotor position loop, ``position.py``), and the X3D paper's four: ``lqr`` (``lqr.py``), ``x3d.pid``
(the PID cascade, ``cascade.py``), ``x3d.fuzzy`` (Mamdani fuzzy, ``fuzzy.py``) and ``x3d.mrac``
(model-reference adaptive PID, ``mrac.py``), on what they share in ``quad.py``."""
