"""The trajopt benchmark's JSON report holds what the issue promises, and its figures agree."""

from __future__ import annotations

import argparse

import numpy as np

import trajopt
from benchmarks import trajopt as suite


def test_report_schema_and_consistency(capsys):
    args = argparse.Namespace(repeats=1, cases=["thesis-5x5"], plot=None)
    report = suite.run(args)
    assert "casadi" in capsys.readouterr().out
    methods = {c["method"] for c in report["cases"]}
    assert methods == {"thesis-0.05", "spline-topp", "qp-topp", "casadi"}
    statuses = {c["method"]: c["status"] for c in report["cases"]}
    assert statuses["casadi"] == "Solve_Succeeded" and statuses["qp-topp"].startswith("solved")
    for case in report["cases"]:
        assert case["label"] == case["method"]  # converged, so under its own name
        assert case["heading_drift_rad"] < 0.01 and case["position_drift_m"] < 0.002
        for key in ("case", "method", "waypoints", "tolerance_m", "track_width_m",
                    "wheel_speed_max", "duration_s"):
            assert key in case
        assert set(case["solve_time_s"]) == {"median", "min", "max"}
        samples = case["samples"]
        lengths = {len(samples[k]) for k in ("t", "x", "y", "theta", "v", "w")}
        assert len(lengths) == 1
        t = np.array(samples["t"])
        assert np.allclose(np.diff(t)[:-1], 0.01) and abs(t[-1] - case["duration_s"]) < 1e-6
        assert case["peak_wheel_speed"] <= case["wheel_speed_max"] * (1 + 1e-6)
        assert max(case["closest_approach_m"]) <= case["tolerance_m"] + 1e-9
        assert len(case["closest_approach_m"]) == len(case["waypoints"]) == 25
    qp = report["qp_1000"]
    assert qp["osqp_statuses"] == ["solved"] and qp["cvxpy_statuses"] == ["optimal"]
    assert qp["max_box_violation_m"] < 1e-5 and qp["max_difference_osqp_vs_cvxpy_m"] < 1e-3


def test_unconverged_and_failed_solves_are_reported_as_such(monkeypatch, capsys):
    def stalled(waypoints, grid, limits):
        res = trajopt.optimal_trajectory(waypoints, suite.TOLERANCE_M, limits, grid, max_iter=1)
        return res.trajectory, res.status

    def broken(waypoints, grid, limits):
        raise trajopt.InfeasibleError("OSQP ended with status 'primal infeasible'")

    monkeypatch.setattr(suite, "_casadi", stalled)
    monkeypatch.setattr(suite, "_qp_topp", broken)
    report = suite.run(argparse.Namespace(repeats=1, cases=["thesis-5x5"], plot=None))
    rows = {c["method"]: c for c in report["cases"]}
    assert rows["casadi"]["label"].startswith("casadi [") and rows["casadi"]["status"] != (
        "Solve_Succeeded")
    assert rows["qp-topp"]["status"].startswith("failed: ") and "duration_s" not in rows["qp-topp"]
    out = capsys.readouterr().out
    assert "qp-topp [failed: InfeasibleError]" in out and rows["casadi"]["label"] in out
