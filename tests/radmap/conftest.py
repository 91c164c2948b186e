"""Small surveys shared by the radmap tests (kept tiny so the whole folder runs in seconds)."""

from __future__ import annotations

import numpy as np
import pytest

import radmap


def serpentine(n_rows: int, x0: float, x1: float, y0: float, y1: float, speed: float):
    """Knots (t, x, y) of a serpentine with ``n_rows`` rows between x0 and x1."""
    ys = np.linspace(y0, y1, n_rows)
    pts = []
    for i, y in enumerate(ys):
        row = [(x0, y), (x1, y)] if i % 2 == 0 else [(x1, y), (x0, y)]
        pts += row
    pts = np.array(pts)
    d = np.r_[0.0, np.cumsum(np.hypot(*np.diff(pts, axis=0).T))]
    return d / speed, pts[:, 0], pts[:, 1]


@pytest.fixture(scope="session")
def det() -> radmap.Detector:
    return radmap.Detector(cps_per_usv_h=2.9, dead_time_s=190e-6, background_usv_h=0.1,
                           height_m=0.1)


@pytest.fixture(scope="session")
def small_track():
    """Three rows over a 2 x 1.2 m room at 0.05 m/s (about 150 one-second intervals)."""
    return serpentine(3, 0.3, 1.7, 0.3, 0.9, 0.05)
