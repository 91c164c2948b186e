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
from dataclasses import dataclass, field, replace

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

#: Share of the wheel speed limit a time law may use: the rest is the tracker's to correct with.
WHEEL_HEADROOM = 0.75
#: Sampling step of a tracked reference, s.
REFERENCE_DT_S = 0.02


@dataclass(frozen=True)
class TimeLaw:
    """How fast a leg is driven: cruise ``speed_mps``, within the wheel limits, with ``dwell``.

    The time law of a piece of path is :func:`trajopt.time_parametrize` under
    ``Limits(v_max=speed_mps, wheel_speed=WHEEL_HEADROOM * wheel_speed_mps)``: slower in curves,
    from rest to rest, stopping where ``dwell`` says.

    Examples
    --------
    >>> law = TimeLaw(0.1, track_width_m=0.255)
    >>> path = trajopt.Path.from_points(np.column_stack([np.linspace(0, 1, 101), np.zeros(101)]))
    >>> round(law.reference(path).duration, 1)   # 1 m at 0.1 m/s, from rest to rest
    10.2
    """

    speed_mps: float
    track_width_m: float
    wheel_speed_mps: float = trajopt.robot_model.WHEEL_SPEED_MAX_MPS
    dwell: trajopt.Dwell | None = None

    def reference(self, path: trajopt.Path) -> Reference:
        limits = trajopt.Limits(wheel_speed=WHEEL_HEADROOM * self.wheel_speed_mps,
                                v_max=self.speed_mps, track_width=self.track_width_m)
        trajectory = trajopt.time_parametrize(path, limits, self.dwell)
        return Reference.from_trajectory(trajectory, dt=REFERENCE_DT_S)


@dataclass
class Move:
    """A turn in place to ``heading`` (``kind="rotate"``), a tracked reference (``"track"``), or
    standing still to count for ``t[-1]`` seconds (``"hold"``).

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
        """Time of the tracked moves and holds (turns in place not counted), s."""
        return float(sum(m.t[-1] for m in self.moves if m.kind != "rotate"))


def make_leg(pass_no: int, cells: NDArray[np.int64], grid: covplan.Grid, pose: Array,
             law: TimeLaw) -> Leg:
    """The leg through ``cells`` (k, 2) for a robot standing at ``pose`` = [x, y, theta].

    ``grid`` holds every cell known to be blocked; spline segments that would cross one are
    driven straight with turns in place at their ends.

    Examples
    --------
    >>> grid = covplan.Grid.from_room(2.0, 2.0, 0.5, 0.5)
    >>> cells = np.array([[0, 0], [0, 1], [1, 1]])
    >>> leg = make_leg(1, cells, grid, np.array([0.5, 0.5, 0.0]), TimeLaw(0.1, 0.255))
    >>> [m.kind for m in leg.moves]
    ['rotate', 'track']
    """
    cells = np.asarray(cells, dtype=np.int64)
    waypoints = grid.to_world(cells)
    if len(cells) < 2:
        stop = law.dwell.stop_s if law.dwell is not None else 0.0
        moves = [Move("hold", t=np.array([0.0, stop]))] if stop > 0 else []
        return Leg(pass_no, cells, waypoints, moves)
    path = trajopt.thesis_spline(waypoints, grid=grid).path(ds=PATH_DS_M)
    moves = approach(pose, waypoints[0], float(path.theta[0] + path.spin[0]), law)
    cuts = [0, *np.flatnonzero(path.spin[1:-1] != 0.0) + 1, len(path.x) - 1]
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if a > 0:
            moves.append(Move("rotate", heading=float(path.theta[a] + path.spin[a])))
        theta = path.theta[a:b + 1].copy()
        theta[0] += path.spin[a]  # the heading on leaving the cut, after its turn in place
        index = path.waypoint_index[(path.waypoint_index >= a) & (path.waypoint_index <= b)] - a
        piece = trajopt.Path(path.x[a:b + 1], path.y[a:b + 1], theta, path.kappa[a:b + 1],
                             path.s[a:b + 1] - path.s[a], np.zeros(b + 1 - a), index)
        moves.append(_track(law.reference(piece), route=True))
    return Leg(pass_no, cells, waypoints, moves)


def timed_leg(pass_no: int, cells: NDArray[np.int64], grid: covplan.Grid, pose: Array,
              t: Array, xy: Array, law: TimeLaw,
              hold: NDArray[np.bool_] | None = None) -> Leg:
    """The leg through ``cells`` driven on a given timed track: straight lines between the
    cells with turns on the spot, ``xy`` (n, 2) reached at times ``t`` (n,), constant speed in
    between, a repeated point where the robot turns or, where ``hold`` marks the knot, stands
    still to count since the knot before (a survey of :func:`radmap.plan_survey`).

    Examples
    --------
    >>> grid = covplan.Grid.from_room(2.0, 2.0, 0.5, 0.5)
    >>> cells = np.array([[0, 0], [0, 1], [1, 1]])
    >>> t = np.array([0.0, 5.0, 10.0, 13.0, 18.0])
    >>> xy = np.array([[0.5, 0.5], [0.75, 0.5], [1.0, 0.5], [1.0, 0.5], [1.0, 1.0]])
    >>> leg = timed_leg(1, cells, grid, np.array([0.5, 0.5, 0.0]), t, xy, TimeLaw(0.1, 0.255))
    >>> [m.kind for m in leg.moves], round(leg.duration_s, 6)
    (['rotate', 'track', 'rotate', 'track'], 15.0)
    """
    cells = np.asarray(cells, dtype=np.int64)
    xy = np.asarray(xy, dtype=float)
    t = np.asarray(t, dtype=float)
    first = math.atan2(*(xy[1] - xy[0])[::-1])
    moves = approach(pose, xy[0], first, law)
    # the track's straight runs: split where a point repeats (a turn on the spot)
    cuts = [0, *np.flatnonzero(np.all(np.diff(xy, axis=0) == 0.0, axis=1)) + 1, len(xy)]
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if hold is not None and a > 0 and hold[a]:
            moves.append(Move("hold", t=np.array([0.0, float(t[a] - t[a - 1])])))
        if b - a < 2:
            continue
        run, times = xy[a:b], t[a:b] - t[a]
        heading = math.atan2(*(run[-1] - run[0])[::-1])
        if a > 0:
            moves.append(Move("rotate", heading=heading))
        ref = Reference(times, run, np.full(b - a, heading), turn_rate=np.zeros(b - a))
        moves.append(_track(ref, route=True))
    return Leg(pass_no, cells, grid.to_world(cells), moves)


def approach(pose: Array, target: Array, heading: float, law: TimeLaw) -> list[Move]:
    """Moves from ``pose`` to the point ``target`` facing ``heading``: turn, straight, turn."""
    moves = []
    offset = np.asarray(target, dtype=float) - pose[:2]
    if math.hypot(*offset) > APPROACH_TOL_M:
        direction = math.atan2(offset[1], offset[0])
        n = max(2, math.ceil(math.hypot(*offset) / PATH_DS_M) + 1)
        points = pose[:2] + np.linspace(0.0, 1.0, n)[:, None] * offset
        moves.append(Move("rotate", heading=direction))
        straight = replace(law, dwell=None).reference(trajopt.Path.from_points(points))
        moves.append(_track(straight, route=False))
    moves.append(Move("rotate", heading=heading))
    return moves


def _track(ref: Reference, route: bool) -> Move:
    return Move("track", t=ref.t, xy=ref.xy, theta=ref.heading, speed=ref.speed,
                turn_rate=ref.turn_rate, route=route)
