"""The Geiger-Muller counter: sensitivity, dead time, background, height; tube presets; decay.

Dead time (Knoll, *Radiation Detection and Measurement*, 4th ed., section 4.VII): with true rate
``n`` and dead time ``tau`` the recorded rate is ``m = n / (1 + n tau)`` for a non-paralysable
counter and ``m = n exp(-n tau)`` for a paralysable one. The non-paralysable law inverts to
``n = m / (1 - m tau)``; the paralysable one has two true rates per recorded rate below its maximum
``1 / (e tau)``, and the lower (physical at survey rates) branch is ``n = -W0(-m tau) / tau`` with
the principal branch of Lambert's W (``W_-1`` gives the upper one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from radmap.errors import InputError

#: Half-lives in seconds of the common nuclear-medicine isotopes (F-18 109.7 min, Tc-99m 6.01 h,
#: I-131 8.02 d; the values quoted in the issue, matching the NNDC tables to three figures; the
#: PET isotopes C-11 20.364 min and Ga-68 67.71 min from the NNDC's NuDat 3 ground states).
HALF_LIFE_S: dict[str, float] = {
    "C-11": 20.364 * 60.0,
    "Ga-68": 67.71 * 60.0,
    "F-18": 109.7 * 60.0,
    "Tc-99m": 6.01 * 3600.0,
    "I-131": 8.02 * 86400.0,
}

#: Dose-rate constants, uSv m^2 / (MBq h): a bare point source of A MBq gives A times this at 1 m.
#: F-18: 0.143 (AAPM Task Group 108, Madsen et al., Med. Phys. 33 (2006) 4, Table I).
DOSE_RATE_CONSTANTS: dict[str, float] = {"F-18": 0.143}


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a positive finite number, got {value!r}")


def _non_negative(name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
        raise InputError(f"{name} must be a non-negative finite number, got {value!r}")


@dataclass(frozen=True)
class Detector:
    """A Geiger-Muller counter carried at ``height_m`` above the floor.

    Parameters
    ----------
    cps_per_usv_h : float
        Sensitivity: true counts per second per uSv/h of dose rate (> 0).
    dead_time_s : float
        Dead time in seconds (>= 0).
    background_usv_h : float
        Expected ambient background dose rate, uSv/h (>= 0; the fits estimate their own).
    height_m : float
        Height of the tube above the floor, metres (> 0).
    paralysable : bool
        Paralysable dead time instead of the non-paralysable default.

    Examples
    --------
    >>> det = Detector(cps_per_usv_h=2.9, dead_time_s=190e-6, background_usv_h=0.1, height_m=0.1)
    >>> round(float(det.recorded_rate(1000.0)), 1)
    840.3
    >>> round(float(det.true_rate(det.recorded_rate(1000.0))), 6)
    1000.0
    """

    cps_per_usv_h: float = 2.9
    dead_time_s: float = 190e-6
    background_usv_h: float = 0.10
    height_m: float = 0.10
    paralysable: bool = False

    def __post_init__(self) -> None:
        _positive("cps_per_usv_h", self.cps_per_usv_h)
        _non_negative("dead_time_s", self.dead_time_s)
        _non_negative("background_usv_h", self.background_usv_h)
        _positive("height_m", self.height_m)

    @classmethod
    def preset(cls, name: str, **overrides: float) -> Detector:
        """A detector with a tube's approximate figures (see :data:`PRESETS`).

        Examples
        --------
        >>> Detector.preset("SBM-20").cps_per_usv_h
        2.92
        """
        if name not in PRESETS:
            raise InputError(f"name must be one of {sorted(PRESETS)}, got {name!r}")
        return replace(PRESETS[name], **overrides)  # type: ignore[arg-type]

    def recorded_rate(self, true_cps: ArrayLike) -> NDArray[np.float64]:
        """Mean recorded count rate for the true rate ``true_cps`` (counts/s)."""
        n = np.asarray(true_cps, dtype=float)
        tau = self.dead_time_s
        return n * np.exp(-n * tau) if self.paralysable else n / (1.0 + n * tau)

    def recorded_slope(self, true_cps: ArrayLike) -> NDArray[np.float64]:
        """Derivative of :meth:`recorded_rate` with respect to the true rate."""
        n = np.asarray(true_cps, dtype=float)
        tau = self.dead_time_s
        if self.paralysable:
            return (1.0 - n * tau) * np.exp(-n * tau)
        return 1.0 / (1.0 + n * tau) ** 2

    def true_rate(self, recorded_cps: ArrayLike) -> NDArray[np.float64]:
        """True count rate from a recorded one (the lower branch for a paralysable counter).

        Raises
        ------
        InputError
            When a recorded rate is negative or beyond what the counter can record.
        """
        m = np.asarray(recorded_cps, dtype=float)
        tau = self.dead_time_s
        m_max = math.inf if tau == 0 else (1.0 / (math.e * tau) if self.paralysable else 1.0 / tau)
        bad = ~np.isfinite(m) | (m < 0) | (m >= m_max if not self.paralysable else m > m_max)
        if np.any(bad):
            raise InputError(
                f"recorded_cps must lie in [0, {m_max:.6g}) for this counter, "
                f"got {np.asarray(m)[bad].ravel()[0]!r}"
            )
        if tau == 0:
            return m.copy()
        if not self.paralysable:
            return m / (1.0 - m * tau)
        from scipy.special import lambertw

        z = -m * tau
        # at the counter's maximum (z = -1/e, where both branches meet) scipy's W is nan
        w = np.where(z <= -1.0 / math.e + 1e-15, -1.0, np.real(lambertw(z, 0)))
        return np.asarray(-w / tau)

    def calibrated(self, reference_usv_h: float, counts: int, live_s: float) -> Detector:
        """This detector with its sensitivity set from a reading of a known dose rate.

        Parameters
        ----------
        reference_usv_h : float
            Dose rate at the tube from the reference source, background included, uSv/h.
        counts : int
            Counts recorded in ``live_s`` seconds at that place.
        live_s : float
            Counting time, seconds.

        Examples
        --------
        >>> det = Detector(dead_time_s=0.0).calibrated(10.0, counts=3000, live_s=100.0)
        >>> det.cps_per_usv_h
        3.0
        """
        _positive("reference_usv_h", reference_usv_h)
        _positive("live_s", live_s)
        if not (isinstance(counts, int | np.integer) and counts > 0):
            raise InputError(f"counts must be a positive int, got {counts!r}")
        true_cps = float(self.true_rate(counts / live_s))
        return replace(self, cps_per_usv_h=true_cps / reference_usv_h)


#: Approximate tube figures, labelled as such: vendors quote sensitivities for one energy
#: (Co-60 or Cs-137) and nuclear-medicine photons differ, so calibrate with
#: :meth:`Detector.calibrated`.
#:
#: * SBM-20: 0.0057 uSv/h per cpm, the conversion factor commonly quoted for the tube at Cs-137
#:   (175 cpm per uSv/h = 2.92 cps), and about 190 us dead time (the issue's figure for the thesis
#:   tube).
#: * J305: 0.00812 uSv/h per cpm, the factor quoted for the RadiationD-v1.1 (CAJOE) board
#:   (2.05 cps per uSv/h); dead time about 90 us (approximate, vendor listings).
#: * LND 7317 (pancake): about 58 cps per mR/h at Co-60 from the LND datasheet, taken as 1 mR/h ~
#:   10 uSv/h (5.8 cps per uSv/h); dead time 40 us (datasheet).
PRESETS: dict[str, Detector] = {
    "SBM-20": Detector(cps_per_usv_h=2.92, dead_time_s=190e-6),
    "J305": Detector(cps_per_usv_h=2.05, dead_time_s=90e-6),
    "LND 7317": Detector(cps_per_usv_h=5.8, dead_time_s=40e-6),
}


@dataclass(frozen=True)
class Decay:
    """Radioactive decay of the sources: strengths refer to ``reference_time_s``.

    Parameters
    ----------
    isotope : str
        One of :data:`HALF_LIFE_S` (``"C-11"``, ``"Ga-68"``, ``"F-18"``, ``"Tc-99m"``,
        ``"I-131"``).
    reference_time_s : float
        The time (on the measurements' clock) at which the strengths are stated.

    Examples
    --------
    >>> round(float(Decay("F-18").factor(109.7 * 60.0)), 6)
    0.5
    """

    isotope: str
    reference_time_s: float = 0.0

    def __post_init__(self) -> None:
        if self.isotope not in HALF_LIFE_S:
            raise InputError(f"isotope must be one of {sorted(HALF_LIFE_S)}, got {self.isotope!r}")
        if not math.isfinite(self.reference_time_s):
            raise InputError(f"reference_time_s must be finite, got {self.reference_time_s!r}")

    @property
    def half_life_s(self) -> float:
        """The isotope's half-life, seconds."""
        return HALF_LIFE_S[self.isotope]

    def factor(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """Strength at time ``t_s`` over the strength at the reference time."""
        t = np.asarray(t_s, dtype=float)
        return np.exp2(-(t - self.reference_time_s) / self.half_life_s)
