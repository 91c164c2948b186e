"""Source fit: truth from noise-free counts, calibrated false alarms, honest ellipses, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

import radmap
from radmap import Detector, InputError, Measurements

BOUNDS = (0.0, 2.0, 0.0, 1.2)


def _binomial_band(n: int, p: float) -> tuple[int, int]:
    """Counts outside which a binomial(n, p) falls with probability under 0.2 %."""
    return int(stats.binom.ppf(0.001, n, p)), int(stats.binom.isf(0.001, n, p))


@settings(max_examples=8)
@given(sx=st.floats(0.4, 1.6), sy=st.floats(0.2, 1.0), strength=st.floats(0.5, 5.0))
def test_noise_free_counts_give_back_the_truth(small_track, sx, sy, strength) -> None:
    # a very sensitive counter makes rounding the expected counts to integers negligible
    det = Detector(cps_per_usv_h=2000.0, dead_time_s=1e-6, background_usv_h=0.1)
    rows = radmap.track_intervals(*small_track)
    mu = radmap.expected_counts(rows, det, [(sx, sy, strength)])
    fit = radmap.locate_sources(rows.with_counts(np.round(mu)), det, BOUNDS, max_sources=2,
                                n_sim=50)
    assert len(fit.sources) == 1
    s = fit.sources[0]
    assert math.hypot(s.x - sx, s.y - sy) < 2e-3
    assert s.strength == pytest.approx(strength, rel=2e-3)
    assert fit.background_usv_h == pytest.approx(0.1, rel=2e-2)


def test_two_sources_from_noise_free_counts(small_track) -> None:
    det = Detector(cps_per_usv_h=2000.0, dead_time_s=1e-6)
    rows = radmap.track_intervals(*small_track)
    truth = [(0.5, 0.6, 1.0), (1.5, 0.35, 0.5)]
    mu = radmap.expected_counts(rows, det, truth)
    fit = radmap.locate_sources(rows.with_counts(np.round(mu)), det, BOUNDS, n_sim=50)
    assert len(fit.sources) == 2
    for s, (x, y, strength) in zip(fit.sources, truth, strict=True):  # strongest first
        assert math.hypot(s.x - x, s.y - y) < 5e-3
        assert s.strength == pytest.approx(strength, rel=1e-2)


def test_false_alarms_and_ellipses_within_binomial_bands(small_track, det) -> None:
    """On clean rooms a source is reported about alpha of the time; around a real source the
    95 % ellipse holds the truth about 95 % of the time."""
    rows = radmap.track_intervals(*small_track)
    bg = radmap.expected_counts(rows, det)
    n_rooms = 100
    alarms = 0
    for seed in range(n_rooms):
        counts = np.random.default_rng(seed).poisson(bg)
        fit = radmap.locate_sources(rows.with_counts(counts), det, BOUNDS, max_sources=1,
                                    n_sim=100, spacing_m=0.15, seed=seed)
        alarms += len(fit.sources) > 0
    lo, hi = _binomial_band(n_rooms, 0.05)
    assert lo <= alarms <= hi, alarms
    inside = 0
    truth = (1.1, 0.75, 1.0)
    mu = radmap.expected_counts(rows, det, [truth])
    for seed in range(n_rooms):
        counts = np.random.default_rng(1000 + seed).poisson(mu)
        fit = radmap.locate_sources(rows.with_counts(counts), det, BOUNDS, max_sources=1,
                                    n_sim=50, spacing_m=0.15, seed=seed)
        s = fit.sources[0]
        e = np.array([s.x - truth[0], s.y - truth[1]])
        inside += float(e @ np.linalg.solve(s.cov[:2, :2], e)) <= stats.chi2(2).ppf(0.95)
    lo, hi = _binomial_band(n_rooms, 0.95)
    assert lo <= inside <= hi, inside


def test_dead_time_correction_removes_the_bias(small_track) -> None:
    det = Detector(dead_time_s=190e-6)
    rows = radmap.track_intervals(*small_track)
    mu = radmap.expected_counts(rows, det, [(1.0, 0.6, 5.0)])
    data = rows.with_counts(np.random.default_rng(0).poisson(mu))
    kw = dict(max_sources=1, n_sim=50)
    right = radmap.locate_sources(data, det, BOUNDS, **kw).sources[0].strength
    naive = radmap.locate_sources(data, Detector(dead_time_s=0.0), BOUNDS, **kw).sources[0]
    assert abs(right - 5.0) < 0.05 * 5.0
    assert naive.strength < right - 0.05 * 5.0


def test_same_seed_same_fit(small_track, det) -> None:
    meas = radmap.simulate([(1.0, 0.5, 0.3)], det, *small_track, seed=3)
    a = radmap.locate_sources(meas, det, BOUNDS, n_sim=50, seed=9)
    b = radmap.locate_sources(meas, det, BOUNDS, n_sim=50, seed=9)
    assert a.thresholds == b.thresholds and a.to_dict()["sources"] == b.to_dict()["sources"]


def test_bad_input_names_the_argument(small_track, det) -> None:
    meas = radmap.simulate([], det, *small_track, seed=0)
    with pytest.raises(InputError, match="bounds must contain the measured path"):
        radmap.locate_sources(meas, det, (0.5, 2.0, 0.0, 1.2))
    with pytest.raises(InputError, match="bounds"):
        radmap.locate_sources(meas, det, (1.0, 0.0, 0.0, 1.0))
    with pytest.raises(InputError, match="max_sources"):
        radmap.locate_sources(meas, det, BOUNDS, max_sources=-1)
    with pytest.raises(InputError, match="alpha"):
        radmap.locate_sources(meas, det, BOUNDS, alpha=1.5)
    with pytest.raises(InputError, match="meas must hold"):
        radmap.locate_sources(meas.subset(np.zeros(len(meas), bool)), det, BOUNDS)
    with pytest.raises(InputError, match="det must be a Detector"):
        radmap.locate_sources(meas, "SBM-20", BOUNDS)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="meas must be a Measurements"):
        radmap.locate_sources([1, 2], det, BOUNDS)  # type: ignore[arg-type]
    assert isinstance(Measurements, type)
