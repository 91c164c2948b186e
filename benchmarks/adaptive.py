"""adaptive: the survey that sets its pace from the counts (radmap.SequentialClearance) against
the planned survey (radmap.plan_survey) and the SPRT lower bound (radmap.sprt_lower_bound).

Rooms: the thesis room (4 x 4 m, the 5 x 5 serpentine) and an 8 x 6 m room (serpentine 0.5 m
apart), bounds 0.3 m from the walls, trigger 0.15 uSv/h at 1 m, SBM-20-like counter 0.1 m above
the floor, 0.1 uSv/h background, F-18 decaying from the survey's start, the thesis robot's limits
(the mission's wheel headroom) with both surveys capped at ``--top-speed`` (the scenario's
0.05 m/s, as the mission caps its planned survey, by default; 0 for the wheels' limit alone).
Cases: clean rooms, and one source at 1.0x and 1.5x the trigger placed uniformly inside the bounds
(corners and walls included). Counts are simulated interval by interval (1 s) by
``radmap.expected_counts`` and Poisson draws.

The pace rule: the planned survey's route and timing are followed; on a stretch where no place
within ``--pace-reach`` of the robot is undecided the robot drives at its top speed and skips the
planned stops, elsewhere it keeps the planned speed and stops (a stop ends early once its places
are decided); turns on the spot keep their planned time. The survey ends as soon as every place
is cleared (the room is certified clean). After the route, while no alarm was
raised and time is left, the robot drives (top speed, straight) to the nearest undecided place
and counts there until it is decided. The whole survey is truncated at the planned survey's
duration: places still undecided then leave the room "undetermined". Acceleration is not
modelled on the adaptive legs (a switch of speed costs under 0.1 s at 0.5 m/s^2).

The planned survey's verdict is ``radmap.clearance`` on counts simulated along its track in the
same rooms (the first ``--planned-rooms`` of each case: it costs seconds per room). Room seeds
start at ``--seed`` (50000 by default); development used seeds 900-911.

Results (seeds 50000-50039, 40 rooms per case and size; commit 3c8f365 and after). At the
scenario's 0.05 m/s: clean rooms 40/40 "clean" in both sizes, median (p90) 319 s (335 s) against
the planned 430 s in the thesis room (0.74; the SPRT bound 267 s, 1.20x) and 1564 s (1672 s)
against 1753 s in the 8 x 6 m room (0.89; bound 1333 s, 1.17x): the planned survey already
drives most of the route at the cap, so the goal of 0.6 is out of reach there. At the wheels'
limit (``--top-speed 0``, 0.15 m/s): 140 s (156 s) against 468 s (0.30; bound 120 s, 1.16x)
and 630 s (658 s) against 1250 s (0.50; bound 579 s, 1.09x), 40/40 clean each. A source at the
trigger: 0 "clean" of 40 in every size and speed (all contaminated); at 1.5x the trigger: 40/40
contaminated, the first alarm on average at 99 s / 644 s (0.05 m/s) and 67 s / 323 s (wheels'
limit), under half the planned time in each. The test: 0.4-0.5 ms CPU per 0.1 s interval, under
0.5 % of one core at 10 Hz.
"""

from __future__ import annotations

import argparse
import math
import time
from typing import Any

import numpy as np

import radmap
import trajopt
from benchmarks.common import progress, table
from benchmarks.radmap import INNER, thesis_route
from radmap.sequential import SequentialClearance, sprt_lower_bound
from radscan.motion import WHEEL_HEADROOM
from trajopt.robot_model import WHEEL_SPEED_MAX_MPS

TRIGGER = 0.15
ISOTOPE = "F-18"
CASES = {"clean": 0.0, "1.0 x trigger": 1.0, "1.5 x trigger": 1.5}


def _serpentine(w: float, h: float) -> np.ndarray:
    cols = np.arange(0.35, w - 0.3, 0.5)
    return np.array([(x, y) for i, y in enumerate(np.arange(0.35, h - 0.3, 0.5))
                     for x in (cols if i % 2 == 0 else cols[::-1])])


ROOMS = {"thesis 4 x 4 m": (thesis_route, INNER),
         "8 x 6 m": (lambda: _serpentine(8.0, 6.0), (0.3, 7.7, 0.3, 5.7))}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rooms", type=int, default=40, help="rooms per case and room size")
    parser.add_argument("--planned-rooms", type=int, default=10,
                        help="rooms per case judged by radmap.clearance on the planned survey")
    parser.add_argument("--seed", type=int, default=50000, help="first room seed")
    parser.add_argument("--sizes", help="comma-separated room names (default: all)")
    parser.add_argument("--pace-reach", type=float, default=0.5,
                        help="undecided places within this distance (m) slow the robot")
    parser.add_argument("--top-speed", type=float, default=SCENARIO_SPEED_MPS,
                        help="speed cap (m/s) of both surveys; 0: the wheels' limit alone")
    parser.add_argument("--quick", action="store_true", help="two rooms per case, thesis room only")


#: The scenario's speed, the cap of the mission's planned survey (``radscan.planning``).
SCENARIO_SPEED_MPS = 0.05
_TOP = {"speed": SCENARIO_SPEED_MPS}


def limits() -> trajopt.Limits:
    """The thesis robot's limits as the mission sets them (the wheel headroom), capped at the
    top speed of this run (``--top-speed``: the scenario's 0.05 m/s by default)."""
    return trajopt.Limits(v_max=_TOP["speed"], wheel_speed=WHEEL_HEADROOM * WHEEL_SPEED_MAX_MPS)


class Room:
    """One simulated room: its truth, the counts drawn interval by interval, the test."""

    def __init__(self, det: radmap.Detector, truth: list[tuple[float, float, float]],
                 rng: np.random.Generator, test: SequentialClearance) -> None:
        self.det, self.truth, self.rng, self.test = det, truth, rng, test
        self.decay = radmap.Decay(ISOTOPE)
        self.t = 0.0
        self.rows: list[tuple[float, float, float, float, float, float, int]] = []

    def count(self, dt: float, x0: float, y0: float, x1: float, y1: float) -> None:
        m = radmap.Measurements([self.t], [self.t + dt], [x0], [y0], [x1], [y1], [0])
        mu = float(radmap.expected_counts(m, self.det, self.truth, decay=self.decay)[0])
        n = int(self.rng.poisson(mu))
        self.test.update(dt, x0, y0, x1, y1, n)
        self.rows.append((self.t, self.t + dt, x0, y0, x1, y1, n))
        self.t += dt

    def done(self) -> bool:
        """Every place cleared: the room is certified and the robot stops."""
        return self.test.status is radmap.Status.CLEAN

    def open_near(self, x: float, y: float, reach: float) -> bool:
        idx = self.test.near(x, y, x, y, reach)
        return bool(np.any(self.test.undecided[idx]))


def adaptive_run(room: Room, survey: radmap.Survey, lim: trajopt.Limits, reach: float,
                 interval_s: float = 1.0) -> None:
    """Drive the planned route by the pace rule (module notes), then revisit; truncated at the
    planned survey's duration."""
    budget = survey.duration_s
    v_top = lim.speed
    t, x, y, hold = survey.t, survey.x, survey.y, survey.hold
    for j in range(1, t.size):
        if room.t >= budget or room.done():
            return
        planned = float(t[j] - t[j - 1])
        length = math.hypot(x[j] - x[j - 1], y[j] - y[j - 1])
        if length == 0.0:  # a stop (hold) or a turn on the spot
            left = planned
            while left > 1e-9 and room.t < budget and not room.done():
                if hold[j] and not room.open_near(x[j], y[j], reach):
                    break
                dt = min(interval_s, left, budget - room.t)
                room.count(dt, x[j], y[j], x[j], y[j])
                left -= dt
            continue
        v_plan = length / planned
        s = 0.0
        while s < length - 1e-9 and room.t < budget and not room.done():
            px = x[j - 1] + (x[j] - x[j - 1]) * s / length
            py = y[j - 1] + (y[j] - y[j - 1]) * s / length
            v = v_plan if room.open_near(px, py, reach) else max(v_top, v_plan)
            ds = min(v * interval_s, length - s, v * (budget - room.t))
            s1 = s + ds
            room.count(ds / v, px, py, x[j - 1] + (x[j] - x[j - 1]) * s1 / length,
                       y[j - 1] + (y[j] - y[j - 1]) * s1 / length)
            s = s1
    # revisits: nearest undecided place, straight at top speed, count there until decided
    here = (float(x[-1]), float(y[-1]))
    test = room.test
    while room.t < budget and test.status is radmap.Status.UNDETERMINED:
        open_idx = np.flatnonzero(test.undecided)
        d = np.hypot(test.x[open_idx] - here[0], test.y[open_idx] - here[1])
        k = int(open_idx[np.argmin(d)])
        gx, gy = float(test.x[k]), float(test.y[k])
        dist = float(d.min())
        s = 0.0
        while s < dist - 1e-9 and room.t < budget:
            ds = min(v_top * interval_s, dist - s, v_top * (budget - room.t))
            a, b = s / dist, (s + ds) / dist
            room.count(ds / v_top, here[0] + (gx - here[0]) * a, here[1] + (gy - here[1]) * a,
                       here[0] + (gx - here[0]) * b, here[1] + (gy - here[1]) * b)
            s += ds
        here = (gx, gy)
        while room.t < budget and test.state[k] == 0:
            room.count(min(interval_s, budget - room.t), gx, gy, gx, gy)


def _truth(rng: np.random.Generator, bounds: tuple[float, ...], factor: float
           ) -> list[tuple[float, float, float]]:
    if factor == 0.0:
        return []
    return [(float(rng.uniform(bounds[0], bounds[1])), float(rng.uniform(bounds[2], bounds[3])),
             factor * TRIGGER)]


def room_case(name: str, case: str, rooms: int, planned_rooms: int, seed: int, reach: float
              ) -> dict[str, Any]:
    route_of, bounds = ROOMS[name]
    det, lim = radmap.Detector(), limits()
    decay = radmap.Decay(ISOTOPE)
    survey = _plan(name)
    runs = []
    for k in range(rooms):
        rng = np.random.default_rng(seed + k)
        truth = _truth(rng, bounds, CASES[case])
        test = SequentialClearance(det, bounds, TRIGGER, decay=decay)
        room = Room(det, truth, rng, test)
        adaptive_run(room, survey, lim, reach)
        run: dict[str, Any] = {"seed": seed + k, "truth": truth, "status": str(test.status),
                               "time_s": room.t, "first_alarm_s": test.first_alarm_s,
                               "undecided": int(test.undecided.sum()),
                               "update_us": 1e6 * test.update_s / max(1, test.intervals)}
        if k < planned_rooms:
            meas = radmap.simulate(truth, det, survey.t, survey.x, survey.y, seed=rng,
                                   decay=decay)
            run["planned_status"] = str(radmap.clearance(meas, det, bounds, TRIGGER,
                                                         decay=decay, seed=seed + k).status)
        runs.append(run)
        progress("adaptive", f"{name} {case}: {k + 1}/{rooms}", transient=True)
    times = np.array([r["time_s"] for r in runs])
    alarms = [r["first_alarm_s"] for r in runs if r["first_alarm_s"] is not None]
    planned = [r["planned_status"] for r in runs if "planned_status" in r]
    return {"room": name, "case": case, "rooms": rooms, "runs": runs,
            "median_s": float(np.median(times)), "p90_s": float(np.percentile(times, 90)),
            **{v: sum(r["status"] == v for r in runs)
               for v in ("clean", "contaminated", "undetermined")},
            "mean_first_alarm_s": float(np.mean(alarms)) if alarms else None,
            "planned_s": survey.duration_s, "planned_rooms": len(planned),
            **{f"planned_{v}": planned.count(v) for v in ("clean", "contaminated",
                                                          "undetermined")},
            "update_us": float(np.mean([r["update_us"] for r in runs]))}


_PLANS: dict[str, radmap.Survey] = {}


def _plan(name: str) -> radmap.Survey:
    """The planned survey of the room as the mission plans it (places every detector height)."""
    if name not in _PLANS:
        route_of, bounds = ROOMS[name]
        det = radmap.Detector()
        _PLANS[name] = radmap.plan_survey(route_of(), det, bounds, TRIGGER, limits=limits(),
                                          spacing_m=det.height_m, decay=radmap.Decay(ISOTOPE),
                                          seed=0)
    return _PLANS[name]


def wall_time(interval_s: float = 0.1, seconds: float = 120.0) -> dict[str, Any]:
    """The test's cost per interval at 10 Hz on the thesis route's first ``seconds`` (a clean
    room), as a share of one core."""
    survey = _plan("thesis 4 x 4 m")
    det = radmap.Detector()
    keep = survey.t <= seconds
    meas = radmap.simulate([], det, survey.t[keep], survey.x[keep], survey.y[keep],
                           interval_s=interval_s, seed=1)
    test = SequentialClearance(det, INNER, TRIGGER, decay=radmap.Decay(ISOTOPE))
    start = time.process_time()
    test.feed(meas)
    cpu = time.process_time() - start
    per = cpu / len(meas)
    return {"interval_s": interval_s, "intervals": len(meas), "cpu_per_update_us": 1e6 * per,
            "core_share": per / interval_s}


def run(args: argparse.Namespace) -> dict[str, Any]:
    _TOP["speed"] = args.top_speed if args.top_speed > 0 else math.inf
    _PLANS.clear()
    rooms = 2 if args.quick else args.rooms
    planned_rooms = min(rooms, 1 if args.quick else args.planned_rooms)
    names = (["thesis 4 x 4 m"] if args.quick else
             args.sizes.split(",") if args.sizes else list(ROOMS))
    unknown = sorted(set(names) - set(ROOMS))
    if unknown:
        raise SystemExit(f"unknown room(s) {', '.join(unknown)}; known: {', '.join(ROOMS)}")
    results, bounds_rows = [], []
    for name in names:
        progress("adaptive", f"{name}: planning ...")
        survey = _plan(name)
        route_of, bounds = ROOMS[name]
        bound = sprt_lower_bound(route_of(), radmap.Detector(), bounds, TRIGGER, limits=limits(),
                                 test_places=SequentialClearance(radmap.Detector(), bounds,
                                                                 TRIGGER).x.size)
        bounds_rows.append({"room": name, "planned_s": survey.duration_s,
                            "sprt_bound_s": bound.duration_s, "bound": bound.to_dict()})
        for case in CASES:
            results.append(room_case(name, case, rooms, planned_rooms, args.seed, args.pace_reach))
    print(table(["room", "case", "rooms", "median s", "p90 s", "clean", "contam.", "undet.",
                 "first alarm s", "planned s", "planned clean/contam./undet.", "us/update"],
                [[r["room"], r["case"], r["rooms"], f"{r['median_s']:.0f}", f"{r['p90_s']:.0f}",
                  r["clean"], r["contaminated"], r["undetermined"],
                  "" if r["mean_first_alarm_s"] is None else f"{r['mean_first_alarm_s']:.0f}",
                  f"{r['planned_s']:.0f}",
                  f"{r['planned_clean']}/{r['planned_contaminated']}/{r['planned_undetermined']}"
                  f" of {r['planned_rooms']}", f"{r['update_us']:.0f}"] for r in results]))
    print(table(["room", "planned s", "SPRT lower bound s", "clean median s",
                 "median / planned", "median / bound"],
                [[b["room"], f"{b['planned_s']:.0f}", f"{b['sprt_bound_s']:.0f}",
                  f"{m:.0f}", f"{m / b['planned_s']:.2f}", f"{m / b['sprt_bound_s']:.2f}"]
                 for b in bounds_rows
                 for m in [next(r["median_s"] for r in results
                                if r["room"] == b["room"] and r["case"] == "clean")]]))
    wall = wall_time()
    print(f"top speed {limits().speed:.3f} m/s; wall time at 10 Hz: "
          f"{wall['cpu_per_update_us']:.0f} us CPU per update, "
          f"{100 * wall['core_share']:.2f} % of one core")
    return {"suite": "adaptive", "trigger": TRIGGER, "seed": args.seed,
            "top_speed_mps": limits().speed,
            "pace_reach_m": args.pace_reach, "cases": results, "bounds": bounds_rows,
            "wall": wall}
