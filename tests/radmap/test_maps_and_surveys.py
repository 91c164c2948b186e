"""Dose map, lattice (spill) fit, survey planning, doctests."""

from __future__ import annotations

import doctest
import importlib
import inspect
import json

import numpy as np
import pytest

import radmap
from radmap import Detector, InputError
from trajopt import Limits

BOUNDS = (0.0, 2.0, 0.0, 1.2)


def test_dose_map_matches_the_model_and_its_uncertainty(small_track, det) -> None:
    meas = radmap.simulate([(1.0, 0.6, 0.5)], det, *small_track, seed=2)
    fit = radmap.locate_sources(meas, det, BOUNDS, n_sim=50)
    m = radmap.dose_map(fit, det, BOUNDS, spacing_m=0.1)
    s = fit.sources[0]
    i, j = 3, 7
    expect = fit.background_usv_h + s.strength / (
        (m.x[j] - s.x) ** 2 + (m.y[i] - s.y) ** 2 + det.height_m**2)
    assert m.dose[i, j] == pytest.approx(expect)
    # the map's spread is what refitting noisy copies gives (delta method, loose check)
    far = (m.y[:, None] - s.y) ** 2 + (m.x[None, :] - s.x) ** 2 > 0.25
    assert np.all(m.std[far] < m.dose[far])
    assert m.to_dict()["dose"][i][j] == pytest.approx(expect)


def test_plot_draws_route_and_sources(small_track, det) -> None:
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    meas = radmap.simulate([(1.0, 0.6, 0.5)], det, *small_track, seed=2)
    fit = radmap.locate_sources(meas, det, BOUNDS, n_sim=50)
    ax = radmap.plot_dose_map(radmap.dose_map(fit, det, BOUNDS, spacing_m=0.1), meas, fit)
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels == ["route", "fitted sources"]


def test_lattice_fit_of_a_spill_and_of_a_point(small_track, det) -> None:
    spill = [(0.8 + 0.1 * k, 0.6, 0.2) for k in range(4)]
    meas = radmap.simulate(spill, det, *small_track, seed=5)
    fit = radmap.fit_lattice(meas, det, BOUNDS, spacing_m=0.2)
    assert fit.status == "optimal" and fit.status is radmap.Status.OPTIMAL
    assert fit.total_strength == pytest.approx(0.8, rel=0.25)
    weight = fit.strength / fit.strength.sum()
    cx, cy = float(weight @ fit.x), float(weight @ fit.y)
    assert abs(cx - 0.95) < 0.15 and abs(cy - 0.6) < 0.15
    # the point source is the sparse case: with the L1 penalty most cells are empty
    point = radmap.simulate([(1.2, 0.6, 0.5)], det, *small_track, seed=6)
    sparse = radmap.fit_lattice(point, det, BOUNDS, spacing_m=0.2, sparsity=5.0)
    assert np.sum(sparse.strength > 0.02) <= 4
    big = int(np.argmax(sparse.strength))
    assert abs(sparse.x[big] - 1.2) < 0.15 and abs(sparse.y[big] - 0.6) < 0.15


def test_plan_survey_meets_its_bound_faster_than_constant_speed(det) -> None:
    route = [(0.4, 0.4), (1.6, 0.4), (1.6, 0.8), (0.4, 0.8)]
    bounds = (0.2, 1.8, 0.2, 1.0)
    limits = Limits(wheel_speed=0.2, wheel_accel=0.5)
    s = radmap.plan_survey(route, det, bounds, trigger=0.1, limits=limits, n_sim=60, rounds=2)
    assert s.status == "optimal"
    assert s.duration_s <= s.baseline_duration_s
    assert np.all(np.diff(s.t) > 0) and s.t[0] == 0.0 and s.duration_s == s.t[-1]
    assert np.all(s.piece_speed_mps <= 0.2 + 1e-12)
    # it drives the whole route: starts and ends at the route's ends, passes every corner
    for x, y in route:
        assert np.min(np.hypot(s.x - x, s.y - y)) < 1e-9
    assert s.intervals().duration_s == pytest.approx(s.duration_s)
    # detection check by simulation: trigger-level sources in the corners of the bounds
    rng = np.random.default_rng(0)
    caught = 0
    for k, (x, y) in enumerate([(0.2, 0.2), (1.8, 1.0), (0.2, 1.0), (1.8, 0.2)] * 5):
        meas = radmap.simulate([(x, y, 0.1)], det, s.t, s.x, s.y, seed=rng)
        fit = radmap.locate_sources(meas, det, bounds, max_sources=1, n_sim=60, seed=k)
        caught += len(fit.sources) == 1
    assert caught >= 16  # 95 % detection: 16 of 20 or more with probability > 0.99
    # the guarantee was verified between the places too, on a 4x finer lattice
    assert s.verified_spacing_m == pytest.approx(0.025) and s.verified_margin >= 1.0 - 1e-6
    # the fair baseline (constant speed and stops) beats crawling for the binding places
    assert s.baseline_duration_s <= s.constant_duration_s


def test_plan_survey_counts_the_decay(det) -> None:
    """A source that decays during the survey must still be detected at its end: the plan of
    a short-lived isotope's room is longer (C-11: 20.4 min half-life)."""
    route = [(0.4, 0.4), (1.6, 0.4), (1.6, 0.8), (0.4, 0.8)]
    bounds = (0.2, 1.8, 0.2, 1.0)
    plain = radmap.plan_survey(route, det, bounds, trigger=0.1, n_sim=60, rounds=2, seed=3)
    fading = radmap.plan_survey(route, det, bounds, trigger=0.1, n_sim=60, rounds=2, seed=3,
                                decay=radmap.Decay("C-11"))
    assert fading.duration_s > plain.duration_s
    assert fading.verified_margin >= 1.0 - 1e-6


def test_plan_survey_bad_input(det) -> None:
    with pytest.raises(InputError, match="bounds must contain the route"):
        radmap.plan_survey([(0, 0), (3, 0)], det, (0, 2, 0, 1), trigger=0.1)
    with pytest.raises(InputError, match="waypoints_xy"):
        radmap.plan_survey([(0, 0)], det, (0, 2, 0, 1), trigger=0.1)
    with pytest.raises(InputError, match="trigger"):
        radmap.plan_survey([(0, 0), (1, 0)], det, (0, 2, 0, 1), trigger=-1.0)


@pytest.mark.parametrize(
    "name",
    ["radmap.detector", "radmap.measurements", "radmap.model", "radmap.locate", "radmap.dose",
     "radmap.spill", "radmap.clearance", "radmap.survey", "radmap.status"],
)
def test_docstring_examples(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name))
    assert result.attempted > 0 and result.failed == 0


def test_every_result_has_a_status_a_runtime_and_a_json_dict(small_track, det) -> None:
    meas = radmap.simulate([(1.0, 0.6, 0.5)], det, *small_track, seed=2)
    fit = radmap.locate_sources(meas, det, BOUNDS, n_sim=50)
    results = [
        fit,
        radmap.clearance(meas, det, BOUNDS, 0.3, max_sources=1, n_sim=50, spacing_m=0.2,
                         n_boot=19),
        radmap.dose_map(fit, det, BOUNDS, spacing_m=0.2),
        radmap.fit_lattice(meas, det, BOUNDS, spacing_m=0.4, background_usv_h=0.1),
        radmap.plan_survey([(0.4, 0.4), (1.6, 0.4)], det, BOUNDS, 0.3, n_sim=40, rounds=1),
    ]
    expected = [radmap.Status.CONVERGED, radmap.Status.CONTAMINATED, radmap.Status.CONVERGED,
                radmap.Status.OPTIMAL, radmap.Status.OPTIMAL]
    for result, status in zip(results, expected, strict=True):
        assert isinstance(result.status, radmap.Status) and result.status is status
        assert result.status == status.value  # a str: ``verdict.status == "clean"`` holds
        assert isinstance(result.runtime_s, float) and result.runtime_s >= 0.0
        summary = json.loads(json.dumps(result.to_dict()))
        assert summary["status"] == status.value and summary["runtime_s"] == result.runtime_s


#: Arguments with a default that are data, not options (the sources seen, the overlays drawn).
DATA_WITH_DEFAULTS = {("expected_counts", "sources"), ("plot_dose_map", "meas"),
                      ("plot_dose_map", "fit")}


@pytest.mark.parametrize("name", [n for n in radmap.__all__
                                  if inspect.isfunction(getattr(radmap, n))])
def test_options_of_public_functions_are_keyword_only(name: str) -> None:
    for param in inspect.signature(getattr(radmap, name)).parameters.values():
        if param.default is not inspect.Parameter.empty and (name, param.name) \
                not in DATA_WITH_DEFAULTS:
            assert param.kind is inspect.Parameter.KEYWORD_ONLY, (name, param.name)


def test_detector_is_used_as_given() -> None:
    assert Detector().height_m == 0.10


def test_plan_survey_for_some_places_only(det) -> None:
    route = [(0.4, 0.4), (1.6, 0.4)]
    bounds = (0.2, 1.8, 0.2, 1.0)
    full = radmap.plan_survey(route, det, bounds, trigger=0.1, n_sim=60, rounds=1)
    part = radmap.plan_survey(route, det, bounds, trigger=0.1, n_sim=60, rounds=1,
                              places=([0.4, 0.5], [0.4, 0.4]))
    assert part.duration_s < full.duration_s
    with pytest.raises(InputError, match="places"):
        radmap.plan_survey(route, det, bounds, trigger=0.1, places=([0.4], []))


def test_the_verification_sums_are_the_information_rows() -> None:
    """``_efficient_at`` (tiles, numba) gives what the sparse information rows give, places at
    exactly the reach of a node included."""
    from radmap import survey

    det = Detector()
    route = np.array([[0.35, 0.35], [3.35, 0.35], [3.35, 1.35], [0.35, 1.35]])
    ends, lengths, corners = survey._pieces(route, 0.1)
    nodes = survey._segment_nodes(ends, corners, det)
    rng = np.random.default_rng(2)
    tau = np.r_[lengths / 0.03, rng.uniform(0.0, 3.0, len(corners))]
    fade = rng.uniform(0.8, 1.0, tau.size)
    px, py = (v.ravel() for v in np.meshgrid(np.arange(0.0, 5.6, 0.05), np.arange(0.0, 2.2, 0.05)))
    rows = survey._information(nodes, det, 0.15, px, py).efficient(tau, fade)
    np.testing.assert_allclose(survey._efficient_at(nodes, det, 0.15, px, py, tau, fade), rows,
                               rtol=1e-12)
