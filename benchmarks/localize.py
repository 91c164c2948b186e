"""localize: EKF consistency, accuracy vs raw UWB, filterpy agreement and speed, laser ground truth.

Simulated runs of the thesis room tour on ``hwio.SimRobot`` (stepper odometry with slip, Pozyx fixes
with the eq. 3.8-3.10 error model and optional outliers, anchor ranges of Table 5.11), filtered by
``localize.Ekf`` in several configurations; the laser circle finder on simulated URG-04LX scans; the
thesis controllers closed around the EKF in real-room conditions (eq. 5.1 next to Table 5.14).

The JSON's ``runs`` (issue 7) hold runs in full, ``{"scenario", "seed", "truth", "uwb", "ekf",
"ekf_cov"}``: every closed-loop run, and the first ``--store-runs`` Monte Carlo runs.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

import localize
from benchmarks.common import missing, progress, pyplot, table, timed, tracked
from hwio import SimRobot
from hwio.sim import SimParams

PERIOD_S = 0.1  # filter period = the Pozyx fix period of the simulator (10 Hz)
WHEEL_MPS = 0.05  # thesis cruise speed (Tables 5.7, 5.12); spins use the same wheel speed
SLIP = 0.1  # relative slip per motor step, random odometry error
SIGMA_N = 1e-4  # the simulator has no sideways slip; a token normal-velocity noise
P0_SIGMA = 0.02
P0 = np.diag([P0_SIGMA**2] * 3)
START = np.array([0.67, 0.67, math.pi / 2])
THESIS_REAL = {"point-following": 0.4245, "segment-following": 0.7658}
#: Monte Carlo scenarios: name -> probability of a UWB outlier per fix.
SCENARIOS = {"thesis noise": 0.0, "thesis noise + 5 % outliers": 0.05}
STORED_FILTER = "EKF, gates + calibrated"  # the filter whose Monte Carlo runs go to the JSON
#: Monte Carlo runs written in full by default. In the indented JSON a Monte Carlo run is ~1.3 MB
#: (3536 steps) and a closed-loop run ~2.9 MB (~8500 control periods); the 2 x 5 closed-loop runs,
#: from which every closed-loop figure re-computes, take ~28.6 MB, so one Monte Carlo run (the one
#: --plot draws) keeps the default file under 30 MB (29.9 MB). All 50 of a scenario add ~65 MB.
DEFAULT_STORE_RUNS = 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=50, help="Monte Carlo runs (default 50)")
    parser.add_argument("--scans", type=int, default=200, help="simulated laser scans")
    parser.add_argument("--loop-runs", type=int, default=5, help="closed-loop runs per controller")
    parser.add_argument("--plot", type=Path, help="draw odometry, UWB, EKF and truth here")
    parser.add_argument(
        "--store-runs", type=_count, default=DEFAULT_STORE_RUNS, metavar="N",
        help=f"Monte Carlo runs of '{STORED_FILTER}' written to the JSON in full (truth, raw UWB, "
             "EKF and covariance every step): the first N in the order they run, seeds 0.. of "
             "the first scenario, then the second; the closed-loop runs are always written "
             f"(default {DEFAULT_STORE_RUNS})")


def _count(text: str) -> int:
    n = int(text)
    if n < 0:
        raise argparse.ArgumentTypeError(f"--store-runs must be >= 0, got {n}")
    return n


def waypoints() -> np.ndarray:
    """The 25 waypoints of the thesis room (Table 5.10), a column snake leaving (0.67, 0.67) at
    heading pi/2 as the thesis start state does."""
    xs = 0.67 * np.arange(1, 6)
    cols = [[(x, y) for y in (xs if j % 2 == 0 else xs[::-1])] for j, x in enumerate(xs)]
    return np.array([p for col in cols for p in col])


def tour_script() -> list[tuple[float, float, float]]:
    """Open-loop wheel commands (left, right, seconds) that drive the snake: straight legs and
    quarter turns in place, every wheel at WHEEL_MPS so the odometry noise is stationary."""
    wp = waypoints()
    b = localize.THESIS_TRACK_WIDTH_M
    script: list[tuple[float, float, float]] = []
    heading = float(START[2])
    for a, c in zip(wp[:-1], wp[1:], strict=True):
        h = math.atan2(c[1] - a[1], c[0] - a[0])
        turn = float(localize.wrap_angle(h - heading))
        if abs(turn) > 1e-9:
            s = math.copysign(WHEEL_MPS, turn)
            script.append((-s, s, abs(turn) * b / 2 / WHEEL_MPS))
        script.append((WHEEL_MPS, WHEEL_MPS, float(np.hypot(*(c - a))) / WHEEL_MPS))
        heading = h
    return script


def simulate(seed: int, outliers: float) -> dict[str, Any]:
    """Drive the tour on SimRobot; log step counts, truth, raw fixes and ranges each period."""
    robot = SimRobot(SimParams(slip_std=SLIP, uwb_outlier_prob=outliers), start=START, seed=seed)
    log: dict[str, list[Any]] = {"t": [], "steps": [], "truth": [], "fix": [], "ranges": []}
    for left, right, seconds in tour_script():
        robot.set_wheel_speeds(left, right)
        for _ in range(round(seconds / PERIOD_S)):
            robot.sleep(PERIOD_S)
            odo = robot.read_odometry()
            fix = robot.read_uwb()
            log["t"].append(odo.t_s)
            log["steps"].append((odo.left_steps, odo.right_steps))
            log["truth"].append(robot.true_pose)
            log["fix"].append(None if fix is None else (fix.x, fix.y))
            log["ranges"].append([(r.anchor_id, r.range_m) for r in robot.read_ranges()])
    return {k: np.array(v) if k in ("t", "steps", "truth") else v for k, v in log.items()}


def ekf_config(**kw: Any) -> localize.EkfConfig:
    step = SimParams().step_m
    sigma_o = SLIP * math.sqrt(WHEEL_MPS * step / PERIOD_S)  # slip of ~3 steps a period
    return localize.EkfConfig(**{"sigma_o": sigma_o, "sigma_n": SIGMA_N, "model": "arc", **kw})


def run_filter(log: dict[str, Any], cfg: localize.EkfConfig, x0: np.ndarray, mode: str) -> dict:
    """Replay a log through the EKF. mode: "fix", "gated-fix" (median gate first), "range"."""
    geo = localize.WheelGeometry()
    ekf = localize.Ekf(x0, P0, cfg)
    gate = localize.MedianGate(window=5, threshold=0.3)
    anchors = localize.THESIS_ANCHORS
    last_t, last_steps = 0.0, np.zeros(2)
    est, cov, nis = [], [], []
    for t, steps, fix, ranges in zip(
        log["t"], log["steps"], log["fix"], log["ranges"], strict=True
    ):
        vl, vr = (steps - last_steps) * geo.metres_per_step / (t - last_t)
        ekf.predict_wheels(vl, vr, t - last_t)
        last_t, last_steps = t, steps
        if mode == "range":
            for anchor_id, r in ranges:
                if ekf.update_range(anchors[anchor_id], r, SimParams().range_std_m):
                    nis.append(ekf.nis)
        elif fix is not None and (mode == "fix" or gate(fix)):
            if ekf.update(fix):
                nis.append(ekf.nis)
        est.append(ekf.x[:3])
        cov.append(ekf.P[:3, :3])
    return {"est": np.array(est), "cov": np.array(cov), "nis": np.array(nis),
            "nis_dof": 1 if mode == "range" else 2}


def odometry_only(log: dict[str, Any]) -> np.ndarray:
    odo = localize.Odometry(START)
    odo.update(0.0, 0, 0)
    out = []
    for t, (sl, sr) in zip(log["t"], log["steps"], strict=True):
        odo.update(t, int(sl), int(sr))
        out.append(odo.pose.copy())
    return np.array(out)


def fixes_of(log: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Raw fixes and the true positions at their times."""
    idx = [k for k, f in enumerate(log["fix"]) if f is not None]
    return np.array([log["fix"][k] for k in idx]), log["truth"][idx, :2]


def multilateration_fixes(log: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    anchors = localize.THESIS_ANCHORS
    idx = [k for k, r in enumerate(log["ranges"]) if len(r) >= 3]
    pos = [
        localize.multilaterate([anchors[a] for a, _ in log["ranges"][k]],
                               [r for _, r in log["ranges"][k]]).position
        for k in idx
    ]
    return np.array(pos), log["truth"][idx, :2]


def monte_carlo(
    runs: int, store_runs: int
) -> tuple[list[list[Any]], dict[str, Any], list[dict[str, Any]]]:
    """The Monte Carlo table; the first ``store_runs`` runs of STORED_FILTER in full (JSON)."""
    rng = np.random.default_rng(2018)
    bias = localize.THESIS_UWB_BIAS
    filters = {
        "EKF, calibrated mean error": (ekf_config(uwb_bias=bias), "fix"),
        "EKF, gates + calibrated": (ekf_config(uwb_bias=bias, gate_probability=0.999), "gated-fix"),
        "EKF, gates + estimated bias": (
            ekf_config(estimate_bias=True, gate_probability=0.999), "gated-fix"),
        "EKF, median gate, as printed": (ekf_config(), "gated-fix"),
        "EKF, anchor ranges (tight)": (ekf_config(gate_probability=0.999), "range"),
    }
    acc: dict[tuple[str, str], list[float]] = {}
    nees_t: dict[tuple[str, str], list[np.ndarray]] = {}
    nis_all: dict[tuple[str, str], list[np.ndarray]] = {}
    nis_dof: dict[tuple[str, str], int] = {}
    json_runs: list[dict[str, Any]] = []
    for scenario, outliers in SCENARIOS.items():
        progress("localize", f"Monte Carlo '{scenario}': {runs} runs ...")
        for seed in tracked("localize", f"Monte Carlo '{scenario}' run", range(runs)):
            log = simulate(seed, outliers)
            truth = log["truth"]
            x0 = START + rng.multivariate_normal(np.zeros(3), P0)
            fx, ft = fixes_of(log)
            acc.setdefault((scenario, "raw UWB fix"), []).append(localize.rmse(fx, ft))
            mx, mt = multilateration_fixes(log)
            acc.setdefault((scenario, "multilateration"), []).append(localize.rmse(mx, mt))
            odo = odometry_only(log)
            acc.setdefault((scenario, "odometry only"), []).append(
                localize.rmse(odo[:, :2], truth[:, :2]))
            for name, (cfg, mode) in filters.items():
                out = run_filter(log, cfg, x0, mode)
                key = (scenario, name)
                acc.setdefault(key, []).append(localize.rmse(out["est"][:, :2], truth[:, :2]))
                nees_t.setdefault(key, []).append(localize.nees(out["est"], truth, out["cov"]))
                nis_all.setdefault(key, []).append(out["nis"])
                nis_dof[key] = out["nis_dof"]
                if name == STORED_FILTER and len(json_runs) < store_runs:
                    json_runs.append(_json_run(scenario, seed, log["t"], truth, log["fix"],
                                               out["est"], out["cov"]))
    rows, figures = [], {}
    for (scenario, name), values in acc.items():
        key = (scenario, name)
        row: dict[str, Any] = {"scenario": scenario, "estimator": name,
                               "rmse_m": float(np.mean(values))}
        if key in nees_t:
            row.update(_consistency(np.array(nees_t[key]), nis_all[key], nis_dof[key]))
        figures[f"{scenario} | {name}"] = row
        rows.append([scenario, name, row["rmse_m"], row.get("mean_nees"), row.get("nees_in_band"),
                     row.get("mean_nis")])
    return rows, figures, json_runs


def _consistency(nees_runs: np.ndarray, nis_runs: list[np.ndarray], dof: int) -> dict[str, Any]:
    n = len(nees_runs)
    lo, hi = localize.chi2_band(3, n)
    per_t = nees_runs.mean(axis=0)
    nis_flat = np.concatenate(nis_runs)
    nlo, nhi = localize.chi2_band(dof, max(len(nis_flat), 1))
    return {
        "mean_nees": float(per_t.mean()),
        "nees_band_95": [lo, hi],
        "nees_in_band": float(np.mean((per_t >= lo) & (per_t <= hi))),
        "mean_nis": float(nis_flat.mean()) if len(nis_flat) else None,
        "nis_dof": dof,
        "nis_band_95": [nlo, nhi],
    }


def _json_run(
    scenario: str, seed: int, t: np.ndarray, truth: np.ndarray, fixes: list[Any],
    est: np.ndarray, cov: np.ndarray,
) -> dict[str, Any]:
    """One run as issue 7 asks: rows [t, x, y, theta] of the truth and the EKF, [t, x, y] of each
    raw UWB fix (None where a period had none) and the 3 x 3 EKF pose covariance row by row."""
    def r(a: Any) -> Any:
        return np.round(a, 6).tolist()

    return {
        "scenario": scenario,
        "seed": seed,
        "truth": r(np.c_[t, truth]),
        "uwb": r([(tk, *f) for tk, f in zip(t, fixes, strict=True) if f is not None]),
        "ekf": r(np.c_[t, est]),
        "ekf_cov": [[float(f"{v:.6g}") for v in c.ravel()] for c in cov],
    }


def _seeds(runs: list[dict[str, Any]]) -> str:
    """'scenario seeds a-b' per scenario, in the order stored (seeds are consecutive)."""
    parts = []
    for scenario in dict.fromkeys(r["scenario"] for r in runs):
        seeds = [r["seed"] for r in runs if r["scenario"] == scenario]
        span = f"{seeds[0]}" if len(seeds) == 1 else f"{seeds[0]}-{seeds[-1]}"
        parts.append(f"'{scenario}' seed{'s' if len(seeds) > 1 else ''} {span}")
    return ", ".join(parts)


def filterpy_side_by_side() -> tuple[list[list[Any]], dict[str, Any]]:
    """Same model and data through localize.Ekf and filterpy's ExtendedKalmanFilter (a row
    that says "not installed" without filterpy)."""
    log = simulate(0, 0.0)
    cfg = ekf_config(uwb_bias=localize.THESIS_UWB_BIAS, model="euler")
    cvv, cnn, cww = cfg.velocity_variances()
    geo = localize.WheelGeometry()
    dt = np.diff(np.r_[0.0, log["t"]])
    vl, vr = (np.diff(np.r_[[[0, 0]], log["steps"]], axis=0) * geo.metres_per_step / dt[:, None]).T
    v, w = localize.body_velocity(vl, vr, cfg.track_width)
    z = [None if f is None else np.array(f) - localize.THESIS_UWB_BIAS for f in log["fix"]]

    def run_ours() -> np.ndarray:
        ekf = localize.Ekf(START, P0, localize.EkfConfig(
            sigma_o=cfg.sigma_o, sigma_n=cfg.sigma_n, model="euler"))
        out = np.empty((len(v), 12))
        for k in range(len(v)):
            ekf.predict((v[k], w[k]), dt[k])
            if (zk := z[k]) is not None:
                ekf.update(zk)
            out[k, :3], out[k, 3:] = ekf.x, ekf.P.ravel()
        return out

    progress("localize", "localize.Ekf and filterpy side by side ...")
    ours, t_ours = timed(run_ours, repeats=5)
    n_updates = sum(zk is not None for zk in z)
    fig: dict[str, Any] = {"steps": len(v), "updates": n_updates, "max_abs_difference": None}
    timings = {"localize.Ekf": t_ours}
    note = missing("filterpy")
    if note is None:
        ref, timings["filterpy ExtendedKalmanFilter"] = timed(
            lambda: _filterpy_states(v, w, dt, z, (cvv, cnn, cww)), repeats=5)
        fig["max_abs_difference"] = float(np.max(np.abs(ours - ref)))
    rows: list[list[Any]] = []
    for name, tm in timings.items():
        fig[name] = {**tm, "steps_per_s": len(v) / tm["median"]}
        rows.append([name, len(v), n_updates, tm["median"], tm["min"], tm["max"],
                     len(v) / tm["median"]])
    if note is not None:
        fig["filterpy ExtendedKalmanFilter"] = {"not_installed": note}
        rows.append(["filterpy ExtendedKalmanFilter", "not installed", *["-"] * 5])
    return rows, fig


def _filterpy_states(v: np.ndarray, w: np.ndarray, dt: np.ndarray, z: list[Any],
                     variances: tuple[float, float, float]) -> np.ndarray:
    """The thesis EKF run through filterpy's ExtendedKalmanFilter: state and covariance rows."""
    from filterpy.kalman import ExtendedKalmanFilter

    cvv, cnn, cww = variances
    H = np.array([[1.0, 0, 0], [0, 1.0, 0]])

    class Thesis(ExtendedKalmanFilter):
        x: np.ndarray  # filterpy's state column, shape (3, 1)

        def predict_x(self, u: Any) -> None:
            vk, wk, dk = u
            th = self.x[2, 0]
            self.x = self.x + np.array([[vk * dk * math.cos(th)], [vk * dk * math.sin(th)],
                                        [wk * dk]])

    f = Thesis(dim_x=3, dim_z=2)
    f.x, f.P, f.R = START[:, None].copy(), P0.copy(), np.array(localize.THESIS_UWB_R)
    hj, hx = (lambda x: H), (lambda x: H @ x)
    out = np.empty((len(v), 12))
    for k in range(len(v)):
        th, vd = f.x[2, 0], v[k] * dt[k]
        f.F = np.array([[1, 0, -vd * math.sin(th)], [0, 1, vd * math.cos(th)], [0, 0, 1]])
        c, s = math.cos(th), math.sin(th)
        G = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        f.Q = dt[k] ** 2 * G @ np.diag([cvv, cnn, cww]) @ G.T
        f.predict(u=(v[k], w[k], dt[k]))
        if (zk := z[k]) is not None:
            f.update(zk[:, None], hj, hx)
        out[k, :3], out[k, 3:] = f.x[:, 0], f.P.ravel()
    return out


def least_squares_side_by_side(n: int = 200) -> tuple[list[list[Any]], dict[str, Any]]:
    """localize's Gauss-Newton solvers against scipy.optimize.least_squares (Levenberg-Marquardt)
    on the same residuals, Jacobians and starts: ``n`` multilaterations (noisy Table 5.11 ranges)
    and ``n`` geometric circle fits (noisy 115-degree arcs of a 0.1 m leg). The figures that keep
    the hand-written solvers (localize/uwb.py, localize/laser.py)."""
    from scipy.optimize import least_squares

    from localize.laser import _algebraic

    rng = np.random.default_rng(11)
    anchors = localize.thesis_anchor_array()
    tags = rng.uniform(0.3, 3.7, (n, 2))
    ranges = np.linalg.norm(tags[:, None] - anchors, axis=2) + rng.normal(0, 0.05, (n, 4))
    x0 = anchors.mean(axis=0)
    t = np.linspace(0.0, 2.0, 40)
    arcs = [np.c_[c[0] + 0.1 * np.cos(t), c[1] + 0.1 * np.sin(t)] + rng.normal(0, 0.003, (40, 2))
            for c in rng.uniform(0.5, 3.5, (n, 2))]

    def uwb_lm() -> list[np.ndarray]:
        def jac(p: np.ndarray) -> np.ndarray:
            d = p - anchors
            return d / np.linalg.norm(d, axis=1)[:, None]
        return [least_squares(lambda p, r=r: np.linalg.norm(p - anchors, axis=1) - r, x0,
                              jac=jac, method="lm").x for r in ranges]

    def circle_lm() -> list[np.ndarray]:
        out = []
        for q in arcs:
            def fun(x: np.ndarray, q: np.ndarray = q) -> np.ndarray:
                return np.linalg.norm(q - x[:2], axis=1) - x[2]

            def jac(x: np.ndarray, q: np.ndarray = q) -> np.ndarray:
                d = q - x[:2]
                return np.c_[-d / np.linalg.norm(d, axis=1)[:, None], -np.ones(len(q))]
            out.append(least_squares(fun, np.r_[_algebraic(q)], jac=jac, method="lm").x)
        return out

    progress("localize", f"Gauss-Newton and least_squares side by side, {n} solves each ...")
    cases = {
        "multilaterate": (lambda: [localize.multilaterate(anchors, r, x0=x0).position
                                   for r in ranges], uwb_lm),
        "fit_circle": (lambda: [np.r_[f.center, f.radius] for f in map(localize.fit_circle, arcs)],
                       circle_lm),
    }
    rows: list[list[Any]] = []
    fig: dict[str, Any] = {"solves": n}
    for name, (ours, theirs) in cases.items():
        a, t_ours = timed(ours, repeats=5)
        b, t_lm = timed(theirs, repeats=5)
        diff = float(np.max(np.abs(np.array(a) - np.array(b))))
        fig[name] = {"gauss_newton_s": t_ours, "least_squares_lm_s": t_lm,
                     "max_abs_difference": diff}
        rows.append([name, n, 1e6 * t_ours["median"] / n, 1e6 * t_lm["median"] / n,
                     t_lm["median"] / t_ours["median"], diff])
    return rows, fig


def throughput() -> tuple[list[Any], dict[str, Any]]:
    """predict + update pairs per second through the public per-step API."""
    n = 20000
    ekf = localize.Ekf(START, P0)
    u, z = (0.05, 0.1), (0.7, 0.7)

    def loop() -> None:
        for _ in range(n):
            ekf.predict(u, 0.05)
            ekf.update(z)

    progress("localize", f"throughput: {n} predict+update pairs x 5 ...")
    _, tm = timed(loop, repeats=5)
    return ["predict+update", n, tm["median"], tm["min"], tm["max"], n / tm["median"]], {
        **tm, "pairs": n, "pairs_per_s": n / tm["median"]}


def laser_accuracy(scans: int) -> tuple[list[list[Any]], dict[str, Any]]:
    """Centre error of find_circle on scans of the robot anywhere in the room among 4 chair legs;
    a scan where the robot is hidden or not found counts as missed."""
    rng = np.random.default_rng(3)
    errors, dists = [], []
    progress("localize", f"laser: {scans} scans ...")
    for _ in tracked("localize", "laser scan", range(scans)):
        c = rng.uniform(0.3, 3.7, 2)
        legs = np.c_[rng.uniform(0, 4, (4, 2)), np.full(4, 0.02)]
        legs = legs[np.linalg.norm(legs[:, :2] - c, axis=1) > 0.25]
        a, r = localize.simulate_scan(c, seed=rng, clutter=legs)
        try:
            fit = localize.find_circle(a, r, roi=(0.0, 4.0, 0.0, 4.0), seed=rng)
            errors.append(float(np.hypot(*(fit.center - c))))
        except localize.GeometryError:
            errors.append(math.nan)
        dists.append(float(np.hypot(*c)))
    err, dist = np.array(errors), np.array(dists)
    rows, fig = [], {}
    for lo, hi in ((0.0, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 4.0), (4.0, 6.0), (0.0, 6.0)):
        m = (dist >= lo) & (dist < hi)
        if not m.any():
            continue
        e = err[m][np.isfinite(err[m])]
        stats = {"n": int(m.sum()), "missed": int(m.sum() - len(e)),
                 "median_m": float(np.median(e)), "p95_m": float(np.quantile(e, 0.95)),
                 "max_m": float(e.max())}
        fig[f"{lo:g}-{hi:g} m"] = stats
        rows.append([f"{lo:g}-{hi:g} m", *stats.values()])
    return rows, fig


# Real-room conditions for the closed loop (item 8): systematic odometry errors (wheels 0.4 % apart
# in diameter, true track width 2 % wider than believed), slip, Pozyx noise and 5 % outliers.
REAL_ROOM = SimParams(left_diameter_scale=1.002, right_diameter_scale=0.998,
                      true_track_width_m=0.26, slip_std=SLIP, uwb_outlier_prob=0.05)
REAL_SIGMA_O = 0.01  # tuned up to cover the systematic errors, as the thesis tunes by experiment
GATED_EKF = localize.EkfConfig(sigma_o=REAL_SIGMA_O, sigma_n=0.005, model="arc",
                               uwb_bias=localize.THESIS_UWB_BIAS, gate_probability=0.999)


def closed_loop(runs: int) -> tuple[list[list[Any]], dict[str, Any], list[dict[str, Any]]]:
    """Thesis controllers (real-robot gains, Tables 5.12-5.13) driven by the gated EKF; every run
    in full for the JSON (truth, raw fixes, EKF and covariance each control period)."""
    from trajopt import thesis_spline
    from trajopt.control import PointFollower, Reference, SegmentFollower, run_closed_loop

    spline = thesis_spline(waypoints())
    reference = Reference.from_path(spline.path(), speed=WHEEL_MPS)
    controllers = {"point-following": lambda: PointFollower(),
                   "segment-following": lambda: SegmentFollower(k_theta=6.0, k_error=22.0)}
    rows: list[list[Any]] = []
    fig: dict[str, Any] = {}
    json_runs: list[dict[str, Any]] = []
    for name, make in controllers.items():
        errors, finished = [], 0
        progress("localize", f"closed loop {name}: {runs} runs ...")
        for seed in tracked("localize", f"closed loop {name} run", range(1000, 1000 + runs)):
            # step-count odometry and median-gated Pozyx fixes fused by the EKF (Figure 4.1)
            source = localize.EkfPose(GATED_EKF, sigma0=P0_SIGMA,
                                      gate=localize.MedianGate(window=5, threshold=0.3),
                                      record=True)
            res = run_closed_loop(SimRobot(REAL_ROOM, start=START, seed=seed), make(), reference,
                                  pose_source=source, pose0=START)
            errors.append(localize.path_error(spline.samples, res.driven))
            finished += int(res.finished)
            assert res.true_pose is not None, "SimRobot reports its true pose"
            stored = _json_run(f"closed loop, {name}", seed, res.t, res.true_pose, source.fixes,
                               res.estimate, np.array(source.covariances))
            json_runs.append({**stored, "finished": res.finished})
        e = np.array(errors)
        fig[name] = {"eq_5_1": e.tolist(), "mean": float(e.mean()), "std": float(e.std()),
                     "finished": finished, "thesis_real_robot": THESIS_REAL[name]}
        rows.append([name, runs, finished, float(e.mean()), float(e.std()), THESIS_REAL[name]])
    return rows, fig, json_runs


def plot(directory: Path, run: dict, odo: np.ndarray) -> Path:
    """Odometry, UWB, EKF and truth against the reference, like Figure 5.18."""
    plt = pyplot()
    ref = waypoints()
    series = [("odometry", odo[:, :2]), ("UWB (raw)", np.array(run["uwb"])[:, 1:]),
              ("EKF", np.array(run["ekf"])[:, 1:3]), ("truth", np.array(run["truth"])[:, 1:3])]
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.4), sharex=True, sharey=True)
    for ax, (title, xy) in zip(axes, series, strict=True):
        ax.plot(ref[:, 0], ref[:, 1], "k--", lw=0.8, label="reference")
        style = "." if title.startswith("UWB") else "-"
        ax.plot(xy[:, 0], xy[:, 1], style, ms=1.5, lw=1.0, label=title)
        ax.set_title(title)
        ax.set_aspect("equal")
        ax.set_xlim(0, 4)
        ax.set_ylim(0, 4)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "localize_tour.png"
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run(args: argparse.Namespace) -> dict[str, Any]:
    if args.plot is not None and pyplot() is None:  # pyplot() printed why
        args.plot = None
    mc_rows, mc, json_runs = monte_carlo(args.runs, args.store_runs)
    print(f"Monte Carlo: {args.runs} runs per scenario of the thesis room tour on hwio.SimRobot "
          f"({len(tour_script())} legs, {PERIOD_S} s filter period)")
    print(table(["scenario", "estimator", "RMSE m", "mean NEES", "NEES in band", "mean NIS"],
                mc_rows))
    lo, hi = localize.chi2_band(3, args.runs)
    print(f"NEES: 3 dof, 95 % band of the {args.runs}-run mean [{lo:.3f}, {hi:.3f}]; 'in band' ="
          " share of time steps whose run-averaged NEES lies in it. NIS: expected mean 2 for fixes,"
          " 1 for anchor ranges.")
    print(_mc_footer(json_runs, args.runs) + "\n")
    fp_rows, fp = filterpy_side_by_side()
    tp_row, tp = throughput()
    print(table(["filter (same model, same data)", "steps", "updates", "median s", "min s", "max s",
                 "steps/s"], fp_rows))
    if fp["max_abs_difference"] is not None:
        print("max |localize - filterpy| over states and covariances: "
              f"{fp['max_abs_difference']:.3g}")
    print(table(["localize.Ekf", "pairs", "median s", "min s", "max s", "pairs/s"], [tp_row]))
    ls_rows, ls = least_squares_side_by_side()
    print(table(["solver (same residuals, starts)", "solves", "Gauss-Newton us",
                 "least_squares lm us", "lm / GN", "max |difference|"], ls_rows))
    print()
    laser_rows, laser = laser_accuracy(args.scans)
    print(table(["laser range", "scans", "missed", "median err m", "p95 err m", "max err m"],
                laser_rows))
    report: dict[str, Any] = {"monte_carlo": mc, "filterpy": fp, "throughput": tp, "laser": laser,
                              "least_squares": ls}
    try:
        loop_rows, loop, loop_runs = closed_loop(args.loop_runs)
    except ImportError as exc:  # the controllers of trajopt.control are optional here
        print(f"closed loop skipped: {exc}")
    else:
        print()
        print(table(["controller (EKF in loop)", "runs", "finished", "eq. 5.1 mean", "std",
                     "thesis real"], loop_rows))
        print(f"JSON 'runs' also holds all {args.loop_runs} runs of each controller in full "
              f"({_seeds(loop_runs)}; truth, raw UWB, EKF and covariance every control period, "
              "and 'finished'): every figure of this table re-computes from them.")
        report["closed_loop"] = loop
        json_runs += loop_runs
    if args.plot is not None:
        _plot_stored(args.plot, [r for r in json_runs if r["scenario"] in SCENARIOS])
    report["runs"] = json_runs
    return report


def _mc_footer(stored: list[dict[str, Any]], runs: int) -> str:
    """Which Monte Carlo runs the JSON holds, and which rows of the table re-compute from them."""
    if not stored:
        return "JSON 'runs': no Monte Carlo run (--store-runs 0)."
    text = (f"JSON 'runs': '{STORED_FILTER}' in full (truth, raw UWB, EKF and covariance every "
            f"step) for {_seeds(stored)} (--store-runs {len(stored)})")
    whole = [sc for sc in SCENARIOS if sum(r["scenario"] == sc for r in stored) == runs]
    if whole:
        return (f"{text}: all {runs} runs of {', '.join(repr(sc) for sc in whole)}, so the RMSE, "
                "mean NEES and NEES in band of its row re-compute from them.")
    return f"{text}: a sample; the table's figures are over all {runs} runs per scenario."


def _plot_stored(directory: Path, stored: list[dict[str, Any]]) -> None:
    if not stored:
        print("plot skipped: it draws a stored Monte Carlo run and --store-runs is 0")
        return
    last = stored[-1]
    log = simulate(last["seed"], SCENARIOS[last["scenario"]])
    print(f"plot written to {plot(directory, last, odometry_only(log))}")
