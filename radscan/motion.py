"""Legs and moves: a route of cells turned into what the robot drives.

A *leg* is one planned walk over cells (the first pass, each re-plan after an obstacle, the second
pass). It is driven as a list of *moves*: turns in place (``rotate``, to a heading) and tracked
references (``track``, a :class:`trajopt.control.Reference` followed by the Kanayama tracker).
A leg first takes the robot from where it stands to its first waypoint (turn, straight line,
turn), then follows the thesis spline through the waypoints (section 4.3), split at the turns in
place the spline keeps where it would otherwise leave the free cells or make a U-turn.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

import covplan
import trajopt
from trajopt.control import Reference

Array = NDArray[np.float64]
#: Sample spacing of a leg's path, m.
PATH_DS_M = 0.01
#: A leg's start closer than this to the robot needs no straight approach, m.
APPROACH_TOL_M = 0.02

#: ``timing(points) -> (t, xy)``: a time law along a move's sample points (n, 2): strictly
#: increasing times from 0 and the positions then (m, 2), the points in order, a point repeated
#: where the robot stops to count.
Timing = Callable[[Array], tuple[Array, Array]]


@dataclass
class Move:
    """A turn in place to ``heading`` (``kind="rotate"``) or a tracked reference (``"track"``).

    ``route`` marks the tracked moves along the leg's cells: the runner checks progress over the
    cells and obstacles ahead only on those.
    """

    kind: str
    heading: float = 0.0
    t: Array = field(default_factory=lambda: np.zeros(0))
    xy: Array = field(default_factory=lambda: np.zeros((0, 2)))
    theta: Array = field(default_factory=lambda: np.zeros(0))
    speed: Array = field(default_factory=lambda: np.zeros(0))
    turn_rate: Array = field(default_factory=lambda: np.zeros(0))
    route: bool = False

    def reference(self) -> Reference:
        """The reference of a ``track`` move."""
        return Reference(self.t, self.xy, self.theta, self.speed, self.turn_rate)


@dataclass
class Leg:
    """One planned walk: its pass (1 or 2), cells (k, 2), their waypoints (k, 2) and moves."""

    pass_no: int
    cells: NDArray[np.int64]
    waypoints: Array
    moves: list[Move]

    @property
    def duration_s(self) -> float:
        """Time of the tracked moves (turns in place not counted), s."""
        return float(sum(m.t[-1] for m in self.moves if m.kind == "track"))


def constant_speed(speed: float) -> Timing:
    """The timing of a drive at constant ``speed`` (m/s) along the points.

    Examples
    --------
    >>> constant_speed(0.5)(np.array([[0.0, 0.0], [1.0, 0.0]]))[0].tolist()
    [0.0, 2.0]
    """
    def timing(points: Array) -> tuple[Array, Array]:
        return _arc(points) / speed, points

    return timing


def make_leg(pass_no: int, cells: NDArray[np.int64], grid: covplan.Grid, pose: Array,
             timing: Timing) -> Leg:
    """The leg through ``cells`` (k, 2) for a robot standing at ``pose`` = [x, y, theta].

    ``grid`` holds every cell known to be blocked; spline segments that would cross one are
    driven straight with turns in place at their ends.

    Examples
    --------
    >>> grid = covplan.Grid.from_room(2.0, 2.0, 0.5, 0.5)
    >>> cells = np.array([[0, 0], [0, 1], [1, 1]])
    >>> leg = make_leg(1, cells, grid, np.array([0.5, 0.5, 0.0]), constant_speed(0.1))
    >>> [m.kind for m in leg.moves]
    ['rotate', 'track']
    """
    cells = np.asarray(cells, dtype=np.int64)
    waypoints = grid.to_world(cells)
    if len(cells) < 2:
        return Leg(pass_no, cells, waypoints, [])
    path = trajopt.thesis_spline(waypoints, grid=grid).path(ds=PATH_DS_M)
    moves = approach(pose, waypoints[0], float(path.theta[0] + path.spin[0]), timing)
    cuts = [0, *np.flatnonzero(path.spin[1:-1] != 0.0) + 1, len(path.x) - 1]
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if a > 0:
            moves.append(Move("rotate", heading=float(path.theta[a] + path.spin[a])))
        theta = path.theta[a:b + 1].copy()
        theta[0] += path.spin[a]  # the heading on leaving the cut, after its turn in place
        moves.append(_track(path.points[a:b + 1], theta, path.kappa[a:b + 1], timing, True))
    return Leg(pass_no, cells, waypoints, moves)


def approach(pose: Array, target: Array, heading: float, timing: Timing) -> list[Move]:
    """Moves from ``pose`` to the point ``target`` facing ``heading``: turn, straight, turn."""
    moves = []
    offset = np.asarray(target, dtype=float) - pose[:2]
    if math.hypot(*offset) > APPROACH_TOL_M:
        direction = math.atan2(offset[1], offset[0])
        n = max(2, math.ceil(math.hypot(*offset) / PATH_DS_M) + 1)
        points = pose[:2] + np.linspace(0.0, 1.0, n)[:, None] * offset
        moves.append(Move("rotate", heading=direction))
        moves.append(_track(points, np.full(n, direction), np.zeros(n), timing, False))
    moves.append(Move("rotate", heading=heading))
    return moves


def _arc(points: Array) -> Array:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])


def _track(points: Array, theta: Array, kappa: Array, timing: Timing, route: bool) -> Move:
    t, xy = (np.asarray(a, dtype=float) for a in timing(points))
    # heading and curvature of the path where the time law puts the robot (stops repeat a point)
    s_path, s = _arc(points), _arc(xy)
    heading = np.interp(s, s_path, np.unwrap(theta))
    speed = np.gradient(s, t)
    return Move("track", t=t, xy=xy, theta=heading, speed=speed,
                turn_rate=np.interp(s, s_path, kappa) * speed, route=route)
