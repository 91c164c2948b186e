"""What planning returns: one base for a plan from the start and for a re-plan mid-drive."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from covplan.problem import CoverageProblem
from covplan.types import Status


@dataclass(kw_only=True)
class PlanResult:
    """A checked walk with a proven lower bound on its cost.

    ``cost`` is ``len(path)``, the thesis metric (waypoints visited, revisits counted);
    ``lower_bound`` is proven; ``optimal`` says the cost meets it;
    ``gap = (cost - lower_bound) / lower_bound``.
    """

    problem: CoverageProblem = field(repr=False)
    path: NDArray[np.int64]
    lower_bound: int
    status: Status
    runtime_s: float
    method: str
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def cost(self) -> int:
        return int(len(self.path))

    @property
    def optimal(self) -> bool:
        """True only when proven: the cost meets the proven lower bound."""
        return self.cost == self.lower_bound

    @property
    def length_m(self) -> float:
        return self.problem.length_m(self.path)

    @property
    def gap(self) -> float:
        return (self.cost - self.lower_bound) / self.lower_bound

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary, the path included as a list of [row, col]."""
        return {
            "method": self.method, "cost": self.cost, "length_m": self.length_m,
            "lower_bound": self.lower_bound, "optimal": self.optimal, "gap": self.gap,
            "status": self.status.value, "runtime_s": self.runtime_s, **self._details(),
            "path": self.path.tolist(), "info": self.info,
        }

    def _details(self) -> dict[str, Any]:
        """The fields of a subclass, for :meth:`to_dict`."""
        return {}


@dataclass(kw_only=True)
class CoverageResult(PlanResult):
    """What :func:`covplan.solve` returns, whatever the method; ``history`` holds the best cost
    by time or iteration where the method has one."""

    history: list[tuple[float, int]] = field(default_factory=list)

    def _details(self) -> dict[str, Any]:
        return {"start": list(self.problem.start), "goal": list(self.problem.goal),
                "history": [list(h) for h in self.history]}
