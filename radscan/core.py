"""The mission's decisions, apart from its I/O: what to command and what happened.

The runner (:class:`radscan.Mission`) reads the robot into an :class:`Observation` every control
period and hands it to :func:`drive_step` with the leg being driven and the :class:`Drive`
progress; it gets back the wheel command and the :class:`Event` list (cells reached, an obstacle
ahead, a stall begun or ended), and acts on them: it sends the command, re-plans,
logs. At each counting interval it hands the counter's reading to :func:`count_interval`, which
closes the interval into a row and says whether the counter restarted or the tube fell silent.

Adaptive timing (``"timing": "adaptive"``): the legs stay as planned and the runner tells the core,
each control period, whether the places near the robot are all decided by the sequential test
(:attr:`Drive.settled`, from :class:`radmap.SequentialClearance`, which lives in the
:class:`Progress`). Where they are, the clock of a tracked move runs faster (:func:`move_pace`: the
reference driven at the top speed, :attr:`Geometry.top_mps`, the tracker's command scaled by the
same factor, which is the same tracking in the move's own time) and a stop ends. The pace is a
function of the progress and the observation only, so a resumed mission drives as before.
Nothing here touches a robot, a file or a clock: the same progress and observations give the
same commands and events, which is what makes a resumed mission drive as an uninterrupted one.

Phases (:class:`Phase`), in order::

    plan -> drive -> second_pass -> decide -> done
                 (any phase) -> aborted | failed
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

import covplan
from hwio import GeigerReading
from radmap.sequential import SequentialClearance
from radscan.faults import CounterWatch, StallWatch
from radscan.files import Row
from radscan.motion import Leg, Move
from radscan.scenario import Cell
from trajopt.control import KanayamaTracker
from trajopt.path import wrap

Array = NDArray[np.float64]
Command = tuple[float, float]

#: A cell counts as reached when the EKF position comes this close to it, times the smaller of
#: the grid's spacings (dx, dy).
REACH = 0.3
#: An obstacle closer ahead than this, times the grid's spacing along the heading, on the next
#: cell stops the robot.
DETECT = 0.8
#: Turn-in-place gain (1/s), fastest and slowest turn rate (rad/s), done within (rad).
TURN_GAIN, TURN_MAX, TURN_MIN, TURN_TOL = 2.0, 0.6, 0.1, 0.02


class Phase(str, enum.Enum):
    """Where a mission is; the last three end it."""

    PLAN = "plan"
    DRIVE = "drive"
    SECOND_PASS = "second_pass"
    DECIDE = "decide"
    DONE = "done"
    ABORTED = "aborted"
    FAILED = "failed"

    @property
    def terminal(self) -> bool:
        return self in (Phase.DONE, Phase.ABORTED, Phase.FAILED)


@dataclass(frozen=True)
class Observation:
    """What the robot says in one control period.

    ``range_m`` is the forward range (None: no sensor), ``collided`` whether it hit something
    since the last period, ``paused`` whether the operator holds it.
    """

    t: float
    pose: Array
    steps: tuple[int, int]
    range_m: float | None
    collided: bool
    paused: bool


@dataclass(frozen=True)
class CellReached:
    cell: Cell


@dataclass(frozen=True)
class ObstacleAhead:
    """The next cell of the route is blocked; the robot was stopped on ``current``."""

    cell: Cell
    current: Cell


@dataclass(frozen=True)
class StallChanged:
    stalled: bool
    t: float


Event = CellReached | ObstacleAhead | StallChanged


@dataclass
class Drive:
    """Where the robot is in its legs (part of a checkpoint)."""

    visits: NDArray[np.int64]
    leg: int = -1  # the leg being driven (legs/NNN.pkl)
    legs: int = 0  # legs made
    move: int = 0
    t_move: float = 0.0
    next_cell: int = 1
    t_last: float = 0.0  # robot time of the last control period
    command: Command = (0.0, 0.0)
    collisions: int = 0
    stall: StallWatch = field(default_factory=StallWatch)
    #: No place near the robot is left undecided (adaptive timing; set by the runner each period)
    settled: bool = False

    def start_leg(self) -> None:
        """The next leg (just made) is the one driven, from its start."""
        self.leg, self.legs, self.move, self.t_move, self.next_cell = \
            self.legs, self.legs + 1, 0, 0.0, 1


@dataclass(frozen=True)
class Geometry:
    """What the core needs of the room and the robot: the room's grid, the track width and,
    for adaptive timing, the top speed a settled stretch is driven at (None: as planned)."""

    grid: covplan.Grid
    track_width_m: float
    top_mps: float | None = None


#: Most a tracked move's clock is sped up: a stop inside a reference (speed zero) lasts at least
#: this share of its planned time, and the tracker's gains stay within ten times their own.
PACE_MAX = 10.0


def move_pace(d: Drive, move: Move, geometry: Geometry) -> float:
    """How many times faster than planned the clock of ``move`` runs now: the top speed over
    the reference's speed (at most :data:`PACE_MAX`, at least 1) on a tracked move while the
    robot is :attr:`Drive.settled` under adaptive timing, else 1.

    Examples
    --------
    >>> grid = covplan.Grid.from_room(2.0, 2.0, 0.5, 0.5)
    >>> move = Move("track", t=np.array([0.0, 10.0]), speed=np.array([0.02, 0.02]))
    >>> d = Drive(visits=np.zeros((3, 3), dtype=np.int64), settled=True)
    >>> move_pace(d, move, Geometry(grid, 0.255, top_mps=0.05)), move_pace(d, move, Geometry(
    ...     grid, 0.255))
    (2.5, 1.0)
    """
    top = geometry.top_mps
    if top is None or not d.settled or move.kind != "track":
        return 1.0
    speed = float(np.interp(d.t_move, move.t, move.speed))
    return min(PACE_MAX, max(1.0, top / max(speed, top / PACE_MAX)))


class Trackers:
    """One Kanayama tracker per (leg, move), made anew when the move changes.

    The tracker depends on its reference and the time only, so one made anew (after a resume)
    commands exactly what the one before would have; it is not part of a checkpoint.
    """

    def __init__(self) -> None:
        self._key: tuple[int, int] = (-1, -1)
        self._tracker = KanayamaTracker()

    def get(self, leg: int, move_no: int, move: Move) -> KanayamaTracker:
        if self._key != (leg, move_no):
            self._tracker = KanayamaTracker()
            self._tracker.reset(move.reference())
            self._key = (leg, move_no)
        return self._tracker


def drive_step(d: Drive, leg: Leg, obs: Observation, geometry: Geometry,
               trackers: Trackers) -> tuple[Command, list[Event]]:
    """One control period: the wheel command and what happened (see the module's summary)."""
    events: list[Event] = []
    dt, d.t_last = obs.t - d.t_last, obs.t
    was_stalled = d.stall.stalled
    stalled = d.stall.update(obs.t, d.command, obs.steps)
    if stalled != was_stalled:
        events.append(StallChanged(stalled, obs.t))
    if obs.collided:
        d.collisions += 1
    if obs.paused:
        command: Command = (0.0, 0.0)
    else:
        if not stalled:  # a stalled robot holds its move's clock and is commanded on
            d.t_move += dt * (move_pace(d, leg.moves[d.move], geometry)
                              if d.move < len(leg.moves) else 1.0)
        command = _command(d, leg, obs, geometry, trackers, events)
    d.command = command
    return command, events


def _command(d: Drive, leg: Leg, obs: Observation, geometry: Geometry, trackers: Trackers,
             events: list[Event]) -> Command:
    """Wheel speeds for this period; moves on to the next move when one is done."""
    pose = obs.pose
    while d.move < len(leg.moves):
        move = leg.moves[d.move]
        if move.kind == "rotate":
            error = wrap(move.heading - float(pose[2]))
            if abs(error) > TURN_TOL:
                w = math.copysign(min(TURN_MAX, max(TURN_MIN, TURN_GAIN * abs(error))), error)
                half = w * geometry.track_width_m / 2.0
                return (-half, half)
        elif move.kind == "hold":
            # a stop ends early once its places are decided (adaptive timing)
            if d.t_move < move.t[-1] and not (geometry.top_mps is not None and d.settled):
                return (0.0, 0.0)
        else:
            if move.route:
                _mark_reached(d, leg, pose, geometry, events)
                blocked = _blocked_ahead(d, leg, obs, geometry)
                if blocked is not None:
                    events.append(blocked)
                    return (0.0, 0.0)
            tracker = trackers.get(d.leg, d.move, move)
            command = _paced(tracker.command(pose, d.t_move), move_pace(d, move, geometry),
                             tracker.limits.wheel_speed)
            if not tracker.finished:
                return command
        d.move, d.t_move = d.move + 1, 0.0
    return (0.0, 0.0)


def _paced(command: Command, pace: float, wheel_speed: float) -> Command:
    """The tracker's wheel speeds for its move driven ``pace`` times faster, both wheels scaled
    down together where one would pass ``wheel_speed`` (the curvature kept)."""
    if pace == 1.0:
        return command
    left, right = command[0] * pace, command[1] * pace
    peak = max(abs(left), abs(right))
    scale = wheel_speed / peak if peak > wheel_speed else 1.0
    return (left * scale, right * scale)


def _mark_reached(d: Drive, leg: Leg, pose: Array, geometry: Geometry,
                  events: list[Event]) -> None:
    reach = REACH * min(geometry.grid.dx, geometry.grid.dy)
    while d.next_cell < len(leg.cells) and \
            math.dist(pose[:2], leg.waypoints[d.next_cell]) < reach:
        cell = (int(leg.cells[d.next_cell, 0]), int(leg.cells[d.next_cell, 1]))
        d.visits[cell] += 1
        d.next_cell += 1
        events.append(CellReached(cell))


def _blocked_ahead(d: Drive, leg: Leg, obs: Observation,
                   geometry: Geometry) -> ObstacleAhead | None:
    """The obstacle on the next cell of the route, if the range sensor sees one there."""
    if obs.range_m is None or d.next_cell >= len(leg.cells):
        return None
    pose = obs.pose
    heading = np.array([math.cos(pose[2]), math.sin(pose[2])])
    step = float(np.abs(heading) @ (geometry.grid.dx, geometry.grid.dy))  # spacing driven along
    if obs.range_m > DETECT * step:
        return None
    hit = pose[:2] + (obs.range_m + 0.05 * step) * heading
    cell = geometry.grid.to_cell(hit, clip=False)[0]  # a hit beyond the wall lies off the grid
    if not np.array_equal(cell, leg.cells[d.next_cell]):
        return None  # something beside the route (a known obstacle, a wall)
    ahead, here = leg.cells[d.next_cell], leg.cells[d.next_cell - 1]
    return ObstacleAhead((int(ahead[0]), int(ahead[1])), (int(here[0]), int(here[1])))


def leg_done(d: Drive, leg: Leg) -> bool:
    """Whether every move of the leg was driven."""
    return d.move >= len(leg.moves)


def current_cell(d: Drive, leg: Leg) -> Cell:
    """The last cell of the leg reached (its first before any)."""
    cell = leg.cells[max(d.next_cell - 1, 0)]
    return (int(cell[0]), int(cell[1]))


@dataclass
class Counting:
    """The counting intervals so far (part of a checkpoint)."""

    next_boundary: float = 0.0
    meas_t: float | None = None
    meas_xy: tuple[float, float] = (0.0, 0.0)
    meas_counts: int = 0
    rows: int = 0
    counts: int = 0
    rate_cps: float = 0.0
    silence: CounterWatch | None = None  # the counter stays at zero (a broken tube)
    fault: str | None = None  # why the mission aborted on a robot fault


@dataclass(frozen=True)
class Interval:
    """What one reading of the counter gave: the closed interval's row (None: no row), whether
    the reading starts the next interval, the counter's restart (old and new counts) and the
    detector fault this row revealed."""

    row: Row | None = None
    accepted: bool = False
    restart: tuple[int, int] | None = None
    fault: str | None = None


def count_interval(c: Counting, reading: GeigerReading | None,
                   xy: tuple[float, float]) -> Interval:
    """Close the counting interval at ``reading`` taken at ``xy``.

    Examples
    --------
    >>> c = Counting()
    >>> count_interval(c, GeigerReading(0.0, 5), (0.0, 0.0)).row is None
    True
    >>> count_interval(c, GeigerReading(1.0, 8), (0.1, 0.0)).row
    (0.0, 1.0, 0.0, 0.0, 0.1, 0.0, 3)
    """
    if reading is None:
        return Interval()  # no reading: the interval goes on until the next one
    result = Interval(accepted=True)
    if c.meas_t is not None and reading.counts < c.meas_counts:
        result = Interval(accepted=True, restart=(c.meas_counts, reading.counts))
    elif c.meas_t is not None and reading.t_s > c.meas_t:
        row: Row = (c.meas_t, reading.t_s, *c.meas_xy, *xy, reading.counts - c.meas_counts)
        result = Interval(row=row, accepted=True, fault=_add_row(c, row))
    elif c.meas_t is not None:
        return Interval()
    c.meas_t, c.meas_xy, c.meas_counts = reading.t_s, xy, reading.counts
    return result


def _add_row(c: Counting, row: Row) -> str | None:
    c.rows += 1
    seconds, counts = row[1] - row[0], row[6]
    fault = None if c.silence is None or c.fault is not None else c.silence.add(seconds, counts)
    if fault is not None:
        c.fault = fault
    c.counts += counts
    c.rate_cps = counts / seconds
    return fault


def next_boundary(c: Counting, t: float, interval_s: float) -> None:
    """Move the next interval's end past the robot time ``t``."""
    while c.next_boundary <= t + 1e-9:
        c.next_boundary += interval_s


#: p-value under background below which a counting interval raises the live alarm.
ALARM_P = 1e-3


def far_above(counts: int, expected: float) -> bool:
    """Whether ``counts`` lie above a Poisson mean ``expected`` with p < :data:`ALARM_P`.

    Examples
    --------
    >>> far_above(3, 1.0), far_above(12, 1.0)
    (False, True)
    """
    return bool(stats.poisson.sf(counts - 1, max(expected, 1e-12)) < ALARM_P)


class LiveDoseMap:
    """Counts and seconds binned on the room's cells by each interval's mid-point.

    Examples
    --------
    >>> m = LiveDoseMap(covplan.Grid.from_room(2.0, 2.0, 0.5, 0.5), cps_per_usv_h=2.0)
    >>> m.add((0.0, 10.0, 0.5, 0.5, 0.5, 0.5, 4))
    >>> m.to_dict()["values"][0][:2]
    [0.2, None]
    """

    def __init__(self, grid: covplan.Grid, cps_per_usv_h: float) -> None:
        self.grid = grid
        self.cps_per_usv_h = cps_per_usv_h
        self.counts: NDArray[np.float64] = np.zeros(grid.shape)
        self.seconds: NDArray[np.float64] = np.zeros(grid.shape)

    def add(self, row: Row) -> None:
        """Bin one counting interval ``(t0, t1, x0, y0, x1, y1, counts)``."""
        mid = [((row[2] + row[4]) / 2, (row[3] + row[5]) / 2)]
        r, c = self.grid.to_cell(mid)[0]
        self.counts[r, c] += row[6]
        self.seconds[r, c] += row[1] - row[0]

    def to_dict(self) -> dict[str, Any]:
        """``{"origin", "dx", "dy", "values"}`` with ``values[row][col]`` (None: no interval)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            dose = self.counts / self.seconds / self.cps_per_usv_h
        values = [[float(v) if np.isfinite(v) else None for v in row] for row in dose]
        return {"origin": list(self.grid.origin), "dx": self.grid.dx, "dy": self.grid.dy,
                "values": values}


@dataclass
class Plans:
    """What was planned and found while driving (part of a checkpoint)."""

    plan: dict[str, Any] = field(default_factory=dict)  # the first walk's summary
    survey: dict[str, Any] = field(default_factory=dict)  # radmap.plan_survey's summary
    cruise_mps: float | None = None  # speed of re-planned first-pass legs
    blocked: list[Cell] = field(default_factory=list)
    unreachable: list[Cell] = field(default_factory=list)
    replans: list[dict[str, Any]] = field(default_factory=list)
    extra_passes: list[list[list[int]]] = field(default_factory=list)  # cells of passes 2, 3..


@dataclass
class Progress:
    """Everything a mission changes while it runs: what a checkpoint restores."""

    rng: np.random.Generator
    drive: Drive
    counting: Counting
    plans: Plans
    live: LiveDoseMap
    phase: Phase = Phase.PLAN
    t_start: float = 0.0
    alarm: bool = False
    message: str = ""
    driven: list[tuple[float, float]] = field(default_factory=list)
    truth: list[tuple[float, float]] = field(default_factory=list)
    wall: dict[str, float] = field(default_factory=dict)  # wall-clock seconds per phase
    cpu: dict[str, float] = field(default_factory=dict)  # the process's CPU seconds per phase
    #: The sequential test fed every counting row (adaptive timing; None otherwise)
    sequential: SequentialClearance | None = None
