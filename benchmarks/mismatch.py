"""mismatch: localisation when the robot is not the filter's model (bias, noise, tails, wheels).

The closed loop of section 5.3 (benchmark ``control``: the exact solver's tour of the 5x5 thesis
room, the thesis spline at 0.05 m/s, the Kanayama tracker) on ``hwio.SimRobot`` whose Pozyx and
wheels differ from what the EKF assumes. Scenarios (``SimParams`` changed; the filter is not told):

* ``matched``: the simulator is the filter's model (thesis bias and R, exact wheels);
* ``bias``: the fixes' mean error 5 cm (in x) away from the thesis's (-0.074, -0.013) m;
* ``noise``: R four times eq. 3.10, plus 5 % non-line-of-sight outliers (0.5 m per axis);
* ``odometry``: 2 % random slip per step, wheels 1 % apart (left 0.5 % large, right 0.5 % small);
* ``all``: the four above at once (the issue's all-mismatch case);
* ``all + tails + turns``: also Student-t fix noise (4 degrees of freedom) and noise that grows
  with the turn rate (0.1 m per rad/s and axis), as the thesis saw on the real tag.

Pose sources: ``shipped`` is ``EkfPose()`` as the control benchmark uses it; ``robust`` is
``EkfPose.robust()`` (the mean error and the odometry's heading error as filter states, the mean
error and R calibrated during 20 s at the known start pose, a chi-square gate at 0.999);
``robust, no calibration`` is the same without the 20 s stand (bias prior 0.1 m). Per row, over
the seeds: eq. 5.1 (``localize.path_error``, median, min, max), the position RMSE of the estimate
against the true pose, and the NEES of the pose (3 dof) at every control period: its mean over
time of the run-averaged NEES, the share of periods inside the 95 % band of that average, and the
factor by which the reported covariance would have to be scaled for the mean to be 3 (above 1:
over-confident, inflate; below 1: conservative).
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import replace
from typing import Any

import numpy as np

import localize
from benchmarks.common import progress, table, tracked
from benchmarks.control import START, thesis_tour
from hwio import SimRobot
from hwio.sim import THESIS_UWB_BIAS_M, THESIS_UWB_COV_M2, SimParams
from localize import EkfPose
from trajopt import THESIS_SPEED_MPS
from trajopt.control import KanayamaTracker, Reference, run_closed_loop

GOAL = 0.02
"""The issue's target for eq. 5.1 of the robust filter in the all-mismatch case."""
_BIAS = (THESIS_UWB_BIAS_M[0] + 0.05, THESIS_UWB_BIAS_M[1])
(_XX, _XY), (_YX, _YY) = THESIS_UWB_COV_M2
_R4 = ((4.0 * _XX, 4.0 * _XY), (4.0 * _YX, 4.0 * _YY))


def _all(base: SimParams) -> SimParams:
    return replace(base, uwb_bias_m=_BIAS, uwb_cov_m2=_R4, uwb_outlier_prob=0.05, slip_std=0.02,
                   left_diameter_scale=1.005, right_diameter_scale=0.995)


SCENARIOS: dict[str, SimParams] = {
    "matched": SimParams(),
    "bias": SimParams(uwb_bias_m=_BIAS),
    "noise": SimParams(uwb_cov_m2=_R4, uwb_outlier_prob=0.05),
    "odometry": SimParams(slip_std=0.02, left_diameter_scale=1.005, right_diameter_scale=0.995),
    "all": _all(SimParams()),
    "all + tails + turns": _all(SimParams(uwb_noise_dof=4.0, uwb_turn_noise=0.1)),
}
SOURCES = {
    "shipped": lambda: EkfPose(record=True),
    "robust": lambda: EkfPose.robust(record=True),
    "robust, no calibration": lambda: EkfPose.robust(calibrate_s=0.0, record=True),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=int, default=20, help="seeds per row (default 20)")
    parser.add_argument("--scenarios", nargs="*", choices=list(SCENARIOS), default=list(SCENARIOS),
                        help="scenarios to run (default all)")


def _run(params: SimParams, source: str, seed: int, ref: Reference, samples: np.ndarray
         ) -> dict[str, Any]:
    pose = SOURCES[source]()
    robot = SimRobot(params, start=START, seed=seed)
    res = run_closed_loop(robot, KanayamaTracker(), ref, pose, pose0=START)
    assert res.true_pose is not None, "SimRobot reports its true pose"
    cal = pose.calibration
    return {
        "seed": seed,
        "finished": res.finished,
        "error": localize.path_error(samples, res.driven),
        "rmse_m": localize.rmse(res.estimate[:, :2], res.true_pose[:, :2]),
        "nees": localize.nees(res.estimate, res.true_pose, np.array(pose.covariances)),
        "bias_estimate": pose.ekf.uwb_bias.tolist(),
        "wheel_ratio_estimate": pose.ekf.wheel_ratio,
        "calibrated_bias": None if cal is None else list(cal.bias),
    }


def _summary(scenario: str, source: str, runs: list[dict[str, Any]]) -> dict[str, Any]:
    errors = [r["error"] for r in runs]
    length = min(len(r["nees"]) for r in runs)  # runs end a few periods apart
    per_t = np.mean([r["nees"][:length] for r in runs], axis=0)
    lo, hi = localize.chi2_band(3, len(runs))
    return {
        "scenario": scenario,
        "source": source,
        "error_median": statistics.median(errors),
        "error_min": min(errors),
        "error_max": max(errors),
        "errors": errors,
        "finished": sum(r["finished"] for r in runs),
        "seeds": len(runs),
        "rmse_m": float(np.mean([r["rmse_m"] for r in runs])),
        "mean_nees": float(per_t.mean()),
        "nees_band_95": [lo, hi],
        "nees_in_band": float(np.mean((per_t >= lo) & (per_t <= hi))),
        "covariance_scale_needed": float(per_t.mean() / 3.0),
        "bias_estimates": [r["bias_estimate"] for r in runs],
        "wheel_ratio_estimates": [r["wheel_ratio_estimate"] for r in runs],
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    if args.seeds < 1:
        raise SystemExit(f"--seeds must be >= 1, got {args.seeds}")
    samples, ref = thesis_tour()
    summaries = []
    for scenario in args.scenarios:
        for source in SOURCES:
            label = f"{scenario}, {source}"
            runs = [_run(SCENARIOS[scenario], source, seed, ref, samples)
                    for seed in tracked("mismatch", f"{label}: seed", range(args.seeds))]
            summaries.append(_summary(scenario, source, runs))
            progress("mismatch", f"{label}: median eq. 5.1 {summaries[-1]['error_median']:.4f}")
    lo, hi = localize.chi2_band(3, args.seeds)
    print(f"Kanayama tracker on the thesis tour, eq. 5.1 (m^2) and localisation over {args.seeds} "
          f"seeds; NEES 3 dof, 95 % band of the {args.seeds}-run mean [{lo:.2f}, {hi:.2f}]")
    print(table(
        ["scenario", "pose source", "eq. 5.1 median", "min", "max", "RMSE m", "mean NEES",
         "NEES in band", "cov. scale", "finished"],
        [[s["scenario"], s["source"], s["error_median"], s["error_min"], s["error_max"],
          s["rmse_m"], s["mean_nees"], s["nees_in_band"], s["covariance_scale_needed"],
          f"{s['finished']}/{s['seeds']}"] for s in summaries],
    ))
    goal = [s for s in summaries if s["scenario"] == "all" and s["source"] == "robust"]
    if goal:
        verdict = "met" if goal[0]["error_median"] <= GOAL else "MISSED"
        print(f"goal eq. 5.1 <= {GOAL} for the robust EKF in the all-mismatch case: {verdict} "
              f"(median {goal[0]['error_median']:.4f}, max {goal[0]['error_max']:.4f})")
    return {"suite": "mismatch", "speed_mps": THESIS_SPEED_MPS, "start": list(START),
            "goal_eq_5_1": GOAL, "summary": summaries}
