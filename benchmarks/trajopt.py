"""trajopt: drive time, solve time and limits of each trajectory method on the thesis tours.

Cases: the thesis room (4 x 4 m, 5x5 waypoints 0.67 m apart, exact tour) and the thesis 8x8 grids
A, B, C (exact tours from covplan) laid over the same 4 x 4 m room (cells 0.5 m). Methods:

- ``thesis-0.05``: the thesis spline driven at the thesis speed, 0.05 m/s (with the wheel limits);
- ``spline-topp``: the thesis spline, time-parametrised at the robot's limits;
- ``qp-topp``: the route smoothed in its corridor by OSQP, then time-parametrised;
- ``casadi``: the minimum-time unicycle trajectory (IPOPT), checked by integrating its controls.

Each row carries its solver's own status (IPOPT's return status, OSQP's status of every corridor
QP, ``direct`` for the time parametrisation, which has no iterations). A solve that did not
converge is reported under ``METHOD [STATUS]``, a failed one as ``METHOD [failed: ...]`` with no
figures, never under the method's name. ``drift`` columns: how far each trajectory's heading and
position stray from the integral of its own ``w`` and ``v`` (:meth:`trajopt.Trajectory.drift`).

A second table times the QP alone on 1000-point paths (windows along the 8x8A tour, new data each
run): OSQP called directly on a problem built once and updated, OSQP built and solved from cold,
and the same QP through cvxpy (whose overhead is its total minus OSQP's own solve time).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

import trajopt
from benchmarks.common import progress, pyplot, table, timed

TOLERANCE_M = 0.05
QP_SPACING_M = 0.0325
ROOM_M = 4.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=5, help="timed repetitions (default 5)")
    parser.add_argument("--cases", nargs="*", default=None,
                        help="subset of: thesis-5x5 thesis-8x8A thesis-8x8B thesis-8x8C")
    parser.add_argument("--plot", default=None, help="folder for one PNG per case and method")


def _cases(names: list[str] | None) -> list[tuple[str, Any, np.ndarray]]:
    import covplan

    out = []
    for name in names or ["thesis-5x5", "thesis-8x8A", "thesis-8x8B", "thesis-8x8C"]:
        problem = covplan.load_instance(name)
        path = covplan.solve(problem, method="exact", time_limit=30.0, seed=0).path
        if name == "thesis-5x5":
            grid = covplan.Grid.from_room(width=ROOM_M, height=ROOM_M, dx=0.67, dy=0.67)
        else:
            d = ROOM_M / problem.grid.shape[1]
            grid = covplan.Grid(problem.grid.free, dx=d, dy=d, origin=(d / 2, d / 2))
        out.append((name, grid, np.asarray(grid.to_world(path), dtype=float)))
    return out


CONVERGED = {"direct", "solved", "Solve_Succeeded"}


def _qp_topp(waypoints, grid, limits) -> tuple[trajopt.Trajectory, str]:
    route = trajopt.smooth_route(waypoints, grid, tolerance=TOLERANCE_M)
    worst = max((q.box_violation for q in route.solutions), default=0.0)
    status = route.status
    return trajopt.time_parametrize(route.path, limits), (
        f"{status}" if status != "solved" else f"solved ({len(route.solutions)} QP, "
        f"box violation {worst:.1e} m)")


def _casadi(waypoints, grid, limits) -> tuple[trajopt.Trajectory, str]:
    res = trajopt.optimal_trajectory(waypoints, TOLERANCE_M, limits, grid)
    return res.trajectory, res.status


def _methods(grid, waypoints, limits):
    """name -> () -> (trajectory, the solver's own status)."""
    thesis = trajopt.Limits(v_max=trajopt.THESIS_SPEED_MPS)
    return {
        "thesis-0.05": lambda: (trajopt.time_parametrize(
            trajopt.thesis_spline(waypoints, grid=grid).path(), thesis), "direct"),
        "spline-topp": lambda: (trajopt.time_parametrize(
            trajopt.thesis_spline(waypoints, grid=grid).path(), limits), "direct"),
        "qp-topp": lambda: _qp_topp(waypoints, grid, limits),
        "casadi": lambda: _casadi(waypoints, grid, limits),
    }


def _label(method: str, status: str) -> str:
    """The method's name only for a converged solve."""
    return method if status.split(" ")[0] in CONVERGED else f"{method} [{status}]"


def _measure(case, method, grid, waypoints, traj, times, limits) -> dict[str, Any]:
    s = traj.sample(100.0)
    knots = traj.knots
    xs, ys = np.concatenate([s.x, knots.x]), np.concatenate([s.y, knots.y])
    closest = np.hypot(xs[None, :] - waypoints[:, :1], ys[None, :] - waypoints[:, 1:]).min(axis=1)
    peak = max(np.abs(np.concatenate(traj.wheel_speeds())).max(),
               np.abs(np.concatenate(traj.wheel_speeds(s.t))).max())
    accel = np.abs(np.concatenate(traj.wheel_accelerations())).max()
    on_free = trajopt.on_free_cells(grid, np.column_stack([xs, ys]))
    drift = traj.drift()
    return {
        "case": case,
        "method": method,
        "heading_drift_rad": drift.heading_rad,
        "position_drift_m": drift.position_m,
        "waypoints": waypoints.tolist(),
        "tolerance_m": TOLERANCE_M,
        "track_width_m": limits.track_width,
        "wheel_speed_max": limits.wheel_speed,
        "wheel_accel_max": limits.wheel_accel,
        "duration_s": traj.duration,
        "solve_time_s": times,
        "peak_wheel_speed": float(peak),
        "peak_wheel_accel": float(accel),
        "closest_approach_m": closest.tolist(),
        "fraction_over_free_cells": float(on_free.mean()),
        "turns_in_place": len(traj.spins),
        "samples": {k: np.round(getattr(s, k), 6).tolist()
                    for k in ("t", "x", "y", "theta", "v", "w")},
    }


def _stats(values) -> dict[str, float]:
    return {"median": float(np.median(values)), "min": float(np.min(values)),
            "max": float(np.max(values))}


def _windows(repeats: int, n: int = 1000):
    """``repeats + 1`` different n-point corridor problems: windows along the 8x8A tour."""
    import covplan

    problem = covplan.load_instance("thesis-8x8A")
    path = covplan.solve(problem, method="exact", time_limit=30.0, seed=0).path
    grid = covplan.Grid(problem.grid.free, dx=0.5, dy=0.5, origin=(0.25, 0.25))
    route = np.asarray(grid.to_world(path), dtype=float)
    full = trajopt.corridor_points(route, grid, ds=QP_SPACING_M, tolerance=TOLERANCE_M)
    out = []
    for k in range(0, 5 * (repeats + 1), 5):  # neighbouring windows: the re-solve use case
        pts, boxes = full.points[k : k + n], full.boxes[k : k + n].copy()
        boxes[[0, -1]] = np.column_stack([pts[[0, -1], 0]] * 2 + [pts[[0, -1], 1]] * 2)
        out.append((pts, boxes))
    return out


def _clock(fn, problems) -> tuple[list, list[float]]:
    results, times = [], []
    for pts, boxes in problems:
        t0 = time.perf_counter()
        results.append(fn(pts, boxes))
        times.append(time.perf_counter() - t0)
    return results, times


def _qp_timing(repeats: int, n: int = 1000) -> dict[str, Any]:
    """n-point corridor QPs, a new problem each run (the first run is a warm-up, not counted)."""
    problems = _windows(repeats, n)
    smoother = trajopt.CorridorSmoother(n, spacing=QP_SPACING_M)
    direct, updated = _clock(smoother.solve, problems)
    _, cold = _clock(lambda p, b: trajopt.smooth_path(p, b, spacing=QP_SPACING_M), problems)
    via_cvxpy, _ = _clock(lambda p, b: trajopt.smooth_path_cvxpy(p, b, spacing=QP_SPACING_M),
                          problems)
    total = [r[1]["total_s"] for r in via_cvxpy[1:]]
    solver = [r[1]["solver_s"] for r in via_cvxpy[1:]]
    diff = max(float(np.abs(a.points - b[0].points).max())
               for a, b in zip(direct, via_cvxpy, strict=True))
    return {
        "points": n,
        "osqp_direct_update_solve_s": _stats(updated[1:]),
        "osqp_direct_build_and_solve_s": _stats(cold[1:]),
        "cvxpy_total_s": _stats(total),
        "cvxpy_osqp_solve_s": _stats(solver),
        "cvxpy_overhead_s": _stats([a - b for a, b in zip(total, solver, strict=True)]),
        "max_difference_osqp_vs_cvxpy_m": diff,
        # the solver's own word and its solution's distance outside the boxes (nothing clipped)
        "osqp_statuses": sorted({z.status for z in direct}),
        "cvxpy_statuses": sorted({r[0].status for r in via_cvxpy}),
        "max_box_violation_m": max(z.box_violation for z in direct),
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    limits = trajopt.Limits()
    reports, rows = [], []
    if args.plot and pyplot() is None:  # pyplot() printed why
        args.plot = None
    for case, grid, waypoints in _cases(args.cases):
        for method, fn in _methods(grid, waypoints, limits).items():
            progress("trajopt", f"{case} {method} ...", transient=True)
            try:
                (traj, status), times = timed(fn, repeats=args.repeats)
            except trajopt.TrajoptError as error:
                progress("trajopt", f"{case} {method}: failed ({error})")
                reports.append({"case": case, "method": method, "label": f"{method} [failed]",
                                "status": f"failed: {error}"})
                rows.append([case, f"{method} [failed: {type(error).__name__}]", len(waypoints),
                             *["-"] * 10])
                continue
            progress("trajopt", f"{case} {method}: {times['median']:.3g} s ({status})")
            rep = _measure(case, method, grid, waypoints, traj, times, limits)
            rep["status"], rep["label"] = status, _label(method, status)
            reports.append(rep)
            rows.append([case, rep["label"], len(waypoints), rep["duration_s"], times["median"],
                         times["min"], times["max"],
                         f"{rep['peak_wheel_speed']:.4f}/{rep['wheel_speed_max']:.2f}",
                         max(rep["closest_approach_m"]), rep["fraction_over_free_cells"],
                         rep["turns_in_place"], f"{rep['heading_drift_rad']:.1e}",
                         f"{rep['position_drift_m']:.1e}"])
            if args.plot:
                _save_plot(args.plot, case, method, traj, grid, waypoints)
    print(table(["case", "method", "wps", "drive s", "solve med s", "min", "max",
                 "peak wheel/limit", "worst approach m", "over free", "spins",
                 "drift rad", "drift m"], rows))
    print("status: " + "; ".join(f"{r['case']} {r['method']}: {r['status']}" for r in reports))
    progress("trajopt", f"QP timing, {args.repeats} repeats ...")
    qp = _qp_timing(args.repeats)
    print()
    print(table(
        ["QP, 1000 points, new data each run", "median s", "min s", "max s"],
        [["OSQP direct: update + solve", *qp["osqp_direct_update_solve_s"].values()],
         ["OSQP direct: build + solve", *qp["osqp_direct_build_and_solve_s"].values()],
         ["cvxpy: total", *qp["cvxpy_total_s"].values()],
         ["cvxpy: OSQP's share", *qp["cvxpy_osqp_solve_s"].values()],
         ["cvxpy: overhead", *qp["cvxpy_overhead_s"].values()]]))
    print(f"QP status: OSQP {qp['osqp_statuses']}, cvxpy {qp['cvxpy_statuses']}; solution at most "
          f"{qp['max_box_violation_m']:.1e} m outside its boxes (not clipped)")
    return {"suite": "trajopt", "cases": reports, "qp_1000": qp}


def _save_plot(folder: str, case: str, method: str, traj, grid, waypoints) -> None:
    from pathlib import Path

    from trajopt.plotting import plot_trajectory

    plt = pyplot()

    Path(folder).mkdir(parents=True, exist_ok=True)
    ax = plot_trajectory(traj, grid=grid, waypoints=waypoints,
                         title=f"{case} {method}: {traj.duration:.1f} s")
    ax.figure.savefig(Path(folder) / f"{case}_{method}.png", dpi=120)
    plt.close(ax.figure)
