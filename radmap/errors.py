"""Exceptions of radmap: one base class, specific ones also subclass the built-in they refine."""

from __future__ import annotations


class RadmapError(Exception):
    """Base class of every radmap error."""


class InputError(RadmapError, ValueError):
    """An argument breaks a rule; the message names the argument, the rule and the value seen."""
