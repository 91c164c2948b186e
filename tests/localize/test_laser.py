import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from localize import GeometryError, InvalidInputError, find_circle, fit_circle, simulate_scan


@settings(max_examples=50)
@given(
    st.integers(0, 2**31),
    st.floats(-5, 5),
    st.floats(-5, 5),
    st.floats(0.05, 2.0),
    st.floats(0, 2 * np.pi),
    st.floats(1.0, 2 * np.pi),
)
def test_fit_recovers_circle_from_noisy_arc(seed, cx, cy, r, start, span):
    rng = np.random.default_rng(seed)
    t = start + np.linspace(0, span, 60)
    noise = 0.002 * r
    pts = np.c_[cx + r * np.cos(t), cy + r * np.sin(t)] + rng.normal(0, noise, (60, 2))
    fit = fit_circle(pts)
    # An arc of >= 1 rad with 0.2 % noise pins centre and radius to a few per cent of r.
    assert np.hypot(*(fit.center - [cx, cy])) < 0.05 * r
    assert fit.radius == pytest.approx(r, rel=0.05)
    assert fit_circle(pts, radius=r).center == pytest.approx([cx, cy], abs=0.05 * r)


def test_find_circle_ignores_clutter_and_roi():
    rng = np.random.default_rng(5)
    centre = np.array([2.0, 1.5])
    clutter = [[1.6, 1.2, 0.02], [2.5, 2.2, 0.05], [4.5, 0.5, 0.3]]  # legs and a bin outside
    errors = []
    for _ in range(20):
        a, r = simulate_scan(centre, seed=rng, clutter=clutter)
        fit = find_circle(a, r, roi=(0.0, 4.0, 0.0, 4.0), seed=rng)
        errors.append(np.hypot(*(fit.center - centre)))
    assert np.median(errors) < 0.03


def test_find_circle_errors():
    a, r = simulate_scan([2.0, 2.0], seed=0)
    with pytest.raises(GeometryError, match="region of interest holds 0 laser returns"):
        find_circle(a, r, roi=(5.0, 6.0, 5.0, 6.0))
    with pytest.raises(InvalidInputError, match="roi must be"):
        find_circle(a, r, roi=(4.0, 0.0, 0.0, 4.0))
    with pytest.raises(GeometryError, match="needs at least 3 points, got 2"):
        fit_circle([[0, 0], [1, 1]])
    with pytest.raises(GeometryError, match="no circle of radius 1.0 m"):
        find_circle(a, r, roi=(0.0, 4.0, 0.0, 4.0), radius=1.0, tolerance=0.001)
