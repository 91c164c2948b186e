"""The sequential clearance test: its error rates both ways on seeded rooms (binomial bands), the
alarm, the exact likelihood ratio of an interval, determinism, the Wald times and the bound."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

import radmap
from radmap.sequential import ALARM, CLEARED, SequentialClearance, sprt_lower_bound, wald_times
from tests.radmap.conftest import serpentine

ROOM = (0.3, 1.7, 0.3, 1.7)
TRIGGER = 0.15


def _room_status(det: radmap.Detector, truth: list, seed: int) -> str:
    t, x, y = serpentine(3, 0.3, 1.7, 0.5, 1.5, 0.02)
    test = SequentialClearance(det, ROOM, TRIGGER)
    test.feed(radmap.simulate(truth, det, t, x, y, seed=seed))
    return str(test.status)


def test_clean_rooms_pass(det: radmap.Detector) -> None:
    statuses = [_room_status(det, [], 7000 + k) for k in range(40)]
    # at least 90 % clean: fail only when the count falls below the 0.1 % binomial quantile
    assert statuses.count("clean") >= stats.binom.ppf(0.001, 40, 0.90)


def test_a_trigger_level_source_anywhere_rarely_passes(det: radmap.Detector) -> None:
    statuses = []
    for k in range(60):
        rng = np.random.default_rng(7100 + k)
        truth = [(rng.uniform(ROOM[0], ROOM[1]), rng.uniform(ROOM[2], ROOM[3]), TRIGGER)]
        statuses.append(_room_status(det, truth, 7100 + k))
    assert statuses.count("clean") <= stats.binom.isf(0.001, 60, 0.05)


def test_the_place_of_a_trigger_source_is_cleared_at_most_beta(det: radmap.Detector) -> None:
    # one place 0.25 m beside four fast passes: a hard call, so the lower boundary matters
    pts = np.array([(0.0, 0.0), (2.0, 0.0)] * 4)
    t = np.r_[0.0, np.cumsum(np.hypot(*np.diff(pts, axis=0).T))] / 0.2
    box = (0.95, 1.05, 0.2, 0.3)
    cleared = {0.05: 0, 0.3: 0}
    for k in range(200):
        meas = radmap.simulate([(1.0, 0.25, TRIGGER)], det, t, pts[:, 0], pts[:, 1], seed=7200 + k)
        for beta in cleared:
            test = SequentialClearance(det, box, TRIGGER, beta=beta, spacing_m=0.05)
            test.feed(meas)
            centre = int(np.argmin(np.hypot(test.x - 1.0, test.y - 0.25)))
            cleared[beta] += int(test.state[centre] == CLEARED)
    assert cleared[0.05] <= stats.binom.isf(0.001, 200, 0.05)
    # the boundary is what holds it: a looser beta clears the source's place more often
    assert cleared[0.3] > cleared[0.05]


def test_a_place_crossing_the_upper_boundary_raises_the_alarm(det: radmap.Detector) -> None:
    test = SequentialClearance(det, ROOM, TRIGGER)
    t, x, y = serpentine(3, 0.3, 1.7, 0.5, 1.5, 0.05)
    meas = radmap.simulate([(1.0, 1.0, 0.5)], det, t, x, y, seed=3)
    first = None
    for i in range(len(meas)):
        step = test.update(float(meas.t1[i] - meas.t0[i]), float(meas.x0[i]), float(meas.y0[i]),
                           float(meas.x1[i]), float(meas.y1[i]), int(meas.counts[i]))
        if step.alarmed.size and first is None:
            first = float(meas.t1[i])
            assert np.all(test.llr[step.alarmed] >= test.upper)
    assert first is not None and test.first_alarm_s == pytest.approx(first)
    assert str(test.status) == "contaminated"
    nearest = int(np.argmin(np.hypot(test.x - 1.0, test.y - 1.0)))
    assert test.state[nearest] == ALARM


def test_one_interval_adds_the_exact_log_likelihood_ratio(det: radmap.Detector) -> None:
    test = SequentialClearance(det, ROOM, TRIGGER, reach_m=5.0)
    test.update(2.0, 0.4, 0.5, 0.5, 0.6, 3)
    m = radmap.Measurements([0.0], [2.0], [0.4], [0.5], [0.5], [0.6], [3])
    for p in (0, 17, test.x.size - 1):
        mu0 = radmap.expected_counts(m, det)[0]
        mu1 = radmap.expected_counts(m, det, [(test.x[p], test.y[p], TRIGGER)])[0]
        assert test.llr[p] == pytest.approx(3 * np.log(mu1 / mu0) - (mu1 - mu0), rel=1e-9)


def test_near_finds_the_places_within_reach(det: radmap.Detector) -> None:
    test = SequentialClearance(det, ROOM, TRIGGER, reach_m=0.4)
    got = set(test.near(0.5, 0.6, 1.2, 0.9).tolist())
    u = np.clip(((test.x - 0.5) * 0.7 + (test.y - 0.6) * 0.3) / (0.7**2 + 0.3**2), 0, 1)
    d = np.hypot(test.x - 0.5 - 0.7 * u, test.y - 0.6 - 0.3 * u)
    assert got == set(np.flatnonzero(d <= 0.4).tolist())


def test_same_counts_same_decisions(det: radmap.Detector) -> None:
    t, x, y = serpentine(3, 0.3, 1.7, 0.5, 1.5, 0.05)
    a, b = (SequentialClearance(det, ROOM, TRIGGER) for _ in range(2))
    for test in (a, b):
        test.feed(radmap.simulate([(0.8, 1.2, 0.2)], det, t, x, y, seed=11))
    assert np.array_equal(a.llr, b.llr) and np.array_equal(a.state, b.state)
    assert a.first_alarm_s == b.first_alarm_s


@pytest.mark.parametrize(("kwargs", "name"), [({"trigger": 0.0}, "trigger"),
                                              ({"beta": 1.0}, "beta"),
                                              ({"alpha_room": 0.0}, "alpha_room"),
                                              ({"reach_m": -1.0}, "reach_m")])
def test_bad_arguments_are_named(det: radmap.Detector, kwargs: dict, name: str) -> None:
    args = {"trigger": TRIGGER, **kwargs}
    with pytest.raises(radmap.InputError, match=name):
        SequentialClearance(det, ROOM, **args)


def test_update_refuses_a_bad_interval(det: radmap.Detector) -> None:
    test = SequentialClearance(det, ROOM, TRIGGER)
    with pytest.raises(radmap.InputError, match="dt"):
        test.update(0.0, 0.5, 0.5, 0.6, 0.5, 1)
    with pytest.raises(radmap.InputError, match="counts"):
        test.update(1.0, 0.5, 0.5, 0.6, 0.5, -1)


def test_wald_times_and_the_lower_bound(det: radmap.Detector) -> None:
    t, x, y = serpentine(3, 0.3, 1.7, 0.5, 1.5, 0.05)
    w = wald_times(t, x, y, det, ([0.5, 1.0, 1.0], [0.5, 1.0, 3.5]), TRIGGER)
    # the first row's place is cleared early, the middle one later, one far outside never
    assert w[0] < w[1] < t[-1] and np.isinf(w[2])
    route = np.column_stack([x, y])
    bound = sprt_lower_bound(route, det, ROOM, TRIGGER)
    top = np.sum(np.hypot(*np.diff(route, axis=0).T)) / radmap.survey.Limits().speed
    assert str(bound.status) == "optimal"
    assert bound.moving_s <= top + 1e-6 and bound.duration_s >= bound.moving_s
