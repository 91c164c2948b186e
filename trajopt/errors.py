"""Exceptions raised by :mod:`trajopt`."""

from __future__ import annotations


class TrajoptError(Exception):
    """Base class of every error raised by :mod:`trajopt`."""


class InvalidWaypointsError(TrajoptError, ValueError):
    """Waypoints or a path are malformed: too few, repeated, non-finite or of the wrong shape."""


class InvalidLimitsError(TrajoptError, ValueError):
    """A robot limit, tolerance or other numeric parameter is out of its allowed range."""


class InfeasibleError(TrajoptError, RuntimeError):
    """The optimiser found no trajectory that meets every constraint."""


class InvalidTimeError(TrajoptError, ValueError):
    """A time handed to a trajectory or controller is NaN or otherwise unusable."""
