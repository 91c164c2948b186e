"""soak: a long simulated scan with faults, memory watched from start to end.

One mission (``radscan.Mission``, simulated robot, as fast as the machine runs it) in a room large
enough for about ``--minutes`` of robot time, with a fault of each kind that lets the survey go on
(``hwio.sim.Fault``: UWB outages of 10 s, outlier bursts, motor-board resets, 5 s link losses)
spread over it. The resident set size (``/proc/self/statm``) is sampled at every live-state
snapshot; the table gives it after the first simulated minute, at the end of the driving, at the
very end (after the source fit and the report), its peak, and the mission's outcome and coverage.
Flat memory: the end of the driving within a few MiB of the first minute.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from typing import Any

from benchmarks.common import progress, table
from hwio.sim import Fault
from radscan.mission import Mission, MissionState
from radscan.robots import sim_robot

_PAGE = os.sysconf("SC_PAGE_SIZE")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--minutes", type=float, default=30.0,
                        help="simulated scan length to aim for (default 30)")


def _rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * _PAGE / 2**20


def _faults(seconds: float) -> tuple[Fault, ...]:
    out = []
    for k, t in enumerate(range(120, int(seconds) - 60, 240)):
        kind = ("uwb_outage", "uwb_outliers", "board_reset", "link_loss")[k % 4]
        out.append(Fault(kind, float(t), {"uwb_outage": 10.0, "uwb_outliers": 3.0,
                                          "board_reset": 2.0, "link_loss": 5.0}[kind]))
    return tuple(out)


def run(args: argparse.Namespace) -> dict[str, Any]:
    # about 12 s of robot time a cell (0.5 m at 0.05 m/s, its turns, the timing law's stops)
    side = max(1.5, 0.5 * (math.ceil(math.sqrt(args.minutes * 60.0 / 12.0)) + 1))
    scenario = {"name": "soak", "room": {"width_m": side, "height_m": side, "cell_m": 0.5},
                "sources": [{"x": side / 3, "y": side / 2, "strength": 0.3}], "trigger": 0.15,
                "second_pass": False}
    faults = _faults(args.minutes * 60.0)
    samples: list[tuple[float, float]] = []
    driving: list[float] = []

    def on_state(state: MissionState) -> None:
        samples.append((state.t_s, _rss_mib()))
        if state.phase.value in ("drive", "second_pass"):
            driving.append(samples[-1][1])

    def factory(s: Any, pose0: Any, rng: Any) -> Any:
        robot = sim_robot(s, pose0, rng)
        robot.faults = faults
        return robot

    with tempfile.TemporaryDirectory() as folder:
        mission = Mission(scenario, folder, seed=0, robot_factory=factory,
                          on_state=on_state, state_period_s=10.0)
        report = mission.run().data
    t0 = samples[0][0]
    first = next(rss for t, rss in samples if t - t0 >= 60.0)
    end, peak = samples[-1][1], max(rss for _, rss in samples)
    progress("soak", f"{len(samples)} samples over {samples[-1][0] - t0:.0f} s of robot time")
    row = [f"{side:g} x {side:g} m", len(faults), report["duration_s"] / 60.0, report["outcome"],
           f"{report['coverage']['cells_visited']}/{report['coverage']['cells_required']}",
           report["verdict"]["status"], first, driving[-1], end, peak]
    print(table(["room", "faults", "robot min", "outcome", "cells", "verdict", "RSS 1 min MiB",
                 "RSS drive end MiB", "RSS end MiB", "RSS peak MiB"], [row]))
    return {"suite": "soak", "room_m": side, "faults": [vars(f) for f in faults],
            "duration_s": report["duration_s"], "outcome": report["outcome"],
            "coverage": report["coverage"], "verdict": report["verdict"]["status"],
            "incidents": report["incidents"], "rss_mib": {"first_minute": first,
                                                          "end_of_driving": driving[-1],
                                                          "end": end, "peak": peak},
            "rss_samples": samples}
