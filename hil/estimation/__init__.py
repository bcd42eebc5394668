"""Estimation: Kalman filters, odometry, encoder speed."""
