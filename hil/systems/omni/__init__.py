"""The three-wheel omnidirectional base and its flower-shaped calibration (Palacín et al. 2022): kinematics,
planner and odometry (``kinematics.py``), the fit (``calibration.py``), the runs it reads and the table it
writes (``runs.py``), ``hil calibrate`` (``command.py``) and the paper report (``hil report omni``)."""
