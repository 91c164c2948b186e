"""radscan: the application that scans a room for radioactive contamination end to end.

Scenarios (:func:`load_scenario`), the mission runner (:class:`Mission`, :func:`run_scan`: plan,
drive, localise, count, map, report), the survey database (:class:`SurveyDB`) and the ``radscan``
command line sit here, on top of :mod:`covplan`, :mod:`trajopt`, :mod:`localize`, :mod:`hwio` and
:mod:`radmap`.

Examples
--------
>>> import radscan
>>> radscan.load_scenario().room.grid.shape          # the thesis room, 5 x 5 waypoints
(5, 5)
"""

import logging

from radscan.assess import ScanReport  # noqa: E402
from radscan.db import DatabaseError, SurveyDB, SurveyStore  # noqa: E402
from radscan.errors import MissionError, RadscanError, ResumeError, ScenarioError  # noqa: E402
from radscan.mission import Mission, MissionState, Phase, run_scan  # noqa: E402
from radscan.scenario import Scenario, load_scenario, shipped_scenarios  # noqa: E402
from radscan.version import __version__  # noqa: E402

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "DatabaseError", "Mission", "MissionError", "MissionState", "Phase", "RadscanError",
    "ResumeError", "ScanReport", "Scenario", "ScenarioError", "SurveyDB", "SurveyStore",
    "__version__", "load_scenario",
    "run_scan", "shipped_scenarios",
]
