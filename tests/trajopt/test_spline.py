"""The thesis spline: passes through the waypoints with eq. 4.22 headings, C1, sampled as 5.3.3."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from trajopt_tours import free_waypoints, grid_walks, make_grid

import trajopt


def eq_4_22(p: np.ndarray) -> np.ndarray:
    """Headings written out from the thesis, independently of the library."""
    out = [np.arctan2(p[1, 1] - p[0, 1], p[1, 0] - p[0, 0])]
    out += [np.arctan2(p[n + 1, 1] - p[n - 1, 1], p[n + 1, 0] - p[n - 1, 0])
            for n in range(1, len(p) - 1)]
    out.append(np.arctan2(p[-1, 1] - p[-2, 1], p[-1, 0] - p[-2, 0]))
    return np.array(out)


def angle_diff(a, b):
    return np.abs(np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b)))))


def check_interpolates_with_headings(sp: trajopt.ThesisSpline) -> None:
    p = sp.waypoints
    for n in range(sp.n_segments):
        np.testing.assert_allclose(sp.evaluate(n, 0.0), p[n], atol=1e-12)
        np.testing.assert_allclose(sp.evaluate(n, 1.0), p[n + 1], atol=1e-12)
        d0, d1 = sp.evaluate(n, 0.0, 1), sp.evaluate(n, 1.0, 1)
        assert angle_diff(np.arctan2(d0[1], d0[0]), sp.heading_out[n]) < 1e-9
        assert angle_diff(np.arctan2(d1[1], d1[0]), sp.heading_in[n + 1]) < 1e-9


@settings(max_examples=60)
@given(free_waypoints())
# a U-turn at the third waypoint (the route comes straight back to the second)
@example(np.array([[0.0, 0.0], [1.08, 1.68], [1.58, 1.68], [1.08, 1.68]]))
def test_spline_through_waypoints_with_eq_4_22_headings_and_c1(p):
    sp = trajopt.thesis_spline(p)
    check_interpolates_with_headings(sp)
    expected = eq_4_22(p)
    # eq. 4.22 is undefined where the route comes straight back (P_{n-1} == P_{n+1})
    reversal = np.zeros(len(p), bool)
    reversal[1:-1] = np.all(p[2:] == p[:-2], axis=1)
    smooth = ~reversal
    assert np.all(angle_diff(sp.heading_in[smooth], expected[smooth]) < 1e-9)
    assert np.all(angle_diff(sp.heading_out[smooth], expected[smooth]) < 1e-9)
    assert np.all((sp.spin != 0.0) == reversal)
    for n in range(1, sp.n_segments):  # derivatives in the chord-length parameter at each joint
        arrive, leave = sp.evaluate(n - 1, 1.0, 1), sp.evaluate(n, 0.0, 1)
        if reversal[n]:  # the robot turns on the spot: it leaves the way it came
            assert abs(abs(sp.spin[n]) - np.pi) < 1e-9
            np.testing.assert_allclose(leave, -arrive, atol=1e-9)
        else:  # C1
            np.testing.assert_allclose(arrive, leave, atol=1e-9)
    # the timed path stands still at each reversal for the whole turn in place
    traj = trajopt.time_parametrize(sp.path())
    spun_at = np.array([(spin.x, spin.y) for spin in traj.spins]).reshape(-1, 2)
    np.testing.assert_allclose(spun_at, p[reversal], atol=1e-12)
    for spin in traj.spins:
        during = traj(np.linspace(spin.t_start, spin.t_end, 9))
        np.testing.assert_array_equal(during.v, 0.0)
        np.testing.assert_allclose(np.hypot(during.x - spin.x, during.y - spin.y), 0.0, atol=1e-12)


@pytest.mark.slow
@settings(max_examples=60)
@given(grid_walks(), st.floats(0.01, 0.5))
def test_samples_count_spacing_and_end(walk, spacing):
    p, _, _, _ = walk
    sp = trajopt.thesis_spline(p, spacing=spacing)
    chord = np.hypot(*np.diff(p, axis=0).T)
    k_s = np.maximum(1, np.round(chord / spacing)).astype(int)
    assert sp.samples_per_segment.tolist() == k_s.tolist()
    assert len(sp.samples) == k_s.sum()
    np.testing.assert_allclose(sp.samples[-1], p[-1], atol=1e-9)
    # equidistant in arc length within each segment, measured on a dense polyline of the curve
    start = 0
    for n, k in enumerate(k_s):
        dense = sp.evaluate(n, np.linspace(0.0, 1.0, 20001))
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(dense, axis=0).T))])
        nearest = [np.argmin(np.hypot(*(dense - q).T)) for q in sp.samples[start:start + k]]
        np.testing.assert_allclose(arc[nearest], arc[-1] * np.arange(1, k + 1) / k,
                                   atol=2e-3 * arc[-1])
        start += k


@settings(max_examples=40)
@given(grid_walks(min_size=3))
def test_u_turns_become_turns_in_place(walk):
    p, cells, dx, dy = walk
    sp = trajopt.thesis_spline(p)
    check_interpolates_with_headings(sp)
    for n in range(1, len(cells) - 1):
        if cells[n - 1] == cells[n + 1]:
            assert abs(abs(sp.spin[n]) - np.pi) < 1e-9
    # on a grid walk the spline never leaves the walk's own cells
    rc = np.array(cells)
    lo = rc.min(axis=0)
    grid = make_grid(*(rc.max(axis=0) - lo + 1), dx, dy, origin=(lo[1] * dx, lo[0] * dy))
    grid.free[:] = False
    grid.free[rc[:, 0] - lo[0], rc[:, 1] - lo[1]] = True
    dense = np.vstack([sp.evaluate(n, np.linspace(0, 1, 101)) for n in range(sp.n_segments)])
    assert np.all(trajopt.on_free_cells(grid, dense))


def test_thesis_room_24_segments_240_samples(thesis_room):
    _, tour = thesis_room
    sp = trajopt.thesis_spline(tour)
    assert sp.n_segments == 24 and len(sp.samples) == 240
    assert set(sp.samples_per_segment.tolist()) == {10}
    gaps = np.hypot(*np.diff(np.vstack([tour[0], sp.samples]), axis=0).T)
    # straight stretches exactly 0.067 m; curved ones a little more (arc length 0.67 to 0.73 m)
    assert gaps.min() == pytest.approx(0.067, abs=1e-9)
    assert gaps.max() < 0.074
    assert np.all(sp.spin == 0.0)


def test_grid_straightens_segments_that_leave_free_cells():
    # grid tours keep inside their cells; long hops need not: the bulge below the first chord
    # (4 * sin(63.4 deg) * 4/27 = 0.53 m) leaves the grid's bottom row
    grid = make_grid(9, 5, 1.0, 1.0)
    p = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 8.0]])
    curved = trajopt.thesis_spline(p)
    pts = np.vstack([curved.evaluate(n, np.linspace(0, 1, 50)) for n in range(2)])
    assert not np.all(trajopt.on_free_cells(grid, pts))
    sp = trajopt.thesis_spline(p, grid=grid)
    pts = np.vstack([sp.evaluate(n, np.linspace(0, 1, 50)) for n in range(2)])
    assert np.all(trajopt.on_free_cells(grid, pts))
    assert np.any(sp.spin != 0.0)
    check_interpolates_with_headings(sp)


def test_path_follows_spline(thesis_room):
    _, tour = thesis_room
    sp = trajopt.thesis_spline(tour)
    path = sp.path(ds=0.005)
    np.testing.assert_allclose(path.points[path.waypoint_index], tour, atol=1e-12)
    assert np.all(np.diff(path.s) <= 0.005 + 1e-9)
    # heading is the direction of travel between samples
    step = np.diff(path.points, axis=0)
    chord_dir = np.arctan2(step[:, 1], step[:, 0])
    assert np.max(angle_diff(chord_dir, path.theta[:-1])) < 0.05
