"""Localisation: wheel odometry, the median-based UWB gate, the thesis EKF fusing odometry with
Pozyx UWB fixes, UWB multilateration, the laser ground truth and the error metrics (eq. 5.1, RMSE,
NEES, NIS).

Examples
--------
>>> import numpy as np, localize
>>> ekf = localize.Ekf([0.67, 0.67, np.pi / 2], np.eye(3) * 1e-4)
>>> gate = localize.MedianGate(window=5, threshold=0.3)
>>> ekf.predict_wheels(0.05, 0.05, dt=0.1)
>>> fix = (0.672, 0.676)
>>> if gate(fix):
...     _ = ekf.update(fix)
"""

from __future__ import annotations

import logging

from localize.ekf import THESIS_UWB_BIAS, THESIS_UWB_R, Ekf, EkfConfig
from localize.errors import GeometryError, InvalidInputError, LocalizeError
from localize.gate import MedianGate
from localize.laser import CircleFit, find_circle, fit_circle, simulate_scan, urg_angles
from localize.metrics import (
    UwbCalibration,
    calibrate_uwb,
    calibrate_uwb_bias,
    chi2_band,
    nees,
    nis,
    path_error,
    point_to_polyline_sq,
    rmse,
)
from localize.odometry import (
    THESIS_TRACK_WIDTH_M,
    Odometry,
    WheelGeometry,
    body_velocity,
    integrate,
    wrap_angle,
)
from localize.pose import EkfPose, SensorRobot
from localize.uwb import THESIS_ANCHORS, Multilateration, multilaterate, thesis_anchor_array

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "EkfPose",
    "SensorRobot",
    "THESIS_ANCHORS",
    "THESIS_TRACK_WIDTH_M",
    "THESIS_UWB_BIAS",
    "THESIS_UWB_R",
    "CircleFit",
    "Ekf",
    "EkfConfig",
    "GeometryError",
    "InvalidInputError",
    "LocalizeError",
    "MedianGate",
    "Multilateration",
    "Odometry",
    "WheelGeometry",
    "body_velocity",
    "UwbCalibration",
    "calibrate_uwb",
    "calibrate_uwb_bias",
    "chi2_band",
    "find_circle",
    "fit_circle",
    "integrate",
    "multilaterate",
    "nees",
    "nis",
    "path_error",
    "point_to_polyline_sq",
    "rmse",
    "simulate_scan",
    "thesis_anchor_array",
    "urg_angles",
    "wrap_angle",
]
