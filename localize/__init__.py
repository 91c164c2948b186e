"""Localisation: wheel odometry, the median-based UWB gate, the thesis EKF fusing odometry with
Pozyx UWB fixes, UWB multilateration, the laser ground truth and the error metrics (eq. 5.1, RMSE,
NEES, NIS)."""

from __future__ import annotations

import logging

from localize.errors import GeometryError, InvalidInputError, LocalizeError
from localize.metrics import path_error

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = ["GeometryError", "InvalidInputError", "LocalizeError", "path_error"]
