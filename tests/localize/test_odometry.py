import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from localize import InvalidInputError, Odometry, WheelGeometry, body_velocity, integrate


def test_euler_matches_eq_3_13_by_hand():
    poses = integrate([1.0, 2.0, 0.5], [0.2], [0.3], [0.1], model="euler")
    expected = [1.0 + 0.02 * np.cos(0.5), 2.0 + 0.02 * np.sin(0.5), 0.53]
    assert poses[1] == pytest.approx(expected)


def test_arc_is_exact_on_a_circle():
    # V = 1, w = 1: a unit circle around (0, 1); a quarter turn in pi/2 s, in one step or many.
    for steps in (1, 7):
        poses = integrate([0, 0, 0], [1.0] * steps, [1.0] * steps, np.pi / 2 / steps, model="arc")
        assert poses[-1] == pytest.approx([1.0, 1.0, np.pi / 2])


@settings(max_examples=40)
@given(st.floats(-0.3, 0.3), st.floats(-2, 2), st.floats(0.01, 0.2))
def test_euler_converges_to_arc(v, w, dt):
    fine = integrate([0, 0, 0.3], [v] * 400, [w] * 400, dt / 400, model="euler")[-1]
    arc = integrate([0, 0, 0.3], [v], [w], dt, model="arc")[-1]
    # Euler's global error is about |v w| dt^2 / (2 * 400) <= 3e-5 over this range
    assert fine == pytest.approx(arc, abs=5e-5)


def test_body_velocity_eq_3_5_3_6():
    v, w = body_velocity([0.1], [0.3], track_width=0.2)
    assert v[0] == pytest.approx(0.2) and w[0] == pytest.approx(1.0)


def test_step_odometry_spin_in_place():
    geo = WheelGeometry(track_width_m=0.25, wheel_diameter_m=0.1, steps_per_rev=200)
    odo = Odometry([0.0, 0.0, 0.0], geo)
    odo.update(0.0, 0, 0)
    # Opposite wheels each travel pi * b / 4 (a quarter of the turning circle): heading pi/2.
    steps = round(np.pi * 0.25 / 4 / geo.metres_per_step)
    odo.update(1.0, -steps, steps)
    assert odo.pose[:2] == pytest.approx([0.0, 0.0], abs=1e-12)
    assert odo.pose[2] == pytest.approx(steps * geo.metres_per_step * 2 / 0.25)


def test_errors():
    with pytest.raises(InvalidInputError, match="model must be one of"):
        integrate([0, 0, 0], [1], [0], 1, model="rk4")
    with pytest.raises(InvalidInputError, match=r"pose0 must have shape \(3,\)"):
        integrate([0, 0], [1], [0], 1)
    with pytest.raises(InvalidInputError, match="dt must be >= 0"):
        integrate([0, 0, 0], [1], [0], -1)
    with pytest.raises(InvalidInputError, match="track_width_m must be a positive"):
        WheelGeometry(track_width_m=0)
    odo = Odometry([0, 0, 0])
    odo.update(1.0, 0, 0)
    with pytest.raises(InvalidInputError, match="t_s must increase"):
        odo.update(1.0, 1, 1)
