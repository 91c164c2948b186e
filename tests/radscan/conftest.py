"""Small, fast scenarios for the radscan tests (a 2 x 2 m room of 9 cells, driven at 0.2 m/s).

The tiny room drives the thesis spline at constant speed (``"timing": "constant"``): timing the
pass to the detection limit (radmap.plan_survey, the default) costs seconds of planning per
scan, so only the tests about it use it.
"""

from __future__ import annotations

import copy
from typing import Any

import pytest

TINY: dict[str, Any] = {
    "name": "tiny room",
    "room": {"width_m": 2.0, "height_m": 2.0, "cell_m": 0.5},
    "trigger": 0.15,
    "speed_mps": 0.2,
    "timing": "constant",
}


@pytest.fixture
def tiny() -> dict[str, Any]:
    """A fresh copy of the tiny scenario (no source)."""
    return copy.deepcopy(TINY)
