"""Checks of the fields of a configuration file (a scenario, a robot configuration): each
raises the file kind's own error with a message that names the field, the rule and the value.

Examples
--------
>>> from radscan.errors import ScenarioError
>>> f = Fields(ScenarioError)
>>> f.number(0.5, "room.cell_m", positive=True)
0.5
>>> f.number(-1, "room.cell_m", positive=True)
Traceback (most recent call last):
...
radscan.errors.ScenarioError: room.cell_m must be a positive number, got -1
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any


class Fields:
    """Field checks raising ``error(message)`` (an exception class, or a function that builds
    one, e.g. to put the file's name first)."""

    def __init__(self, error: Callable[[str], Exception]) -> None:
        self.error = error

    def known(self, obj: dict[str, Any], allowed: set[str], where: str) -> None:
        """Refuse the keys of ``obj`` outside ``allowed``."""
        unknown = sorted(set(obj) - allowed)
        if unknown:
            raise self.error(f"{where} has unknown field(s) {', '.join(unknown)}; "
                             f"allowed: {', '.join(sorted(allowed))}")

    def mapping(self, value: Any, name: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.error(f"{name} must be an object, got {value!r}")
        return value

    def sequence(self, value: Any, name: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.error(f"{name} must be a list, got {value!r}")
        return value

    def text(self, value: Any, name: str) -> str:
        if not isinstance(value, str):
            raise self.error(f"{name} must be a string, got {value!r}")
        return value

    def choice(self, value: Any, name: str, choices: tuple[str, ...]) -> str:
        if value not in choices:
            raise self.error(f"{name} must be one of {', '.join(choices)}, got {value!r}")
        return str(value)

    def flag(self, value: Any, name: str) -> bool:
        if not isinstance(value, bool):
            raise self.error(f"{name} must be true or false, got {value!r}")
        return value

    def number(self, value: Any, name: str, positive: bool = False,
               signed: bool = False) -> float:
        """A finite number: > 0 with ``positive``, any sign with ``signed``, else >= 0."""
        ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
              and math.isfinite(value))
        if positive and not (ok and value > 0):
            raise self.error(f"{name} must be a positive number, got {value!r}")
        if signed and not ok:
            raise self.error(f"{name} must be a finite number, got {value!r}")
        if not (ok and (signed or value >= 0)):
            raise self.error(f"{name} must be a non-negative number, got {value!r}")
        return float(value)
