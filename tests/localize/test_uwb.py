import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from localize import GeometryError, InvalidInputError, multilaterate, thesis_anchor_array

coord = st.floats(-10, 10)


@settings(max_examples=60)
@given(st.lists(st.tuples(coord, coord), min_size=3, max_size=6), st.tuples(coord, coord))
def test_exact_ranges_recover_position(anchors, tag):
    a = np.array(anchors)
    centred = a - a.mean(axis=0)
    s = np.linalg.svd(centred, compute_uv=False)
    assume(s[1] > 0.5)  # well spread, non-collinear anchors
    r = np.linalg.norm(a - tag, axis=1)
    sol = multilaterate(a, r)
    assert sol.position == pytest.approx(tag, abs=1e-6)
    assert np.all(np.linalg.eigvalsh(sol.covariance) > 0)


def test_covariance_matches_monte_carlo():
    rng = np.random.default_rng(3)
    a = thesis_anchor_array()
    tag = np.array([2.0, 1.0])
    sols = [
        multilaterate(a, np.linalg.norm(a - tag, axis=1) + rng.normal(0, 0.05, 4)).position
        for _ in range(2000)
    ]
    cov = multilaterate(a, np.linalg.norm(a - tag, axis=1), sigma=0.05).covariance
    assert np.cov(np.array(sols).T) == pytest.approx(cov, rel=0.15, abs=2e-5)


def test_too_few_and_collinear_anchors():
    with pytest.raises(GeometryError, match="at least 3 anchors, got 2"):
        multilaterate([[0, 0], [1, 0]], [1, 1])
    with pytest.raises(GeometryError, match="anchors are collinear"):
        multilaterate([[0, 0], [1, 1], [2, 2], [3, 3]], [1, 1, 2, 3])


def test_bad_input():
    with pytest.raises(InvalidInputError, match=r"ranges must have shape \(3,\)"):
        multilaterate([[0, 0], [1, 0], [0, 1]], [1, 1])
    with pytest.raises(InvalidInputError, match="ranges >= 0"):
        multilaterate([[0, 0], [1, 0], [0, 1]], [1, -1, 1])
    with pytest.raises(InvalidInputError, match="sigma must be > 0"):
        multilaterate([[0, 0], [1, 0], [0, 1]], [1, 1, 1], sigma=0)
