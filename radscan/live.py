"""The live state of a mission, what the web app shows: a :class:`MissionState` snapshot.

:class:`Publisher` makes a snapshot once per slot of ``period_s`` on the robot's clock and at
each transition, keeps the latest for other threads and hands it to the ``on_state`` callback
and to the observers added later (:meth:`Publisher.add_observer`: the MCAP log).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from radscan.core import Phase, Progress


@dataclass(frozen=True)
class MissionState:
    """A snapshot of a running mission (what the web app shows).

    Attributes
    ----------
    id, phase, paused : str, Phase, bool
    t_s : float
        Robot time since the mission started, s.
    pose : dict
        EKF pose ``{"x", "y", "theta"}`` (m, rad); ``cov`` its 2x2 position covariance (m^2).
    v, w : float
        Commanded body speed (m/s) and turn rate (rad/s).
    route : list of [x, y]
        Waypoints of the leg being driven; ``driven`` the EKF positions at each counting interval.
    cells_required, cells_covered : int
    blocked : list of [row, col]
        Cells found blocked while driving.
    counts, count_rate_cps : int, float
        Counts so far and the rate of the last interval.
    intervals : int
        Counting intervals closed so far (rows of ``measurements.csv``).
    dose_map : dict
        Coarse live map: mean dose rate (uSv/h, background included, no dead-time correction) of
        the intervals nearest each cell, ``None`` where none yet: ``{"origin", "dx", "dy",
        "values"}`` with ``values[row][col]``.
    alarm : bool
        The last interval's counts lie far above background (p < 0.001 under Poisson).
    verdict : str or None
        The clearance status once decided.
    message : str
        What the runner did last (a re-plan, a pause, an error, the sequential test's alarm).
    sequential : dict or None
        Adaptive timing's sequential test so far: ``status``, ``first_alarm_s`` (robot time of
        the first alarm, None before), ``places``, ``cleared``, ``alarmed``, ``undecided``
        (None: another timing).
    """

    id: str
    phase: Phase
    paused: bool
    t_s: float
    pose: dict[str, float]
    cov: list[list[float]]
    v: float
    w: float
    route: list[list[float]]
    driven: list[list[float]]
    cells_required: int
    cells_covered: int
    blocked: list[list[int]]
    counts: int
    count_rate_cps: float
    intervals: int
    dose_map: dict[str, Any]
    alarm: bool
    verdict: str | None
    message: str
    sequential: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (the phase as its string)."""
        out = dict(self.__dict__)
        out["phase"] = self.phase.value
        return out


class Publisher:
    """Hands snapshots to ``on_state`` once per ``period_s`` of robot time and on demand, and
    keeps the latest for :meth:`latest` (any thread)."""

    def __init__(self, period_s: float,
                 on_state: Callable[[MissionState], None] | None = None) -> None:
        self.period_s = period_s
        self._observers = [] if on_state is None else [on_state]
        self._lock = threading.Lock()
        self._latest: MissionState | None = None
        self._slot = -1

    def due(self, t: float) -> bool:
        """Whether the slot of robot time ``t`` has had no snapshot yet."""
        return self._slot_of(t) > self._slot

    def publish(self, t: float, snapshot: MissionState) -> None:
        self._slot = self._slot_of(t)
        with self._lock:
            self._latest = snapshot
        for observer in self._observers:
            observer(snapshot)

    def add_observer(self, observer: Callable[[MissionState], None]) -> None:
        """Hand every later snapshot to ``observer`` too (after those added before it)."""
        self._observers.append(observer)

    def latest(self) -> MissionState | None:
        with self._lock:
            return self._latest

    def _slot_of(self, t: float) -> int:
        # one state per slot of period_s on the robot's clock: the control period does not
        # divide it, and a time-since-last rule would drift to the next tick each time
        return math.floor(t / self.period_s + 1e-9)


def snapshot(mission_id: str, p: Progress, t: float, *, pose: np.ndarray, cov: np.ndarray,
             paused: bool, track_width_m: float, route: list[list[float]],
             cells: tuple[int, int], verdict: str | None) -> MissionState:
    """The live state of a mission at robot time ``t`` with its EKF ``pose`` and position
    covariance ``cov``; ``cells`` is (required, covered)."""
    left, right = p.drive.command
    return MissionState(
        id=mission_id, phase=p.phase, paused=paused, t_s=float(t - p.t_start),
        pose={"x": float(pose[0]), "y": float(pose[1]), "theta": float(pose[2])},
        cov=cov.tolist(), v=(left + right) / 2, w=(right - left) / track_width_m, route=route,
        driven=[list(xy) for xy in p.driven], cells_required=cells[0], cells_covered=cells[1],
        blocked=[list(c) for c in p.plans.blocked], counts=p.counting.counts,
        count_rate_cps=p.counting.rate_cps, intervals=p.counting.rows, dose_map=p.live.to_dict(),
        alarm=p.alarm, verdict=verdict, message=p.message, sequential=_sequential(p))


def _sequential(p: Progress) -> dict[str, Any] | None:
    test = p.sequential
    if test is None:
        return None
    summary = test.to_dict()
    return {k: summary[k] for k in ("status", "first_alarm_s", "places", "cleared", "alarmed",
                                    "undecided")}
