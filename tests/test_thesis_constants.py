"""The thesis robot is written down once per package that may not import another's (DESIGN.md:
localize and hwio import no other package, trajopt only covplan): the copies must agree, and so
must the angle wrapping of each package."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import hwio.pozyx
import hwio.robot
import hwio.sim
import localize
import localize.odometry
import trajopt.path
import trajopt.robot_model


def test_geometry_agrees() -> None:
    assert (hwio.robot.THESIS_TRACK_WIDTH_M == localize.THESIS_TRACK_WIDTH_M
            == trajopt.robot_model.TRACK_WIDTH_M == 0.255)
    assert (hwio.robot.THESIS_WHEEL_DIAMETER_M == localize.odometry.THESIS_WHEEL_DIAMETER_M
            == trajopt.robot_model.WHEEL_DIAMETER_M)
    assert (hwio.robot.THESIS_STEPS_PER_REV == localize.odometry.THESIS_STEPS_PER_REV
            == trajopt.robot_model.STEPS_PER_REV)
    sim = hwio.sim.SimRobot()
    assert (sim.track_width_m, sim.wheel_diameter_m, sim.steps_per_rev) == (
        hwio.robot.THESIS_TRACK_WIDTH_M, hwio.robot.THESIS_WHEEL_DIAMETER_M,
        hwio.robot.THESIS_STEPS_PER_REV)


def test_anchors_agree() -> None:
    pozyx = {a.anchor_id: (a.x, a.y) for a in hwio.pozyx.THESIS_ANCHORS}
    assert pozyx == localize.THESIS_ANCHORS == hwio.sim.SimParams().anchors
    assert list(pozyx) == list(localize.THESIS_ANCHORS)  # same order: same noise draws


def test_uwb_error_model_agrees() -> None:
    assert hwio.sim.THESIS_UWB_BIAS_M == localize.THESIS_UWB_BIAS
    assert np.array_equal(hwio.sim.THESIS_UWB_COV_M2, localize.THESIS_UWB_R)


WRAPS = {
    "trajopt.path.wrap_angle": lambda a: float(trajopt.path.wrap_angle(a)),
    "trajopt.path.wrap": trajopt.path.wrap,
    "localize.wrap_angle": lambda a: float(localize.wrap_angle(a)),
    "localize.odometry.wrap": localize.odometry.wrap,
    "hwio.sim._wrap": hwio.sim._wrap,
}


@pytest.mark.parametrize("name", sorted(WRAPS))
@pytest.mark.parametrize(("angle", "expected"), [
    (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi), (0.0, 0.0),
    (3 * math.pi / 2, -math.pi / 2), (-3 * math.pi / 2, math.pi / 2), (2 * math.pi, 0.0)])
def test_every_wrap_maps_to_minus_pi_exclusive_pi_inclusive(name: str, angle: float,
                                                            expected: float) -> None:
    assert WRAPS[name](angle) == pytest.approx(expected, abs=1e-12)


@given(st.floats(-1e3, 1e3))
def test_every_wrap_agrees(angle: float) -> None:
    values = [f(angle) for f in WRAPS.values()]
    assert all(-math.pi < v <= math.pi for v in values)
    # the same angle up to rounding (or the same boundary point)
    assert max(values) - min(values) < 1e-9 or {round(abs(v), 9) for v in values} == {
        round(math.pi, 9)}
