"""radscan: the application that scans a room for radioactive contamination end to end.

Scenarios, the mission runner (plan, drive, localise, count, map, report), the survey database
and the ``radscan`` command line sit here, on top of :mod:`covplan`, :mod:`trajopt`,
:mod:`localize`, :mod:`hwio` and :mod:`radmap`.
"""

import logging

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = ["__version__"]
