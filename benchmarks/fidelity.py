"""fidelity: the experiments behind FIDELITY.md (GA readings, controller ranking, Table 5.14 room).

Three experiments, each answering a question that the thesis's chapter 5 leaves open:

- ``ga``: which reading of sections 4.2.4-4.2.5 makes the GA behave as the thesis reports
  (Tables 5.3-5.4, Figures 5.3-5.9)? Initial population: eq. 4.21 as printed, walking on at random
  until it stands on the goal (``covplan``'s faithful GA), or eq. 4.21 then the shortest way to the
  goal once every cell is visited, or the least-visited neighbour first (ties at random) then the
  shortest way. Selection: the best 10 % and 90 % at random from the rest of the pool
  (``covplan``'s reading of "the remaining 90 % are selected randomly from the ordered
  chromosomes"), or plain truncation (the best of the pool). Crossover and mutation are
  ``covplan``'s kernels, Table 5.1 parameters, 20 seeds.
- ``ranking``: why the thesis finds point following better than segment following (Table 5.9) and
  we find the opposite: both thesis controllers at their simulation gains on the kinematic
  ``hwio.SimRobot`` fed by the true pose, by the de-biased simulated Pozyx and by the raw one.
- ``room``: a stand-in for Table 5.14: the real-robot gains (Tables 5.12-5.13), odometry with
  systematic errors, the gated EKF (``localize.MedianGate`` then ``localize.Ekf``), and Pozyx
  fixes whose noise grows with the turn rate and near the room's centre, as the thesis saw
  (section 5.4.3, Figures 5.18-5.19); the extra noise's size is our assumption (the figures that
  showed it did not survive).
"""

from __future__ import annotations

import argparse
import math
import statistics
from dataclasses import replace
from typing import Any

import numpy as np

import covplan
import localize
from benchmarks.common import progress, table, tracked
from benchmarks.localize import GATED_EKF, P0_SIGMA, REAL_ROOM
from hwio import SimRobot
from hwio.sim import SimParams
from trajopt import THESIS_SPEED_MPS, thesis_spline
from trajopt.control import (
    PointFollower,
    PozyxPose,
    Reference,
    SegmentFollower,
    TruePose,
    run_closed_loop,
)

THESIS_GA = {"thesis-5x5": 27, "thesis-8x8A": 75, "thesis-8x8B": 71, "thesis-8x8C": 72}
THESIS_HEURISTIC = {"thesis-5x5": 25, "thesis-8x8A": 70, "thesis-8x8B": 75, "thesis-8x8C": 83}
START = (0.67, 0.67, math.pi / 2)
#: Extra Pozyx noise of the Table 5.14 stand-in (assumed): standard deviation per axis, metres,
#: per rad/s of turn rate, and at the room's centre (Gaussian bump of radius CENTRE_RADIUS_M).
TURN_NOISE_M_PER_RAD_S = 0.05
CENTRE_NOISE_M = 0.08
CENTRE_M = (2.0, 2.0)
CENTRE_RADIUS_M = 0.6
DELAYS = (1, 2, 3)  # command delays of the ranking experiment, in 40 ms control periods


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--only", nargs="*", choices=["ga", "ranking", "room"], default=None,
                        help="run only these experiments")
    parser.add_argument("--seeds", type=int, default=20, help="GA seeds per reading and grid")
    parser.add_argument("--loop-seeds", type=int, default=5,
                        help="closed-loop runs per row (ranking, room)")


# --- GA readings --------------------------------------------------------------------------------


def _eq_4_21(visits: np.ndarray) -> np.ndarray:
    total = visits.sum()
    if len(visits) == 1:
        return np.ones(1)
    if total == 0:
        return np.full(len(visits), 1.0 / len(visits))
    return (total - visits) / ((len(visits) - 1) * total)


def _least_visited(visits: np.ndarray) -> np.ndarray:
    least = visits == visits.min()
    return least / least.sum()


def _cover_walk(graph, start: int, goal: int, weights, to_goal: dict | None,
                rng: np.random.Generator) -> list[int]:
    """A random cover walk; with ``to_goal`` (BFS distances) it ends by a shortest way."""
    visits = np.zeros(graph.n, dtype=np.int64)
    visits[start] = 1
    walk, left = [start], graph.n - 1
    while left > 0 or walk[-1] != goal:
        options = graph.neighbor[walk[-1]]
        options = options[options >= 0]
        if left == 0 and to_goal is not None:
            here = to_goal[walk[-1]]
            options = options[to_goal[options] == here - 1]
            nxt = int(rng.choice(options))
        else:
            nxt = int(options[rng.choice(len(options), p=weights(visits[options]))])
        left -= int(visits[nxt] == 0)
        visits[nxt] += 1
        walk.append(nxt)
    return walk


READINGS = {
    "eq. 4.21, walk on to the goal (ours)": None,
    "eq. 4.21, then shortest way": _eq_4_21,
    "least visited first, then shortest way": _least_visited,
}
SELECTIONS = {"10 % best + 90 % random (ours)": False, "truncation (best of pool)": True}


def _initial(problem, reading, size: int, rng: np.random.Generator):
    from covplan.solvers import genetic_ops as ops

    graph, s, g = problem.graph, problem.start_index, problem.goal_index
    if READINGS[reading] is None:
        flat, offsets = ops.initial_population(graph.neighbor, s, g, size, 4 * graph.n ** 2 + 8,
                                               int(rng.integers(2**31 - 1)))
        walks = [flat[offsets[i]:offsets[i + 1]] for i in range(size)]
    else:
        to_goal = graph.bfs_distances(g)
        walks = [np.array(_cover_walk(graph, s, g, READINGS[reading], to_goal, rng))
                 for _ in range(size)]
    lens = np.array([len(w) for w in walks], dtype=np.int64)
    pop = np.zeros((size, int(lens.max()) + 2 * graph.n), dtype=np.int64)
    for i, w in enumerate(walks):
        pop[i, : len(w)] = w
    return pop, lens


def _ga_run(problem, reading: str, truncation: bool, seed: int) -> tuple[int, float, int]:
    """Initial best, initial mean and final best of one GA run (Table 5.1 parameters)."""
    from covplan.solvers import genetic_ops as ops
    from covplan.solvers.genetic import GeneticParams

    params = GeneticParams()
    rng = np.random.default_rng(seed)
    pop, lens = _initial(problem, reading, params.population, rng)
    first = (int(lens.min()), float(lens.mean()))
    elite = params.population if truncation else params.n_elite
    no_distances = np.zeros((0, 0), dtype=np.int64)
    for _ in range(params.iterations):
        pop, lens = ops.generation(pop, lens, problem.graph.neighbor, params.crossover,
                                   params.mutation, elite, False, no_distances,
                                   problem.goal_index, int(rng.integers(2**31 - 1)))
    return first[0], first[1], int(lens.min())


def ga_readings(seeds: int) -> tuple[list[list[Any]], list[dict[str, Any]]]:
    rows, out = [], []
    for name in ["thesis-5x5", "thesis-8x8A", "thesis-8x8B", "thesis-8x8C"]:
        problem = covplan.load_instance(name)
        for reading in READINGS:
            for selection, truncation in SELECTIONS.items():
                runs = [_ga_run(problem, reading, truncation, seed)
                        for seed in tracked("fidelity", f"{name} {reading[:20]}", range(seeds))]
                init_best = [r[0] for r in runs]
                init_mean = [r[1] for r in runs]
                final = [r[2] for r in runs]
                below = sum(b < THESIS_HEURISTIC[name] for b in init_best)
                out.append({"grid": name, "reading": reading, "selection": selection,
                            "initial_best": init_best, "initial_mean": init_mean,
                            "final_best": final, "thesis_ga": THESIS_GA[name]})
                rows.append([name, reading, selection,
                             f"{min(init_best)}/{statistics.median(init_best):g}",
                             f"{statistics.median(init_mean):.0f}", f"{below}/{seeds}",
                             f"{min(final)}/{statistics.median(final):g}/{max(final)}",
                             THESIS_GA[name], THESIS_HEURISTIC[name]])
    return rows, out


# --- closed loops -------------------------------------------------------------------------------


class CentreNoise:
    """A SimRobot whose Pozyx fixes get extra noise near the room's centre, as the thesis saw.

    The turn-rate noise is the simulator's own (``SimParams.uwb_turn_noise``); the sizes are the
    module constants. Everything else is the wrapped robot's.
    """

    def __init__(self, robot: SimRobot, seed: int) -> None:
        self._robot = robot
        self._rng = np.random.default_rng(seed + 7919)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._robot, name)

    def read_uwb(self) -> Any:
        fix = self._robot.read_uwb()
        if fix is None:
            return None
        x, y = self._robot.true_pose[:2]
        near = math.exp(-((x - CENTRE_M[0]) ** 2 + (y - CENTRE_M[1]) ** 2)
                        / (2 * CENTRE_RADIUS_M**2))
        dx, dy = self._rng.normal(0.0, CENTRE_NOISE_M * near, 2)
        return type(fix)(**{**fix.__dict__, "x": fix.x + dx, "y": fix.y + dy})


class Delayed:
    """A SimRobot whose wheels take each command ``periods`` control periods late.

    Stands for what the kinematic simulator leaves out and the thesis's set-up had: the ControlApp
    on a PC commanding SimTwo's dynamic robot over UDP (transport, motor response, inertia).
    """

    def __init__(self, robot: SimRobot, periods: int) -> None:
        self._robot = robot
        self._queue = [(0.0, 0.0)] * periods

    def __getattr__(self, name: str) -> Any:
        return getattr(self._robot, name)

    def set_wheel_speeds(self, left: float, right: float) -> None:
        self._queue.append((left, right))
        self._robot.set_wheel_speeds(*self._queue.pop(0))

    def stop(self) -> None:
        self._queue = [(0.0, 0.0)] * len(self._queue)
        self._robot.stop()


def _gated_ekf() -> localize.EkfPose:
    """Step-count odometry and median-gated, de-biased Pozyx fixes fused by the EKF (Fig. 4.1),
    tuned as in the localize suite's real-room closed loop."""
    return localize.EkfPose(GATED_EKF, sigma0=P0_SIGMA,
                            gate=localize.MedianGate(window=5, threshold=0.3))


def _tour() -> tuple[np.ndarray, Reference]:
    xs = 0.67 * np.arange(1, 6)
    wps = np.array([(x, y) for j, x in enumerate(xs) for y in (xs if j % 2 == 0 else xs[::-1])])
    spline = thesis_spline(wps)
    return spline.samples, Reference.from_path(spline.path(ds=0.005), speed=THESIS_SPEED_MPS)


def _loop(make_robot, controller, source, seeds: int, label: str) -> dict[str, Any]:
    samples, ref = _tour()
    errors, durations, finished = [], [], 0
    for seed in tracked("fidelity", label, range(seeds)):
        res = run_closed_loop(make_robot(seed), controller(), ref, source(), pose0=START)
        errors.append(localize.path_error(samples, res.driven))
        durations.append(res.duration_s)
        finished += int(res.finished)
    return {"error": errors, "duration_s": durations, "finished": finished}


def ranking(seeds: int) -> tuple[list[list[Any]], list[dict[str, Any]]]:
    controllers = {"point-following": PointFollower, "segment-following": SegmentFollower}
    sources = {"true pose": TruePose, "pozyx de-biased":
               lambda: PozyxPose(localize.THESIS_UWB_BIAS), "pozyx raw": lambda: PozyxPose()}
    cases = [(src, 0) for src in sources] + [(src, k) for k in DELAYS for src in list(sources)[:2]]
    rows, out = [], []
    for src, delay in cases:
        for name, ctrl in controllers.items():
            def robot(seed: int, delay: int = delay) -> Any:
                sim = SimRobot(SimParams(), start=START, seed=seed)
                return Delayed(sim, delay) if delay else sim

            r = _loop(robot, ctrl, sources[src], seeds, f"ranking {name}, {src}, delay {delay}")
            out.append({"controller": name, "pose": src, "delay_periods": delay, **r})
            rows.append([name, src, f"{delay * 40} ms", statistics.median(r["error"]),
                         min(r["error"]), max(r["error"]), statistics.median(r["duration_s"]),
                         f"{r['finished']}/{seeds}"])
    return rows, out


def room(seeds: int) -> tuple[list[list[Any]], list[dict[str, Any]]]:
    controllers = {"point-following": PointFollower,
                   "segment-following": lambda: SegmentFollower(k_theta=6.0, k_error=22.0)}
    robots = {
        "thesis Pozyx model": lambda seed: SimRobot(REAL_ROOM, start=START, seed=seed),
        "+ turn-rate and centre noise": lambda seed: CentreNoise(
            SimRobot(replace(REAL_ROOM, uwb_turn_noise=TURN_NOISE_M_PER_RAD_S), start=START,
                     seed=seed), seed),
    }
    rows, out = [], []
    for pozyx, make_robot in robots.items():
        for name, ctrl in controllers.items():
            r = _loop(make_robot, ctrl, _gated_ekf, seeds, f"room {name}, {pozyx}")
            out.append({"controller": name, "pozyx": pozyx, **r})
            rows.append([name, pozyx, statistics.median(r["error"]), min(r["error"]),
                         max(r["error"]), statistics.median(r["duration_s"]),
                         f"{r['finished']}/{seeds}"])
    return rows, out


def run(args: argparse.Namespace) -> dict[str, Any]:
    only = set(args.only or ["ga", "ranking", "room"])
    report: dict[str, Any] = {"suite": "fidelity"}
    if "ga" in only:
        progress("fidelity", "GA readings ...")
        rows, report["ga"] = ga_readings(args.seeds)
        print(f"GA readings, Table 5.1 parameters, {args.seeds} seeds; initial best min/median, "
              "initial mean (median over seeds), seeds whose initial best beats the thesis "
              "heuristic, final best/median/worst")
        print(table(["grid", "initial population", "selection", "init best", "init mean",
                     "init < heur", "final", "thesis GA", "thesis heur"], rows))
    if "ranking" in only:
        rows, report["ranking"] = ranking(args.loop_seeds)
        print(f"\nthesis controllers, simulation gains (Tables 5.7-5.8), kinematic SimRobot, "
              f"eq. 5.1 (m^2), {args.loop_seeds} seeds; thesis: point 0.1970, segment 0.7231")
        print(table(["controller", "pose", "command delay", "median", "min", "max", "tour s",
                     "finished"], rows))
    if "room" in only:
        rows, report["room"] = room(args.loop_seeds)
        print(f"\nTable 5.14 stand-in: real gains (Tables 5.12-5.13), odometry errors, gated EKF, "
              f"eq. 5.1 (m^2) against the true path, {args.loop_seeds} seeds; thesis: point "
              "0.4245, segment 0.7658")
        print(table(["controller", "Pozyx", "median", "min", "max", "tour s", "finished"], rows))
    return report
