"""control: the closed-loop experiment of section 5.3 (eq. 5.1 error, Tables 5.7-5.9), 20 seeds.

The thesis room (4 x 4 m, 0.67 m spacing, 25 waypoints, start [0.67, 0.67, pi/2]); the optimal tour
from ``covplan.solve(load_instance("thesis-5x5"), method="exact")``; the thesis spline (eq. 4.22)
driven at 0.05 m/s on ``hwio.SimRobot``; eq. 5.1 (``localize.path_error``) over the 240 spline
samples against the true driven path. Pose sources: ``pozyx`` is the thesis simulation (raw fixes
with the eq. 3.8-3.10 error, exact heading), ``pozyx-debiased`` subtracts the known mean error,
``ekf`` fuses step-count odometry with the debiased fixes (``localize.Ekf``, its chi-square gate)
and uses no true heading; ``ekf+gate`` puts the median gate of Figure 4.1 in front of it
(``localize.MedianGate(window=5, threshold=0.3)``: our numbers, the thesis gives none), as the
localize suite does. The ``odometry`` column says whether the simulated robot has systematic
odometry errors (0.5 % larger right wheel, true b 0.26 m instead of 0.255 m, 1 % slip).
"""

from __future__ import annotations

import argparse
import math
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import covplan
from benchmarks.common import progress, pyplot, table, tracked
from hwio import SimRobot
from hwio.sim import SimParams
from localize import EkfPose, MedianGate, path_error
from localize.ekf import THESIS_UWB_BIAS
from localize.metrics import point_to_polyline_sq
from trajopt import THESIS_SPEED_MPS, thesis_spline
from trajopt.control import (
    Controller,
    KanayamaTracker,
    PointFollower,
    PoseSource,
    PozyxPose,
    PurePursuit,
    Reference,
    SegmentFollower,
    run_closed_loop,
)

START = (0.67, 0.67, math.pi / 2)
SPACING_M = 0.67
THESIS_SIM = {"point-following": 0.1970, "segment-following": 0.7231}
ODOMETRY_ERRORS = SimParams(right_diameter_scale=1.005, true_track_width_m=0.26, slip_std=0.01)
KEEP_EVERY = 2  # store every 2nd logged pose (12.5 Hz at the 25 Hz control rate)


@dataclass(frozen=True)
class Case:
    """One table row: a controller, a pose source and a robot."""

    controller: type[Controller]
    pose_source: str
    odometry_errors: bool = False

    def source(self) -> PoseSource:
        if self.pose_source == "ekf":
            return EkfPose()
        if self.pose_source == "ekf+gate":
            return EkfPose(gate=MedianGate(window=5, threshold=0.3))
        return PozyxPose(THESIS_UWB_BIAS if self.pose_source == "pozyx-debiased" else (0.0, 0.0))


CASES = [
    Case(PointFollower, "pozyx"),
    Case(SegmentFollower, "pozyx"),
    Case(PointFollower, "pozyx-debiased"),
    Case(SegmentFollower, "pozyx-debiased"),
    Case(KanayamaTracker, "pozyx-debiased"),
    Case(PurePursuit, "pozyx-debiased"),
    Case(KanayamaTracker, "ekf"),
    Case(PurePursuit, "ekf"),
    Case(KanayamaTracker, "ekf", odometry_errors=True),
    Case(PurePursuit, "ekf", odometry_errors=True),
    Case(KanayamaTracker, "ekf+gate"),
    Case(KanayamaTracker, "ekf+gate", odometry_errors=True),
]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=int, default=20, help="seeds per row (default 20)")
    parser.add_argument("--plot", type=Path, help="draw reference vs driven path and the error")


def tour_waypoints() -> np.ndarray:
    """The exact solver's optimal tour of the 5x5 room in metres.

    The solver returns a row snake (first move along x); the thesis start heading pi/2 and its
    final headings (Figures 5.12, 5.14) show it drove the column snake, the same walk mirrored
    across the diagonal, equally optimal. The path is mirrored when it starts along x.
    """
    result = covplan.solve(covplan.load_instance("thesis-5x5"), method="exact")
    cells = np.asarray(result.path)
    if cells[1, 0] == cells[0, 0]:  # same row: the first move is along x
        cells = cells[:, ::-1]
    return SPACING_M * (cells[:, ::-1] + 1.0)  # (row, col) -> (x, y) = 0.67 (col + 1, row + 1)


def thesis_tour() -> tuple[np.ndarray, Reference]:
    """The thesis spline's samples over the optimal 5x5 tour and the reference that drives it at
    the thesis speed (eq. 5.1 compares a driven path with the samples)."""
    spline = thesis_spline(tour_waypoints())
    return spline.samples, Reference.from_path(spline.path(ds=0.005), speed=THESIS_SPEED_MPS)


def _run(case: Case, seed: int, ref: Reference, samples: np.ndarray) -> dict[str, Any]:
    params = ODOMETRY_ERRORS if case.odometry_errors else SimParams()
    robot = SimRobot(params, start=START, seed=seed)
    res = run_closed_loop(robot, case.controller(), ref, case.source(), pose0=START)
    driven = np.round(res.driven[::KEEP_EVERY], 4)
    if len(res.driven) % KEEP_EVERY != 1:  # keep the last pose
        driven = np.vstack([driven, np.round(res.driven[-1], 4)])
    return {
        "controller": case.controller.name,
        "seed": seed,
        "pose_source": case.pose_source,
        "odometry_errors": case.odometry_errors,
        "finished": res.finished,
        "duration_s": res.duration_s,
        "error": path_error(samples, driven),
        "reference": samples.tolist(),
        "driven": driven.tolist(),
    }


def _summary(case: Case, runs: list[dict[str, Any]]) -> dict[str, Any]:
    errors = [r["error"] for r in runs]
    return {
        "controller": case.controller.name,
        "pose_source": case.pose_source,
        "odometry_errors": case.odometry_errors,
        "thesis_sim": THESIS_SIM.get(case.controller.name) if case.pose_source == "pozyx" else None,
        "error_median": statistics.median(errors),
        "error_min": min(errors),
        "error_max": max(errors),
        "duration_median_s": statistics.median(r["duration_s"] for r in runs),
        "finished": sum(r["finished"] for r in runs),
        "seeds": len(runs),
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    if args.seeds < 1:
        raise SystemExit(f"--seeds must be >= 1, got {args.seeds}")
    samples, ref = thesis_tour()
    if args.plot is not None and pyplot() is None:  # pyplot() printed why
        args.plot = None
    runs, summaries = [], []
    for k, case in enumerate(CASES, start=1):
        label = (f"row {k}/{len(CASES)} {case.controller.name}, {case.pose_source}"
                 + (", odometry errors" if case.odometry_errors else ""))
        rows = [_run(case, seed, ref, samples)
                for seed in tracked("control", f"{label}: seed", range(args.seeds))]
        runs += rows
        summaries.append(_summary(case, rows))
        progress("control", f"{label}: median error {summaries[-1]['error_median']:.4f} m^2")
    print(
        f"thesis room tour: {len(samples)} spline samples, {ref.length:.2f} m, reference "
        f"{ref.duration:.1f} s at {THESIS_SPEED_MPS} m/s; eq. 5.1 error (m^2) over {args.seeds} "
        "seeds"
    )
    print(table(
        ["controller", "pose", "odo errors", "thesis sim", "median", "min", "max",
         "tour s (median)", "finished"],
        [[s["controller"], s["pose_source"], "yes" if s["odometry_errors"] else "no",
          s["thesis_sim"], s["error_median"], s["error_min"], s["error_max"],
          s["duration_median_s"], f"{s['finished']}/{s['seeds']}"] for s in summaries],
    ))
    if args.plot is not None:
        _plot(args.plot, runs)
    return {
        "suite": "control",
        "speed_mps": THESIS_SPEED_MPS,
        "start": list(START),
        "waypoints": tour_waypoints().tolist(),
        "summary": summaries,
        "runs": runs,
    }


def _plot(folder: Path, runs: list[dict[str, Any]]) -> None:
    """Reference against driven path (like Figures 5.12 and 5.14) and the error along the path,
    for seed 0 of every row."""
    plt = pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    for r in (r for r in runs if r["seed"] == 0):
        ref, drv = np.array(r["reference"]), np.array(r["driven"])
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 5))
        ax1.plot(ref[:, 0], ref[:, 1], "k.", ms=3, label="spline samples")
        ax1.plot(drv[:, 0], drv[:, 1], "r-", lw=1, label="driven (true)")
        ax1.set(aspect="equal", xlabel="x (m)", ylabel="y (m)",
                title=f"{r['controller']}, {r['pose_source']}")
        ax1.legend(loc="lower right")
        dist = np.sqrt(point_to_polyline_sq(ref, drv))
        ax2.plot(np.arange(1, len(dist) + 1), 1000 * dist)
        ax2.set(xlabel="spline sample", ylabel="distance to driven path (mm)",
                title=f"eq. 5.1 error {r['error']:.4f} m^2")
        name = f"{r['controller']}_{r['pose_source']}{'_odo' if r['odometry_errors'] else ''}"
        fig.tight_layout()
        fig.savefig(folder / f"{name}.png", dpi=110)
        plt.close(fig)
    print(f"plots written to {folder}")
