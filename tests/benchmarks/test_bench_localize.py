"""The localize benchmark's stored runs: issue 7's keys, and the figures re-compute from them."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

import localize
from benchmarks import localize as suite


def test_stored_runs_recompute_the_table():
    _, figures, stored = suite.monte_carlo(runs=1, store_runs=2)
    assert [(r["scenario"], r["seed"]) for r in stored] == [(sc, 0) for sc in suite.SCENARIOS]
    for run in stored:
        assert {"seed", "truth", "uwb", "ekf", "ekf_cov"} <= set(run)
        truth, ekf = np.array(run["truth"]), np.array(run["ekf"])
        cov = np.array(run["ekf_cov"]).reshape(-1, 3, 3)
        assert truth.shape == ekf.shape and truth[:, 0] == pytest.approx(ekf[:, 0])
        assert np.array(run["uwb"]).shape[1] == 3 and len(cov) == len(ekf)
        row = figures[f"{run['scenario']} | {suite.STORED_FILTER}"]
        # Rounded to 6 decimals (covariances to 6 digits) in the JSON: agreement to ~1e-5.
        assert localize.rmse(ekf[:, 1:3], truth[:, 1:3]) == pytest.approx(row["rmse_m"], rel=1e-4)
        nees = localize.nees(ekf[:, 1:], truth[:, 1:], cov)
        assert nees.mean() == pytest.approx(row["mean_nees"], rel=1e-3)
    assert "all 1 runs of 'thesis noise', 'thesis noise + 5 % outliers'" in suite._mc_footer(
        stored, runs=1)


def test_footer_names_a_sample():
    stored = [{"scenario": "thesis noise", "seed": s} for s in range(3)]
    text = suite._mc_footer(stored, runs=50)
    assert "'thesis noise' seeds 0-2 (--store-runs 3): a sample" in text
    assert suite._mc_footer([], runs=50) == "JSON 'runs': no Monte Carlo run (--store-runs 0)."


def test_store_runs_option():
    parser = argparse.ArgumentParser()
    suite.add_arguments(parser)
    assert parser.parse_args([]).store_runs == suite.DEFAULT_STORE_RUNS
    assert parser.parse_args(["--store-runs", "50"]).store_runs == 50
    with pytest.raises(argparse.ArgumentTypeError, match="--store-runs must be >= 0, got -1"):
        suite._count("-1")
