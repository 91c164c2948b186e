"""Real rooms: an uneven background and a patient next door are nuisances, never contamination;
the background model's levels are nested; the simulated truth's background map."""

from __future__ import annotations

import numpy as np
import pytest

import radmap
from radmap import Background, BackgroundMap, Detector, InputError

# the thesis serpentine over the 4 x 4 m room's 5 x 5 waypoints at 0.05 m/s
XS = 0.67 * np.arange(1, 6)
ROUTE = np.array([(x, XS[r]) for r in range(5) for x in (XS if r % 2 == 0 else XS[::-1])])
T = np.r_[0.0, np.cumsum(np.hypot(*np.diff(ROUTE, axis=0).T))] / 0.05
BOUNDS = (0.3, 3.7, 0.3, 3.7)
PATIENT = (5.5, 2.0, 5.3)  # 53 uSv/h at 1 m, 1.5 m beyond the east wall, a tenth through it


def test_background_levels_are_nested_and_non_negative() -> None:
    bg = Background.constant(BOUNDS)
    levels = [bg]
    while (finer := levels[-1].finer()) is not None:
        levels.append(finer)
    assert [b.size for b in levels] == [1, 4, 9]  # 3.4 m: knots 1.7 m apart, no closer than 1 m
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0.3, 3.7, 50), rng.uniform(0.3, 3.7, 50)
    for coarse, fine in zip(levels[:-1], levels[1:], strict=True):
        coef = rng.uniform(0.05, 0.2, coarse.size)
        np.testing.assert_allclose(fine.values(fine.embed(coarse, coef), x, y),
                                   coarse.values(coef, x, y), atol=1e-12)
    hats = levels[-1].basis(x, y)
    assert np.all(hats >= 0) and np.allclose(hats.sum(axis=1), 1.0)


def test_background_map_is_bilinear_and_checked() -> None:
    m = BackgroundMap((0.0, 2.0), (0.0, 1.0), ((0.1, 0.3), (0.2, 0.4)))
    assert float(m(np.array(1.0), np.array(0.5))) == pytest.approx(0.25)
    assert float(m(np.array(9.0), np.array(-1.0))) == pytest.approx(0.3)  # constant beyond
    with pytest.raises(InputError, match="rows along y"):
        BackgroundMap((0.0, 2.0), (0.0, 1.0), ((0.1, 0.3),))
    with pytest.raises(InputError, match="strictly increasing"):
        BackgroundMap((0.0, 0.0), (0.0, 1.0), ((0.1, 0.3), (0.2, 0.4)))
    with pytest.raises(InputError, match=">= 0"):
        BackgroundMap((0.0, 2.0), (0.0, 1.0), ((0.1, -0.3), (0.2, 0.4)))


def test_the_patient_next_door_is_an_external_field_not_contamination() -> None:
    det = Detector()
    for seed in (1, 2, 3):
        meas = radmap.simulate([PATIENT], det, T, ROUTE[:, 0], ROUTE[:, 1], seed=seed)
        v = radmap.clearance(meas, det, BOUNDS, 0.15, seed=seed)
        assert v.status != "contaminated"
        assert [e.wall for e in v.fit.external] == ["east"]
        assert v.fit.external[0].dose_at_wall_usv_h > 1.0  # about 5.3 / 1.8^2 at the edge
        # the former model calls the same counts contaminated
        old = radmap.clearance(meas, det, BOUNDS, 0.15, seed=seed, background="constant",
                               external_m=None)
        assert old.status == "contaminated" and not old.fit.external


def test_a_spill_next_to_the_patient_is_still_found() -> None:
    det = Detector()
    meas = radmap.simulate([PATIENT, (2.1, 1.6, 0.3)], det, T, ROUTE[:, 0], ROUTE[:, 1], seed=4)
    v = radmap.clearance(meas, det, BOUNDS, 0.15, seed=4)
    assert v.status == "contaminated" and v.fit.external
    assert np.hypot(v.fit.sources[0].x - 2.1, v.fit.sources[0].y - 1.6) < 0.05


def test_no_clean_room_with_a_place_above_its_detection_limit() -> None:
    """A patient's field raises the detection limits by the east wall above the trigger on the
    thesis survey: the verdict is then undetermined, with those places to measure again."""
    det = Detector()
    meas = radmap.simulate([PATIENT], det, T, ROUTE[:, 0], ROUTE[:, 1], seed=5)
    v = radmap.clearance(meas, det, BOUNDS, 0.15, seed=5)
    assert not v.cleared[v.detection_limit > 0.15].any()
    if v.status == "undetermined":
        assert len(v.undetermined_x) > 0 and v.undetermined_x.max() > 3.0


def test_bad_background_options() -> None:
    det = Detector()
    meas = radmap.simulate([], det, T, ROUTE[:, 0], ROUTE[:, 1], seed=0)
    with pytest.raises(InputError, match="background must be one of"):
        radmap.locate_sources(meas, det, BOUNDS, background="quadratic")
    with pytest.raises(InputError, match="external_m"):
        radmap.locate_sources(meas, det, BOUNDS, external_m=(3.0, 0.4))
