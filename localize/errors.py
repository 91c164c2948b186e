"""Exceptions of the ``localize`` package."""

from __future__ import annotations


class LocalizeError(Exception):
    """Base class of every error raised by ``localize``."""


class InvalidInputError(LocalizeError, ValueError):
    """An argument has the wrong shape, type or value."""


class GeometryError(LocalizeError, ValueError):
    """The geometry cannot determine the answer (collinear or too few anchors, too few points)."""
