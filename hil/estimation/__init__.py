"""Generic estimators, each a node type: ``kf``, ``ekf`` and ``ukf`` (filterpy's Kalman filters, ``kalman.py``)
on the process and measurement models of ``models.py`` (constant velocity or acceleration, the X3D's
translation, planar odometry, or a ``module:function`` of your own), ``encoder.speed`` (angle and speed from
a wrapping encoder count, ``encoder.py``) and ``ground_truth.pose`` (an external pose reference sampling a
plant, ``ground_truth.py``). The seed papers' odometers are their systems': :mod:`hil.systems.odometry`
(the orthogonal-wheel odometer, its gyro baseline, VIVE) and :mod:`hil.systems.omni`."""
