"""The orthogonal-wheel odometer on a floating deck (Lu et al. 2021): the odometer and its gyro baseline
(``odometer.py``), the VIVE ground truth (``vive.py``) and the paper report (``hil report odometry``)."""
