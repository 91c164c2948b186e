"""The trajopt benchmark's JSON report holds what the issue promises, and its figures agree."""

from __future__ import annotations

import argparse

import numpy as np

from benchmarks import trajopt as suite


def test_report_schema_and_consistency(capsys):
    args = argparse.Namespace(repeats=1, cases=["thesis-5x5"], plot=None)
    report = suite.run(args)
    assert "casadi" in capsys.readouterr().out
    methods = {c["method"] for c in report["cases"]}
    assert methods == {"thesis-0.05", "spline-topp", "qp-topp", "casadi"}
    for case in report["cases"]:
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
    assert qp["inside_boxes"] and qp["max_difference_osqp_vs_cvxpy_m"] < 1e-3
