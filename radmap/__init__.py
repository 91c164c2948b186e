"""Radiation mapping for radscan: from Geiger-Muller counts to sources, a dose map and a verdict.

- :class:`Detector`: the counter (sensitivity, dead time, background, height), tube presets,
  calibration, :class:`Decay` of the nuclear-medicine isotopes and their dose-rate constants;
- :class:`Measurements`: counts per counting interval along the path;
- :func:`simulate`, :func:`expected_counts`, :func:`count_rate_function`: the forward model;
- :func:`locate_sources`: Poisson maximum likelihood with a calibrated model-order test, the
  background a constant or a spline (:class:`Background`) and sources beyond the walls fitted as
  an external field (:class:`ExternalSource`); :class:`BackgroundMap` is an uneven simulated
  background;
- :func:`fit_lattice`: distributed contamination as non-negative intensities on a lattice;
- :func:`dose_map`: the dose rate over the room with its uncertainty;
- :func:`clearance`: "clean" / "contaminated" / "undetermined" with stated error rates;
- :func:`plan_survey`: timing along a route so that a trigger-level source is detected;
- :class:`SequentialClearance`: Wald's SPRT at every place, one counting interval at a time (the
  adaptive survey's pace), with :func:`wald_times` and :func:`sprt_lower_bound` its limits.

Every result has a ``status`` (a :class:`Status`), ``runtime_s`` and ``to_dict()``; a lattice
spacing is named ``spacing_m`` (``scan_spacing_m`` for the score scan's places where a function
has both); options are keyword-only.
"""

import logging

from radmap.background import Background, BackgroundMap
from radmap.clearance import Verdict, clearance
from radmap.detector import DOSE_RATE_CONSTANTS, HALF_LIFE_S, PRESETS, Decay, Detector
from radmap.dose import DoseMap, dose_map, plot_dose_map
from radmap.errors import InputError, RadmapError
from radmap.locate import ExternalSource, SourceFit, locate_sources
from radmap.measurements import Measurements
from radmap.model import (
    CountRate,
    Source,
    count_rate_function,
    expected_counts,
    simulate,
    track_intervals,
)
from radmap.sequential import SequentialClearance, SprtBound, sprt_lower_bound, wald_times
from radmap.spill import LatticeFit, fit_lattice
from radmap.status import Status
from radmap.survey import Survey, plan_survey

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "Background",
    "BackgroundMap",
    "DOSE_RATE_CONSTANTS",
    "HALF_LIFE_S",
    "PRESETS",
    "Decay",
    "Detector",
    "DoseMap",
    "ExternalSource",
    "InputError",
    "LatticeFit",
    "Measurements",
    "RadmapError",
    "SequentialClearance",
    "Source",
    "SourceFit",
    "SprtBound",
    "Status",
    "Survey",
    "Verdict",
    "clearance",
    "CountRate",
    "count_rate_function",
    "dose_map",
    "expected_counts",
    "fit_lattice",
    "locate_sources",
    "plan_survey",
    "plot_dose_map",
    "simulate",
    "sprt_lower_bound",
    "track_intervals",
    "wald_times",
]
