"""Localisation (work in progress).

This package will hold wheel odometry, the median-based UWB gate, the thesis EKF fusing odometry with
Pozyx UWB fixes, UWB multilateration, the laser ground truth and the error metrics (eq. 5.1, RMSE,
NEES, NIS).
"""
