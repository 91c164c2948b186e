"""Small, fast scenarios for the radscan tests (a 2 x 2 m room of 9 cells, driven at 0.2 m/s)."""

from __future__ import annotations

import copy
from typing import Any

import pytest

TINY: dict[str, Any] = {
    "name": "tiny room",
    "room": {"width_m": 2.0, "height_m": 2.0, "cell_m": 0.5},
    "trigger": 0.15,
    "speed_mps": 0.2,
}


@pytest.fixture
def tiny() -> dict[str, Any]:
    """A fresh copy of the tiny scenario (no source)."""
    return copy.deepcopy(TINY)
