"""The catalogue of benchmark instances shipped with covplan (the thesis grids of Tables 5.2-5.5).

Its functions are `covplan.instances`, `covplan.instance_info` and `covplan.load_instance`; the
module is named apart from them so that `covplan.instances` is the function, not a module.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any

from covplan.errors import CovplanError
from covplan.grid import Grid
from covplan.problem import CoverageProblem


@cache
def _catalogue() -> dict[str, dict[str, Any]]:
    text = resources.files("covplan").joinpath("data/thesis.json").read_text()
    return {entry["name"]: entry for entry in json.loads(text)["instances"]}


def instances() -> list[str]:
    """Names of the shipped instances.

    Examples
    --------
    >>> instances()
    ['thesis-5x5', 'thesis-8x8A', 'thesis-8x8B', 'thesis-8x8C']
    """
    return list(_catalogue())


def instance_info(name: str) -> dict[str, Any]:
    """The catalogue entry of an instance: description, thesis figures, reconstruction flag."""
    try:
        return dict(_catalogue()[name])
    except KeyError:
        raise CovplanError(f"name must be one of {instances()}, got {name!r}") from None


def load_instance(name: str, dx: float = 1.0, dy: float = 1.0) -> CoverageProblem:
    """The coverage problem of a shipped instance, e.g. ``"thesis-8x8A"``.

    Examples
    --------
    >>> p = load_instance("thesis-8x8B")
    >>> p.n_cells, p.start, p.goal
    (58, (0, 0), (7, 7))
    """
    entry = instance_info(name)
    grid = Grid.from_ascii("\n".join(entry["rows"]), dx=dx, dy=dy)
    return CoverageProblem(grid, start=tuple(entry["start"]), goal=tuple(entry["goal"]))
