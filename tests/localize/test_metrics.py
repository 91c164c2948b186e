import numpy as np
import pytest

import localize
from localize import InvalidInputError
from localize.metrics import path_error


def test_path_error_zero_for_identical_paths():
    t = np.linspace(0, 2 * np.pi, 50)
    path = np.c_[np.cos(t), np.sin(t)]
    assert path_error(path, path) == 0.0


def test_path_error_hand_computed():
    # Driven: the L-shaped polyline (0,0)-(2,0)-(2,2).
    driven = [[0, 0], [2, 0], [2, 2]]
    # (1, 0.5): 0.5 above the first leg -> 0.25; (3, 1): 1 right of the second leg -> 1;
    # (-1, -1): nearest is the vertex (0, 0) -> 2; (2, 1): on the path -> 0.
    reference = [[1, 0.5], [3, 1], [-1, -1], [2, 1]]
    assert path_error(reference, driven) == pytest.approx(3.25)


def test_path_error_uses_segments_not_only_vertices():
    assert path_error([[1.0, 0.0]], [[0.0, 0.0], [2.0, 0.0]]) == 0.0


def test_path_error_single_point_and_degenerate_segment():
    assert path_error([[3.0, 4.0]], [[0.0, 0.0]]) == pytest.approx(25.0)
    assert path_error([[3.0, 4.0]], [[0.0, 0.0], [0.0, 0.0]]) == pytest.approx(25.0)


def test_path_error_bad_shape():
    with pytest.raises(InvalidInputError, match=r"driven must be a \(k, 2\) array"):
        path_error([[0, 0]], [0, 1, 2])


def test_path_error_non_finite():
    with pytest.raises(InvalidInputError, match="reference must be finite"):
        path_error([[np.nan, 0]], [[0, 0]])


def test_rmse_nees_nis_and_band():
    from localize import chi2_band, nees, nis, rmse

    assert rmse([[1, 0], [0, 1]], [[0, 0], [0, 0]]) == pytest.approx(1.0)
    # Heading error across the wrap: 3.1 vs -3.1 is 0.083 rad, not 6.2.
    e = nees([[0, 0, 3.1]], [[0, 0, -3.1]], [np.eye(3)])
    assert e[0] == pytest.approx((2 * np.pi - 6.2) ** 2)
    assert nis([[1.0, 1.0]], [np.diag([1.0, 4.0])])[0] == pytest.approx(1.25)
    lo, hi = chi2_band(2, n_runs=1, probability=0.95)
    assert (lo, hi) == pytest.approx((0.0506, 7.3778), abs=1e-4)
    with pytest.raises(InvalidInputError, match="need dof >= 1"):
        chi2_band(0)
    with pytest.raises(InvalidInputError, match="errors must be"):
        nis([[1.0, 1.0]], [np.eye(3)])


def test_paired_positions_must_have_equal_shapes():
    from localize import calibrate_uwb_bias, rmse

    with pytest.raises(InvalidInputError, match=r"estimate and truth must have equal shapes"):
        rmse([[0, 0], [1, 1]], [[0, 0]])
    with pytest.raises(InvalidInputError, match=r"fixes and truth must have equal shapes"):
        calibrate_uwb_bias([[0, 0]], [[0, 0], [1, 1]])


def test_calibrate_uwb_gives_bias_noise_and_their_uncertainty():
    rng = np.random.default_rng(1)
    truth = np.tile([2.0, 1.0], (400, 1))
    cov = np.array([[0.006, 0.0008], [0.0008, 0.002]])
    fixes = truth + [-0.024, -0.013] + rng.multivariate_normal([0, 0], cov, 400)
    fixes[::20] += rng.normal(0, 0.5, (20, 2))  # 5 % outliers
    cal = localize.calibrate_uwb(fixes, truth)
    assert cal.rejected >= 15 and cal.used + cal.rejected == 400
    sd = np.sqrt(np.diag(cal.bias_cov))
    assert np.all(np.abs(np.array(cal.bias) - [-0.024, -0.013]) < 3 * sd)
    assert cal.noise_cov == pytest.approx(cov, rel=0.2, abs=2e-4)
    with pytest.raises(localize.InvalidInputError, match="at least 3 fixes that are not outliers"):
        localize.calibrate_uwb([[0.0, 0.0], [5.0, 5.0]], [[0.0, 0.0], [0.0, 0.0]])
