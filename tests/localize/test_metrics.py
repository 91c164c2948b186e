import numpy as np
import pytest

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
