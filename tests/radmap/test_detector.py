"""Counter model: dead time and its inversion, presets, calibration, decay, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import radmap
from radmap import Decay, Detector, InputError, RadmapError

taus = st.floats(1e-6, 1e-3)


@settings(max_examples=60)
@given(tau=taus, n=st.floats(0.0, 1e5), paralysable=st.booleans())
@example(tau=1e-05, n=100000.0, paralysable=True)  # n tau = 1: the counter's maximum
def test_dead_time_inversion_round_trips(tau: float, n: float, paralysable: bool) -> None:
    det = Detector(dead_time_s=tau, paralysable=paralysable)
    # the inversion gives the lower branch, n tau <= 1; next to its end a recorded rate's last
    # bit moves the true one by sqrt(1e-16) of itself
    if paralysable and n * tau > 0.999:
        n = 1.0 / tau * 0.999
    m = det.recorded_rate(n)
    assert float(det.true_rate(m)) == pytest.approx(n, rel=1e-9, abs=1e-9)


def test_the_paralysable_counters_maximum_inverts_to_one_over_the_dead_time() -> None:
    det = Detector(dead_time_s=1e-5, paralysable=True)
    assert float(det.true_rate(det.recorded_rate(1e5))) == pytest.approx(1e5, rel=1e-6)


def test_paralysable_upper_branch_maps_to_the_lower_one() -> None:
    det = Detector(dead_time_s=1e-4, paralysable=True)
    low, high = 2000.0, None
    m = float(det.recorded_rate(low))
    from scipy.special import lambertw

    high = float(np.real(-lambertw(-m * 1e-4, -1) / 1e-4))
    assert high > 1e4 and float(det.recorded_rate(high)) == pytest.approx(m)
    assert float(det.true_rate(m)) == pytest.approx(low)


def test_recorded_rate_cannot_exceed_the_counter_maximum() -> None:
    with pytest.raises(InputError, match="recorded_cps"):
        Detector(dead_time_s=1e-4).true_rate(1e4)
    with pytest.raises(InputError, match="recorded_cps"):
        Detector(dead_time_s=1e-4, paralysable=True).true_rate(1.0 / (math.e * 1e-4) * 1.01)


@settings(max_examples=30)
@given(tau=taus, n=st.floats(1.0, 1e4), paralysable=st.booleans())
def test_recorded_slope_is_the_derivative(tau: float, n: float, paralysable: bool) -> None:
    det = Detector(dead_time_s=tau, paralysable=paralysable)
    h = n * 1e-6
    numeric = (det.recorded_rate(n + h) - det.recorded_rate(n - h)) / (2 * h)
    assert float(det.recorded_slope(n)) == pytest.approx(float(numeric), rel=1e-5, abs=1e-9)


def test_presets_and_calibration() -> None:
    assert set(radmap.PRESETS) == {"SBM-20", "J305", "LND 7317"}
    sbm = Detector.preset("SBM-20", height_m=0.2)
    assert sbm.height_m == 0.2 and sbm.dead_time_s == 190e-6
    with pytest.raises(InputError, match="name"):
        Detector.preset("Geiger")
    # a 10 uSv/h reference seen at 25 recorded cps by a tube with 1 ms dead time
    det = Detector(dead_time_s=1e-3).calibrated(10.0, counts=2500, live_s=100.0)
    true = 25.0 / (1 - 25.0 * 1e-3)
    assert det.cps_per_usv_h == pytest.approx(true / 10.0)


def test_decay_halves_at_the_half_life() -> None:
    for iso, half in radmap.HALF_LIFE_S.items():
        d = Decay(iso, reference_time_s=100.0)
        assert float(d.factor(100.0 + half)) == pytest.approx(0.5)
        assert float(d.factor(100.0)) == 1.0
    assert radmap.HALF_LIFE_S["Tc-99m"] == pytest.approx(6.01 * 3600)
    with pytest.raises(InputError, match="isotope"):
        Decay("Cs-137")


def test_dose_rate_constants_sit_beside_the_half_lives() -> None:
    assert radmap.DOSE_RATE_CONSTANTS == {"F-18": 0.143}  # AAPM TG-108, Table I
    assert set(radmap.DOSE_RATE_CONSTANTS) <= set(radmap.HALF_LIFE_S)
    assert Decay("F-18").half_life_s == radmap.HALF_LIFE_S["F-18"]


@pytest.mark.parametrize(
    "field, value",
    [("cps_per_usv_h", 0.0), ("cps_per_usv_h", math.nan), ("dead_time_s", -1e-6),
     ("height_m", 0.0), ("background_usv_h", -0.1)],
)
def test_bad_detector_names_the_field(field: str, value: float) -> None:
    with pytest.raises(InputError, match=field) as err:
        Detector(**{field: value})
    assert isinstance(err.value, ValueError) and isinstance(err.value, RadmapError)
