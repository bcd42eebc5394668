"""Estimators, each a node type: ``kf``, ``ekf`` and ``ukf`` (filterpy's Kalman filters, ``kalman.py``) on
the process and measurement models of ``models.py`` (constant velocity or acceleration, the X3D's
translation, planar odometry, or a ``module:function`` of your own), and ``encoder.speed`` (angle and
speed from a wrapping encoder count, ``encoder.py``); wheel odometry (``odometry.wheels``, the
orthogonal-wheel odometer, and its ``odometry.gyro_baseline``, ``odometry.py``) and its VIVE ground truth
(``odometry.vive``, ``vive.py``)."""
