"""A mission's routes: the first pass, the re-plans around obstacles and the later passes.

Each function takes values and returns values (no robot, no files):

* :func:`first_pass`: the coverage walk of the known map (``covplan.solve``, method ``auto``,
  stopped by a work limit so a seed gives the same walk on any machine) and its time law: timed
  by :func:`radmap.plan_survey` to the detection limit (``"timing": "survey"``) or the thesis
  spline at constant speed (``"constant"``); adaptive timing (``"adaptive"``) drives the survey's
  leg too, its pace set while driving (:func:`top_speed`, :func:`radscan.core.move_pace`);
* :func:`around_obstacle`: the rest of the walk when a cell ahead turned out blocked
  (``covplan.replan``);
* :func:`later_pass_cells` and :func:`later_pass`: the cells nearest the places a verdict (or,
  with adaptive timing, the sequential test) left undetermined and a walk over just those, driven
  slower with stops (:func:`pass_timing`).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

import covplan
import radmap
import trajopt
from covplan.types import Seed
from radscan.core import Plans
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
#: Safety-net time limit of a re-plan, s: its kicks (covplan.replan's work limit) end it first,
#: so that a seed gives the same route on a busy machine (covplan.replan's own default, 0.05 s,
#: would let the clock decide).
REPLAN_SAFETY_S = 10.0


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


def survey_limits(scenario: Scenario, track_width_m: float) -> trajopt.Limits:
    """The limits the first pass is timed within: the robot's wheels (less the tracker's
    headroom) and the scenario's speed."""
    return trajopt.Limits(v_max=scenario.speed_mps,
                          wheel_speed=WHEEL_HEADROOM * WHEEL_SPEED_MAX_MPS,
                          track_width=track_width_m)


def top_speed(scenario: Scenario, track_width_m: float) -> float | None:
    """The speed adaptive timing drives where the places near the robot are decided: the
    fastest straight line within :func:`survey_limits` (None: the scenario's timing is not
    adaptive).

    Examples
    --------
    >>> from radscan.scenario import load_scenario
    >>> top_speed(load_scenario({"room": {"width_m": 2, "height_m": 2, "cell_m": 0.5},
    ...                          "trigger": 0.15, "timing": "adaptive"}), 0.255)
    0.05
    """
    if scenario.timing != "adaptive":
        return None
    return survey_limits(scenario, track_width_m).speed


def survey_plan(scenario: Scenario, cells: NDArray[np.int64],
                track_width_m: float) -> radmap.Survey:
    """The first pass's timing along the cells (straight lines, turns on the spot) such that a
    trigger-level source anywhere in the room is detected with 95 % probability, the isotope's
    decay over the survey counted (:func:`radmap.plan_survey`), within the robot's wheel limits
    and the scenario's speed."""
    s = scenario
    limits = survey_limits(s, track_width_m)
    # places tested every detector height: the width of the sharpest response (radmap's advice)
    decay = radmap.Decay(s.isotope) if s.isotope in radmap.HALF_LIFE_S else None
    return radmap.plan_survey(s.room.grid.to_world(cells), s.detector, s.room.bounds, s.trigger,
                              limits=limits, spacing_m=s.detector.height_m, decay=decay)


def first_pass(scenario: Scenario, track_width_m: float, rng: np.random.Generator, *,
               time_limit_s: float) -> FirstPass:
    """Plan the coverage walk of the known map and time it (see the module's summary)."""
    problem = scenario.room.problem
    result = covplan.solve(problem, method="auto", time_limit=time_limit_s, seed=rng,
                           work_limit=covplan.DEFAULT_WORK_LIMIT)
    if result.status is covplan.Status.TIME_LIMIT:
        log.warning("plan: the %.0f s safety-net time limit stopped the planner before its work "
                    "limit, so another run with this seed may plan another walk", time_limit_s)
    plan = {k: v for k, v in result.to_dict().items() if k != "path"}
    plan["cells_required"] = int(problem.n_cells)
    log.info("plan: %d waypoints for %d cells (bound %d, %s) in %.3f s", result.cost,
             problem.n_cells, result.lower_bound, result.status.value, result.runtime_s)
    pose = start_pose(scenario)
    grid = scenario.room.grid
    if scenario.timing == "constant" or len(result.path) < 2:
        leg = make_leg(1, result.path, grid, pose, pass_timing(scenario, 1, track_width_m))
        return FirstPass(leg, plan, {}, None)
    survey = survey_plan(scenario, result.path, track_width_m)
    log.info("survey timed to the detection limit: %.0f s (constant speed: %.0f s)",
             survey.duration_s, survey.baseline_duration_s)
    xy = np.column_stack([survey.x, survey.y])
    leg = timed_leg(1, result.path, grid, pose, survey.t, xy,
                    pass_timing(scenario, 1, track_width_m), hold=survey.hold)
    summary = {k: v for k, v in survey.to_dict().items() if k not in ("t", "x", "y")}
    return FirstPass(leg, plan, summary, float(np.median(survey.piece_speed_mps)))


def pass_leg(scenario: Scenario, pass_no: int, cells: NDArray[np.int64], blocked: Sequence[Cell],
             pose: Array, track_width_m: float, cruise_mps: float | None) -> Leg:
    """The leg of pass ``pass_no`` through ``cells`` for a robot standing at ``pose``."""
    law = pass_timing(scenario, pass_no, track_width_m, cruise_mps)
    return make_leg(pass_no, cells, known_grid(scenario.room.grid, blocked), pose, law)


def around_obstacle(scenario: Scenario, plans: Plans, visits: NDArray[np.int64], cell: Cell,
                    current: Cell, t_s: float, rng: np.random.Generator) -> covplan.ReplanResult:
    """The rest of the walk from ``current`` to the room's goal, over the cells not yet
    visited, now that ``cell`` was found blocked at mission time ``t_s`` (recorded in ``plans``
    with the re-plan)."""
    room = scenario.room
    plans.blocked.append(cell)
    problem = covplan.CoverageProblem(room.grid, current, room.goal, skip_unreachable=True)
    result = covplan.replan(problem, visits, current, list(plans.blocked), seed=rng,
                            time_limit=REPLAN_SAFETY_S)
    plans.unreachable = sorted(set(plans.unreachable) | set(result.unreachable))
    summary = result.to_dict()
    plans.replans.append({"t_s": t_s, "blocked": list(cell), "from": list(current),
                          **{k: summary[k] for k in ("cost", "lower_bound", "runtime_s")}})
    log.info("obstacle on cell %s: re-planned %d waypoints from %s (bound %d, %d cells cut "
             "off)", list(cell), result.cost, current, result.lower_bound,
             len(result.unreachable))
    return result


def later_pass_walk(scenario: Scenario, plans: Plans, verdict: radmap.Verdict,
                    here: Cell, rng: np.random.Generator) -> covplan.ReplanResult | None:
    """The walk of the next pass over the cells nearest the places ``verdict`` leaves
    undetermined (recorded in ``plans``); None when it leaves none."""
    if verdict.status != "undetermined":
        return None
    return open_places_walk(scenario, plans, verdict.undetermined_x, verdict.undetermined_y,
                            here, rng)


def open_places_walk(scenario: Scenario, plans: Plans, xs: ArrayLike, ys: ArrayLike, here: Cell,
                     rng: np.random.Generator) -> covplan.ReplanResult | None:
    """The walk of the next pass over the cells nearest the places ``(xs, ys)`` (recorded in
    ``plans``); None when no cell is near them."""
    room = scenario.room
    grid = known_grid(room.grid, plans.blocked)
    cells = later_pass_cells(grid, room.problem.cover_mask & grid.free, xs, ys)
    if not cells:
        return None
    plans.extra_passes.append([list(c) for c in cells])
    result = later_pass(grid, cells, here, seed=rng)
    log.info("pass %d over %d undetermined cells: %d waypoints", len(plans.extra_passes) + 1,
             len(cells), result.cost)
    return result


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
    """A walk from ``here`` over ``cells``, ending at the one farthest from ``here`` so the
    robot does not walk back.

    The free cells that ``here`` reaches without crossing ``cells`` count as visited; any that
    only ``cells`` lead to (a corner behind them) are covered too, since the walk must cross
    them anyway.

    Examples
    --------
    >>> grid = covplan.Grid.from_room(2.0, 2.0, 0.5, 0.5)
    >>> later_pass(grid, [(0, 2), (2, 2)], (0, 0), seed=0).path.tolist()
    [[0, 0], [0, 1], [0, 2], [1, 2], [2, 2]]
    >>> [0, 0] in later_pass(grid, [(0, 1), (1, 0)], (2, 2), seed=0).path.tolist()  # behind
    True
    >>> len(later_pass(grid, [(2, 2), (0, 0)], (2, 2), seed=0).path)  # from one of the cells
    5
    """
    open_cells = np.zeros(grid.shape, dtype=bool)
    for cell in cells:
        open_cells[cell] = True
    rest = grid.free & ~open_cells
    rest[here] = True  # the robot stands here, among the cells or not
    around, _ = ndimage.label(rest)  # 4-connected pieces: the one the robot is in counts visited
    visited = around == around[here]
    goal = max(cells, key=lambda c: (abs(c[0] - here[0]) + abs(c[1] - here[1]), c))
    problem = covplan.CoverageProblem(grid, here, goal, skip_unreachable=True)
    return covplan.replan(problem, visited, here, seed=seed, time_limit=REPLAN_SAFETY_S)
