"""Clearance verdict: error rates within binomial bands, Currie limits, undetermined places."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

import radmap
from radmap import Detector, InputError

# one pass along a line at 0.02 m/s, sources tested within 0.25 m of it
TRACK = ([0.0, 60.0], [0.2, 1.4], [0.3, 0.3])
BOUNDS = (0.2, 1.4, 0.05, 0.55)
TRIGGER = 0.3
FAST = dict(max_sources=1, n_sim=60, scan_spacing_m=0.1, spacing_m=0.1, n_boot=19)


def _upper(n: int, p: float) -> int:
    """Count a binomial(n, p) exceeds with probability under 0.1 %."""
    return int(stats.binom.isf(0.001, n, p))


def test_verdict_error_rates_within_binomial_bands(det: Detector) -> None:
    """A trigger-level source anywhere passes as "clean" at most 5 % of the time, and is called
    "contaminated" at most 5 % of the time (its strength's lower bound); a clean room is called
    "contaminated" at most 5 % of the time (the detection's false-alarm rate)."""
    rows = radmap.track_intervals(*TRACK)
    bg = radmap.expected_counts(rows, det)
    n_rooms = 150
    rng = np.random.default_rng(7)
    false_pass = false_alarm = clean_clean = trigger_contaminated = 0
    for room in range(n_rooms):
        src = (rng.uniform(0.2, 1.4), rng.uniform(0.05, 0.55), TRIGGER)
        mu = radmap.expected_counts(rows, det, [src])
        v = radmap.clearance(rows.with_counts(rng.poisson(mu)), det, BOUNDS, TRIGGER, seed=room,
                             **FAST)
        false_pass += v.status == "clean"
        trigger_contaminated += v.status == "contaminated"
        w = radmap.clearance(rows.with_counts(rng.poisson(bg)), det, BOUNDS, TRIGGER, seed=room,
                             **FAST)
        false_alarm += w.status == "contaminated"
        clean_clean += w.status == "clean"
    assert false_pass <= _upper(n_rooms, 0.05), false_pass
    assert trigger_contaminated <= _upper(n_rooms, 0.05), trigger_contaminated
    assert false_alarm <= _upper(n_rooms, 0.05), false_alarm
    assert clean_clean > n_rooms // 2  # the survey is sized so that clean rooms usually pass


def test_currie_limits_and_undetermined_places(det: Detector) -> None:
    rows = radmap.track_intervals(*TRACK)
    counts = np.random.default_rng(0).poisson(radmap.expected_counts(rows, det))
    meas = rows.with_counts(counts)
    v = radmap.clearance(meas, det, (0.2, 1.4, 0.0, 4.0), TRIGGER, **FAST)
    assert v.status == "undetermined"  # places 3 m from the line cannot be cleared
    assert v.undetermined_y.min() > 0.6 and len(v.undetermined_x) == (~v.cleared).sum()
    # no place counts as cleared while its detection limit is above the trigger
    assert not v.cleared[v.detection_limit > TRIGGER].any()
    assert np.all(v.detection_limit > v.decision_threshold)
    far = v.y > 3.0
    # far from the line a source looks like background: its limits exceed the trigger
    assert v.detection_limit[far].min() > TRIGGER and not v.cleared[far].any()
    # the detection limit is Currie's: a source at S_D is estimated above S_C 95 % of the time
    near = int(np.argmin(np.abs(v.x - 0.8) + np.abs(v.y - 0.3)))
    assert 0 < v.decision_threshold[near] < v.detection_limit[near] < TRIGGER
    d = v.to_dict()
    assert d["status"] == "undetermined" and d["places"] == v.x.size


def test_a_strong_source_is_contaminated(det: Detector) -> None:
    meas = radmap.simulate([(0.8, 0.35, 1.0)], det, *TRACK, seed=1)
    v = radmap.clearance(meas, det, BOUNDS, TRIGGER, **FAST)
    assert v.status == "contaminated" and len(v.undetermined_x) == 0


def test_bad_trigger_and_bounds(det: Detector) -> None:
    meas = radmap.simulate([], det, *TRACK, seed=1)
    with pytest.raises(InputError, match="trigger"):
        radmap.clearance(meas, det, BOUNDS, 0.0)
    with pytest.raises(InputError, match="bounds must contain"):
        radmap.clearance(meas, det, (0.5, 1.4, 0.0, 1.0), TRIGGER)
    with pytest.raises(InputError, match="n_boot"):
        radmap.clearance(meas, det, BOUNDS, TRIGGER, n_boot=5)
