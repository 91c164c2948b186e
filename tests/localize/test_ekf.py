import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from localize import (
    THESIS_UWB_R,
    Ekf,
    EkfConfig,
    InvalidInputError,
    chi2_band,
    integrate,
    nees,
    thesis_anchor_array,
)

P0 = np.diag([1e-3, 1e-3, 1e-3])


def test_q_uses_corrected_ratio_of_eq_4_14():
    cfg = EkfConfig(sigma_o=0.02, track_width=0.25)
    cvv, _, cww = cfg.velocity_variances()
    assert cvv == pytest.approx(0.02**2 / 2)
    assert cvv == pytest.approx(0.25**2 / 4 * cww)


def test_jacobian_includes_speed():
    # One predict from P = diag(0, 0, s2) with no process noise: P[0, 2] = F[0, 2] s2 = -V dt s2.
    ekf = Ekf([0, 0, np.pi / 2], np.diag([1e-12, 1e-12, 0.01]), EkfConfig(sigma_o=0, sigma_n=0))
    ekf.predict([0.5, 0.0], dt=0.2)
    assert ekf.P[0, 2] == pytest.approx(-0.5 * 0.2 * 0.01)
    assert ekf.P[1, 2] == pytest.approx(0.0, abs=1e-15)


@settings(max_examples=30)
@given(st.integers(0, 2**31), st.sampled_from(["euler", "arc"]), st.booleans(), st.booleans())
def test_covariance_stays_symmetric_positive_definite(seed, model, bias, ratio):
    rng = np.random.default_rng(seed)
    cfg = EkfConfig(sigma_o=rng.uniform(0, 0.1), sigma_n=rng.uniform(0, 0.1), model=model,
                    estimate_bias=bias, estimate_wheel_ratio=ratio)
    ekf = Ekf(rng.uniform(-5, 5, 3), P0, cfg)
    anchors = thesis_anchor_array()
    for _ in range(60):
        ekf.predict(rng.uniform([-0.5, -3], [0.5, 3]), dt=rng.uniform(0, 0.5))
        kind = rng.integers(3)
        if kind == 0:
            ekf.update(rng.uniform(-5, 5, 2))
        elif kind == 1:
            ekf.update_range(anchors[rng.integers(4)], rng.uniform(0, 8), rng.uniform(0.01, 1))
        P = ekf.P
        assert np.allclose(P, P.T, atol=1e-12)
        assert np.min(np.linalg.eigvalsh(P)) > 0


@settings(max_examples=30)
@given(st.integers(0, 2**31))
def test_perfect_measurement_pulls_estimate_onto_it(seed):
    rng = np.random.default_rng(seed)
    ekf = Ekf(rng.uniform(-2, 2, 3), np.diag(rng.uniform(0.01, 1, 3)))
    z = rng.uniform(-2, 2, 2)
    ekf.update(z, R=np.eye(2) * 1e-14)
    assert ekf.x[:2] == pytest.approx(z, abs=1e-6)
    assert np.all(np.diag(ekf.P)[:2] < 1e-12)


@settings(max_examples=30)
@given(st.integers(0, 2**31), st.sampled_from(["euler", "arc"]))
def test_zero_noise_follows_odometry_exactly(seed, model):
    rng = np.random.default_rng(seed)
    v, w = rng.uniform(-0.3, 0.3, 50), rng.uniform(-2, 2, 50)
    dt = rng.uniform(0.01, 0.2, 50)
    odo = integrate([0.5, 0.5, 0.1], v, w, dt, model=model)
    ekf = Ekf([0.5, 0.5, 0.1], P0, EkfConfig(sigma_o=0, sigma_n=0, model=model))
    for k in range(50):
        ekf.predict((v[k], w[k]), dt[k])
        if k % 5 == 0:
            ekf.update(odo[k + 1, :2])  # noise-free fixes on the odometry path change nothing
        assert ekf.x == pytest.approx(odo[k + 1], abs=1e-12)


def test_chi_square_gate_rejects_outlier_and_keeps_state():
    ekf = Ekf([1, 1, 0], P0, EkfConfig(gate_probability=0.999))
    before = ekf.x
    assert not ekf.update([3.0, 1.0])
    assert ekf.nis > 13.8 and not ekf.accepted
    assert ekf.x == pytest.approx(before)
    assert ekf.update([1.02, 1.01])


def test_nis_is_recomputed_each_update():
    ekf = Ekf([0, 0, 0], np.eye(3) * 0.01)
    ekf.update([0.1, 0.0])
    S, y = ekf.S, ekf.y
    assert ekf.nis == pytest.approx(y @ np.linalg.solve(S, y))
    ekf.update([0.0, 0.0])
    assert ekf.nis == pytest.approx(ekf.y @ np.linalg.solve(ekf.S, ekf.y))
    assert not np.allclose(ekf.S, S)


@pytest.mark.parametrize("bias", [False, True])
def test_h_is_the_jacobian_of_the_last_update(bias):
    # H read a work buffer that the position update never filled (all zeros)
    ekf = Ekf([0.5, 0.5, 0.3], np.eye(3) * 0.01, EkfConfig(estimate_bias=bias))
    ekf.update([0.52, 0.49])
    expected = np.zeros((2, 5 if bias else 3))
    expected[0, 0] = expected[1, 1] = 1.0
    if bias:
        expected[0, 3] = expected[1, 4] = 1.0
    assert np.array_equal(ekf.H, expected)
    x, y = ekf.x[:2]  # the range update linearises here
    ekf.update_range([0.0, 0.0], 0.7, 0.05)
    assert ekf.H[0, :2] == pytest.approx(np.array([x, y]) / np.hypot(x, y))


def test_bias_estimation_and_calibration():
    rng = np.random.default_rng(1)
    bias = np.array([-0.074, -0.013])
    L = np.linalg.cholesky(np.array(THESIS_UWB_R))
    est = Ekf([1, 1, 0], np.eye(3) * 1e-6, EkfConfig(estimate_bias=True))
    cal = Ekf([1, 1, 0], np.eye(3) * 1e-6, EkfConfig(uwb_bias=tuple(bias)))
    for _ in range(300):
        for f in (est, cal):
            f.predict([0.0, 0.0], 0.1)
        z = np.array([1, 1]) + bias + L @ rng.standard_normal(2)
        est.update(z)
        cal.update(z)
    assert est.uwb_bias == pytest.approx(bias, abs=0.01)
    assert cal.uwb_bias == pytest.approx(bias)
    assert est.x[:2] == pytest.approx([1, 1], abs=0.01)


def test_range_updates_converge():
    anchors = thesis_anchor_array()
    truth = np.array([2.5, 1.5])
    ekf = Ekf([2.0, 2.0, 0.0], np.diag([0.25, 0.25, 0.1]), EkfConfig(gate_probability=0.999))
    for _ in range(30):
        for a in anchors:
            ekf.update_range(a, np.linalg.norm(truth - a), 0.02)
    assert ekf.x[:2] == pytest.approx(truth, abs=5e-3)  # from 0.5 m away
    assert not ekf.update_range(anchors[0], np.linalg.norm(truth - anchors[0]) + 1.0, 0.02)


def _simulate(rng, cfg, steps, dt):
    """Truth from the filter's own model: wheel-speed and sideways velocity errors, UWB fixes."""
    cvv, cnn, cww = cfg.velocity_variances()
    u = np.c_[np.full(steps, 0.1), 0.4 * np.sin(np.arange(steps) * 0.05)]
    x = np.array([1.0, 1.0, 0.3])
    L = np.linalg.cholesky(cfg._R)
    truth, fixes = [], []
    for k in range(steps):
        dv, dn, dw = rng.normal(0, np.sqrt([cvv, cnn, cww]))
        c, s = np.cos(x[2]), np.sin(x[2])
        x = x + dt * np.array([(u[k, 0] + dv) * c - dn * s, (u[k, 0] + dv) * s + dn * c,
                               u[k, 1] + dw])
        truth.append(x)
        fixes.append(x[:2] + L @ rng.standard_normal(2))
    return u, np.array(truth), np.array(fixes)


def test_monte_carlo_nees_inside_chi_square_band():
    rng = np.random.default_rng(7)
    cfg = EkfConfig(sigma_o=0.02, sigma_n=0.01)
    runs, steps, dt = 40, 150, 0.1
    P0 = np.diag([0.01, 0.01, 0.01])
    values = []
    for _ in range(runs):
        u, truth, fixes = _simulate(rng, cfg, steps, dt)
        ekf = Ekf(np.array([1.0, 1.0, 0.3]) + rng.multivariate_normal(np.zeros(3), P0), P0, cfg)
        est, cov = [], []
        for k in range(steps):
            ekf.predict(u[k], dt)
            if k % 3 == 0:
                ekf.update(fixes[k])
            est.append(ekf.x)
            cov.append(ekf.P)
        values.append(nees(est, np.c_[truth[:, :2], truth[:, 2]], cov))
    mean_per_step = np.mean(values, axis=0)
    lo, hi = chi2_band(3, runs)
    inside = np.mean((mean_per_step >= lo) & (mean_per_step <= hi))
    assert inside > 0.85
    assert lo < np.mean(mean_per_step) < hi


def test_matches_filterpy_to_1e9():
    filterpy = pytest.importorskip("filterpy.kalman", reason="needs filterpy (the bench extra)")
    rng = np.random.default_rng(11)
    cfg = EkfConfig(sigma_o=0.02, sigma_n=0.01, model="euler")
    cvv, cnn, cww = cfg.velocity_variances()
    ours = Ekf([1.0, 1.0, 0.3], P0, cfg)

    class Thesis(filterpy.ExtendedKalmanFilter):
        def predict_x(self, u):
            v, w, dt = u
            th = self.x[2, 0]
            self.x = self.x + np.array([[v * dt * np.cos(th)], [v * dt * np.sin(th)], [w * dt]])

    ref = Thesis(dim_x=3, dim_z=2)
    ref.x = np.array([[1.0], [1.0], [0.3]])
    ref.P = P0.copy()
    ref.R = np.array(THESIS_UWB_R)
    H = np.array([[1.0, 0, 0], [0, 1.0, 0]])
    for k in range(300):
        v, w, dt = 0.1, rng.uniform(-1, 1), 0.05
        th = ref.x[2, 0]
        ref.F = np.array([[1, 0, -v * dt * np.sin(th)], [0, 1, v * dt * np.cos(th)], [0, 0, 1]])
        G = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
        ref.Q = dt**2 * G @ np.diag([cvv, cnn, cww]) @ G.T
        ref.predict(u=(v, w, dt))
        ours.predict((v, w), dt)
        if k % 2 == 0:
            z = ref.x[:2, 0] + rng.normal(0, 0.03, 2)
            ref.update(z[:, None], lambda x: H, lambda x: H @ x)
            ours.update(z)
            assert ours.nis == pytest.approx((ref.y.T @ np.linalg.inv(ref.S) @ ref.y).item())
        assert ours.x == pytest.approx(ref.x[:, 0], abs=1e-9)
        assert ours.P == pytest.approx(ref.P, abs=1e-9)


def test_errors():
    with pytest.raises(InvalidInputError, match="sigma_o must be finite and >= 0"):
        EkfConfig(sigma_o=-1)
    with pytest.raises(InvalidInputError, match="uwb_R must be symmetric positive definite"):
        EkfConfig(uwb_R=((1.0, 2.0), (2.0, 1.0)))
    with pytest.raises(InvalidInputError, match=r"gate_probability must lie in \(0, 1\)"):
        EkfConfig(gate_probability=1.5)
    with pytest.raises(InvalidInputError, match="model must be one of"):
        EkfConfig(model="rk4")
    with pytest.raises(InvalidInputError, match="x0 must be 3 finite numbers"):
        Ekf([0, 0], P0)
    with pytest.raises(InvalidInputError, match="P0 must be a finite 3 x 3 matrix"):
        Ekf([0, 0, 0], np.eye(2))
    ekf = Ekf([0, 0, 0], P0)
    with pytest.raises(InvalidInputError, match="z must be finite"):
        ekf.update([np.nan, 0.0])
    with pytest.raises(InvalidInputError, match="u must be a pair of numbers"):
        ekf.predict([1.0], 0.1)
    for not_pair in ("12", 3.0, None):  # a string of two digits is not a pair either
        with pytest.raises(InvalidInputError, match="z must be a pair of numbers"):
            ekf.update(not_pair)
    with pytest.raises(InvalidInputError, match="dt must be >= 0"):
        ekf.predict([1.0, 0.0], -0.1)
    with pytest.raises(InvalidInputError, match="sigma must be a positive"):
        ekf.update_range([0, 0], 1.0, 0.0)
    x_before = ekf.x.copy()
    with pytest.raises(InvalidInputError, match="range_m must be a finite distance >= 0, got -5.0"):
        ekf.update_range([0, 0], -5.0, 0.05)
    assert np.array_equal(ekf.x, x_before)  # refused before it could pull the state


def test_ratio_state_jacobian_matches_finite_differences():
    # F P F^T from a P that is zero except on the ratio entry: the column of F for the ratio
    # state times its variance, against the change of the predicted pose for a small change of e
    cfg = EkfConfig(sigma_o=0, sigma_n=0, model="arc", estimate_wheel_ratio=True)
    u, dt, var = (0.3, 0.4), 0.5, 1e-6
    ekf = Ekf([0.2, 0.1, 0.7], np.eye(3) * 1e-30, cfg)
    ekf._P[3, 3] = var
    ekf.predict(u, dt)

    def moved(e):
        other = Ekf([0.2, 0.1, 0.7], np.eye(3) * 1e-30, cfg)
        other._x[3] = e
        other.predict(u, dt)
        return other.x[:3]

    column = (moved(1e-6) - moved(-1e-6)) / 2e-6
    assert ekf.P[:3, 3] == pytest.approx(column * var, rel=1e-3, abs=1e-15)
    assert ekf.P[2, 2] == pytest.approx(column[2] ** 2 * var, rel=1e-3)


def test_unequal_wheels_are_estimated_as_the_ratio_state():
    # truth: the wheels' diameters differ by e = -1 %, so a straight command drives an arc of
    # turn rate e V / b; the filter sees straight odometry and noisy fixes, and finds e
    rng = np.random.default_rng(5)
    e_true, v, b, dt = -0.01, 0.05, 0.255, 0.1
    cfg = EkfConfig(sigma_o=0.002, sigma_n=0.001, model="arc", estimate_wheel_ratio=True,
                    wheel_ratio_sigma0=0.02, uwb_R=((4e-4, 0), (0, 4e-4)))
    ekf = Ekf([1.0, 1.0, 0.0], np.eye(3) * 1e-6, cfg)
    x, y, th = 1.0, 1.0, 0.0
    for _ in range(1500):
        th += e_true * v / b * dt
        x, y = x + v * dt * np.cos(th), y + v * dt * np.sin(th)
        ekf.predict((v, 0.0), dt)
        ekf.update((x + rng.normal(0, 0.02), y + rng.normal(0, 0.02)))
    sd = float(np.sqrt(ekf.P[3, 3]))
    assert abs(ekf.wheel_ratio - e_true) < 3 * sd and sd < 0.002
    assert Ekf([0, 0, 0], P0).wheel_ratio == 0.0  # not estimated: 0
