"""Errors of the web app."""

from __future__ import annotations

from radscan.errors import RadscanError


class WebError(RadscanError):
    """Base error of :mod:`radscan.web`."""


class WebConfigError(WebError, ValueError):
    """A bad server setting: host, port, token, speed-up."""


class MissionConflictError(WebError, RuntimeError):
    """A request that does not fit the mission's state (start while one runs, pause with none)."""
