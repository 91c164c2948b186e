"""A mission's routes: the first pass, the re-plans around obstacles and the later passes.

Each function takes values and returns values (no robot, no files):

* :func:`first_pass`: the coverage walk of the known map (``covplan.solve``, method ``auto``,
  stopped by a work limit so a seed gives the same walk on any machine) and its time law: timed
  by :func:`radmap.plan_survey` to the detection limit (``"timing": "survey"``) or the thesis
  spline at constant speed (``"constant"``);
* :func:`around_obstacle`: the rest of the walk when a cell ahead turned out blocked
  (``covplan.replan``);
* :func:`later_pass_cells` and :func:`later_pass`: the cells nearest the places a verdict left
  undetermined and a walk over just those, driven slower with stops (:func:`pass_timing`).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

import covplan
import radmap
import trajopt
from covplan.types import Seed
from radscan.motion import WHEEL_HEADROOM, Leg, TimeLaw, make_leg, timed_leg
from radscan.scenario import Cell, Scenario
from trajopt.robot_model import WHEEL_SPEED_MAX_MPS

log = logging.getLogger(__name__)

Array = NDArray[np.float64]

#: Later passes drive this much slower than the first (longer counting per place).
SECOND_PASS_SLOWDOWN = 3.0
#: Stop at each cell of the first later pass (s); each further pass stops twice as long.
SECOND_PASS_STOP_S = 10.0
#: Most passes after the first.
MAX_EXTRA_PASSES = 3


@dataclass(frozen=True)
class FirstPass:
    """The first pass: its leg, the planner's summary, the survey's summary (empty unless timed
    to the detection limit) and the cruise speed re-planned first-pass legs keep (None: the
    scenario's)."""

    leg: Leg
    plan: dict[str, Any]
    survey: dict[str, Any]
    cruise_mps: float | None


def known_grid(grid: covplan.Grid, blocked: Sequence[Cell]) -> covplan.Grid:
    """``grid`` with the cells found blocked while driving taken out."""
    free = grid.free.copy()
    for cell in blocked:
        free[cell] = False
    return covplan.Grid(free, dx=grid.dx, dy=grid.dy, origin=grid.origin)


def start_pose(scenario: Scenario) -> Array:
    """Where the robot stands at the start: the start cell, facing +x."""
    room = scenario.room
    x, y = room.grid.to_world([room.start])[0]
    return np.array([x, y, 0.0])


def pass_timing(scenario: Scenario, pass_no: int, track_width_m: float,
                speed_mps: float | None = None) -> TimeLaw:
    """The time law of pass ``pass_no`` (1, 2, ...) for a robot of that track width.

    The first pass drives at ``speed_mps`` (the scenario's speed by default; after a re-plan,
    the survey's median speed); each later one over the places still undetermined drives slower
    and stops at every cell, twice as long as the pass before.
    """
    if pass_no == 1:
        return TimeLaw(scenario.speed_mps if speed_mps is None else speed_mps, track_width_m)
    stop = SECOND_PASS_STOP_S * 2.0 ** (pass_no - 2)
    return TimeLaw(scenario.speed_mps / SECOND_PASS_SLOWDOWN, track_width_m,
                   dwell=trajopt.Dwell(stop_s=stop))


def survey_plan(scenario: Scenario, cells: NDArray[np.int64],
                track_width_m: float) -> radmap.Survey:
    """The first pass's timing along the cells (straight lines, turns on the spot) such that a
    trigger-level source anywhere in the room is detected with 95 % probability
    (:func:`radmap.plan_survey`), within the robot's wheel limits and the scenario's speed."""
    s = scenario
    limits = trajopt.Limits(v_max=s.speed_mps, wheel_speed=WHEEL_HEADROOM * WHEEL_SPEED_MAX_MPS,
                            track_width=track_width_m)
    # places tested every detector height: the width of the sharpest response (radmap's advice)
    return radmap.plan_survey(s.room.grid.to_world(cells), s.detector, s.room.bounds, s.trigger,
                              limits=limits, spacing_m=s.detector.height_m)


def first_pass(scenario: Scenario, track_width_m: float, rng: np.random.Generator, *,
               time_limit_s: float) -> FirstPass:
    """Plan the coverage walk of the known map and time it (see the module's summary)."""
    problem = scenario.room.problem
    result = covplan.solve(problem, method="auto", time_limit=time_limit_s, seed=rng)
    plan = {k: v for k, v in result.to_dict().items() if k != "path"}
    plan["cells_required"] = int(problem.n_cells)
    log.info("plan: %d waypoints for %d cells (bound %d, %s) in %.3f s", result.cost,
             problem.n_cells, result.lower_bound, result.status.value, result.runtime_s)
    pose = start_pose(scenario)
    grid = scenario.room.grid
    if scenario.timing != "survey" or len(result.path) < 2:
        leg = make_leg(1, result.path, grid, pose, pass_timing(scenario, 1, track_width_m))
        return FirstPass(leg, plan, {}, None)
    survey = survey_plan(scenario, result.path, track_width_m)
    log.info("survey timed to the detection limit: %.0f s (constant speed: %.0f s)",
             survey.duration_s, survey.baseline_duration_s)
    xy = np.column_stack([survey.x, survey.y])
    leg = timed_leg(1, result.path, grid, pose, survey.t, xy,
                    pass_timing(scenario, 1, track_width_m))
    summary = {k: v for k, v in survey.to_dict().items() if k not in "txy"}
    return FirstPass(leg, plan, summary, float(np.median(survey.piece_speed_mps)))


def pass_leg(scenario: Scenario, pass_no: int, cells: NDArray[np.int64], blocked: Sequence[Cell],
             pose: Array, track_width_m: float, cruise_mps: float | None) -> Leg:
    """The leg of pass ``pass_no`` through ``cells`` for a robot standing at ``pose``."""
    law = pass_timing(scenario, pass_no, track_width_m, cruise_mps)
    return make_leg(pass_no, cells, known_grid(scenario.room.grid, blocked), pose, law)


def around_obstacle(scenario: Scenario, visits: NDArray[np.int64], current: Cell,
                    blocked: Sequence[Cell], rng: np.random.Generator) -> covplan.ReplanResult:
    """The rest of the walk from ``current`` to the room's goal after the cells ``blocked``
    (all found so far) were found blocked, over the cells not yet visited."""
    room = scenario.room
    problem = covplan.CoverageProblem(room.grid, current, room.goal, skip_unreachable=True)
    return covplan.replan(problem, visits, current, list(blocked), seed=rng)


def later_pass_cells(grid: covplan.Grid, reachable: NDArray[np.bool_], xs: ArrayLike,
                     ys: ArrayLike) -> list[Cell]:
    """The cells of ``grid`` among ``reachable`` nearest the places ``(xs, ys)``, sorted.

    Examples
    --------
    >>> grid = covplan.Grid.from_room(2.0, 2.0, 0.5, 0.5)
    >>> later_pass_cells(grid, grid.free, [0.55, 1.4], [0.5, 1.6])
    [(0, 0), (2, 2)]
    """
    cells = np.argwhere(reachable)
    places = np.column_stack([np.ravel(xs), np.ravel(ys)])
    if len(places) == 0 or len(cells) == 0:
        return []
    centres = grid.to_world(cells)
    nearest = np.argmin(((places[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2), axis=1)
    return sorted({(int(cells[i, 0]), int(cells[i, 1])) for i in nearest})


def later_pass(grid: covplan.Grid, cells: Sequence[Cell], here: Cell, *,
               seed: Seed = None) -> covplan.ReplanResult:
    """A walk from ``here`` over just ``cells`` (every other cell counts as visited), ending at
    the one farthest from ``here`` so the robot does not walk back.

    Examples
    --------
    >>> grid = covplan.Grid.from_room(2.0, 2.0, 0.5, 0.5)
    >>> later_pass(grid, [(0, 2), (2, 2)], (0, 0), seed=0).path.tolist()
    [[0, 0], [0, 1], [0, 2], [1, 2], [2, 2]]
    """
    visited = grid.free.copy()
    for cell in cells:
        visited[cell] = False
    goal = max(cells, key=lambda c: (abs(c[0] - here[0]) + abs(c[1] - here[1]), c))
    problem = covplan.CoverageProblem(grid, here, goal, skip_unreachable=True)
    return covplan.replan(problem, visited, here, seed=seed)
