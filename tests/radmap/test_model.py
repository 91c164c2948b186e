"""Forward model: path integral against independent integration, simulation, validation."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate

import radmap
from radmap import Decay, Detector, InputError, Measurements

coord = st.floats(-2.0, 2.0)


@settings(max_examples=40)
@given(
    x0=coord, y0=coord, x1=coord, y1=coord, sx=coord, sy=coord,
    strength=st.floats(0.01, 50.0), duration=st.floats(0.2, 20.0),
    tau=st.sampled_from([0.0, 190e-6, 1e-3]), paralysable=st.booleans(),
    height=st.floats(0.05, 1.0),
)
def test_expected_counts_match_adaptive_integration(
    x0, y0, x1, y1, sx, sy, strength, duration, tau, paralysable, height
) -> None:
    det = Detector(dead_time_s=tau, paralysable=paralysable, height_m=height)
    meas = Measurements([0.0], [duration], [x0], [y0], [x1], [y1], [0])
    got = float(radmap.expected_counts(meas, det, [(sx, sy, strength)])[0])

    def rate(t: float) -> float:
        u = t / duration
        x, y = x0 + u * (x1 - x0), y0 + u * (y1 - y0)
        dose = det.background_usv_h + strength / ((x - sx) ** 2 + (y - sy) ** 2 + height**2)
        n = det.cps_per_usv_h * dose
        return n * math.exp(-n * tau) if paralysable else n / (1 + n * tau)

    # the closest approach is a breakpoint for the adaptive rule
    dx, dy = x1 - x0, y1 - y0
    seg = dx * dx + dy * dy
    u_star = 0.5 if seg == 0 else min(max(((sx - x0) * dx + (sy - y0) * dy) / seg, 0.0), 1.0)
    ref, _ = integrate.quad(rate, 0.0, duration, points=[u_star * duration], limit=200,
                            epsabs=0.0, epsrel=1e-10)
    length = math.sqrt(seg)
    # the quadrature rule's stated accuracy holds for intervals up to 2.5 m
    tol = 1e-3 if length <= 2.5 else 1e-2
    assert got == pytest.approx(ref, rel=tol)


def test_decay_lowers_the_counts() -> None:
    det = Detector(dead_time_s=0.0, background_usv_h=0.0, height_m=1.0)
    half = radmap.HALF_LIFE_S["F-18"]
    meas = Measurements([half - 1], [half + 1], [0], [0], [0], [0], [0])
    counts = radmap.expected_counts(meas, det, [(0, 0, 1.0)], decay=Decay("F-18"))
    assert float(counts[0]) == pytest.approx(2.9 * 2 * 0.5, rel=1e-6)


def test_simulate_cuts_at_knots_and_is_seeded(det: Detector) -> None:
    t, x, y = [0.0, 2.5, 6.0], [0.0, 0.125, 0.125], [0.0, 0.0, 0.175]
    a = radmap.simulate([(0.1, 0.1, 0.5)], det, t, x, y, interval_s=1.0, seed=4)
    b = radmap.simulate([(0.1, 0.1, 0.5)], det, t, x, y, interval_s=1.0, seed=4)
    assert np.array_equal(a.counts, b.counts)
    assert 2.5 in a.t1 and a.t1[-1] == 6.0 and np.all(a.t1 - a.t0 <= 1.0 + 1e-12)
    # every row is straight: the knot (0.125, 0) ends a row
    assert np.any(np.isclose(a.x1, 0.125) & np.isclose(a.y1, 0.0))


def test_simulated_counts_have_the_expected_mean(det: Detector) -> None:
    t, x, y = [0.0, 100.0], [0.0, 1.0], [0.2, 0.2]
    rows = radmap.track_intervals(t, x, y)
    mu = radmap.expected_counts(rows, det, [(0.5, 0.3, 0.3)])
    totals = [radmap.simulate([(0.5, 0.3, 0.3)], det, t, x, y, seed=s).counts.sum()
              for s in range(30)]
    assert abs(np.mean(totals) - mu.sum()) < 4 * math.sqrt(mu.sum() / 30)


def test_count_rate_function_drives_the_sim_robot(det: Detector) -> None:
    """The simulated robot's counter and radmap's model agree on a straight drive."""
    from hwio import SimRobot

    sources = [(1.0, 0.25, 0.5)]
    robot = SimRobot(start=(0.5, 0.2, 0.0), count_rate=radmap.count_rate_function(sources, det),
                     dead_time_s=det.dead_time_s, seed=2)
    track = [(robot.time(), *robot.true_pose[:2])]
    first = robot.read_geiger()
    robot.set_wheel_speeds(0.1, 0.1)
    for _ in range(100):
        robot.sleep(0.1)
        track.append((robot.time(), *robot.true_pose[:2]))
    last = robot.read_geiger()
    assert first is not None and last is not None
    tt, xx, yy = np.array(track).T
    rows = Measurements.from_track(tt, xx, yy, np.zeros(tt.size, dtype=int))
    mu = float(radmap.expected_counts(rows, det, sources).sum())
    assert abs((last.counts - first.counts) - mu) < 5 * math.sqrt(mu)


def test_count_rate_decays_like_the_model() -> None:
    """``count_rate_function(decay=)`` and ``expected_counts(decay=)`` agree on the decay law."""
    det = Detector(dead_time_s=0.0, background_usv_h=0.0, height_m=1.0)
    decay = Decay("F-18", reference_time_s=30.0)
    rate = radmap.count_rate_function([(0.0, 0.0, 1.0)], det, decay=decay)
    assert rate(0.0, 0.0) == pytest.approx(2.9)  # no clock yet: no decay
    half = radmap.HALF_LIFE_S["F-18"]
    rate.clock = lambda: 30.0 + half
    assert rate(0.0, 0.0) == pytest.approx(2.9 / 2)
    at = 30.0 + half
    meas = Measurements([at], [at + 1e-3], [0], [0], [0], [0], [0])
    model = float(radmap.expected_counts(meas, det, [(0.0, 0.0, 1.0)], decay=decay)[0]) / 1e-3
    assert rate(0.0, 0.0) == pytest.approx(model, rel=1e-6)


@pytest.mark.parametrize(
    "field, kwargs",
    [
        ("counts", dict(counts=[-1])),
        ("t1", dict(t1=[0.0])),
        ("x0", dict(x0=[math.nan])),
        ("y1", dict(y1=[math.inf])),
        ("counts", dict(counts=[1.5])),
        ("x1", dict(x1=[0.0, 1.0])),
    ],
)
def test_bad_measurements_name_the_field(field: str, kwargs: dict) -> None:
    args = dict(t0=[0.0], t1=[1.0], x0=[0.0], y0=[0.0], x1=[0.1], y1=[0.0], counts=[3])
    args.update(kwargs)
    with pytest.raises(InputError, match=field):
        Measurements(**args)


def test_from_track_counts_differences() -> None:
    m = Measurements.from_track([0, 1, 3], [0, 1, 1], [0, 0, 2], [5, 9, 9])
    assert m.counts.tolist() == [4, 0] and m.t1.tolist() == [1.0, 3.0]
    with pytest.raises(InputError, match="counts must be >= 0"):
        Measurements.from_track([0, 1], [0, 0], [0, 0], [5, 2])


def test_bad_track_and_source() -> None:
    det = Detector()
    with pytest.raises(InputError, match="t must be strictly increasing"):
        radmap.simulate([], det, [0, 0], [0, 1], [0, 0])
    with pytest.raises(InputError, match="interval_s"):
        radmap.simulate([], det, [0, 1], [0, 1], [0, 0], interval_s=0)
    with pytest.raises(InputError, match="strength"):
        radmap.Source(0, 0, -1.0)


def _kernel_case(seed: int) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray]:
    """Nodes of a 30 s track, 300 random places and random node weights."""
    from radmap import model

    meas = radmap.track_intervals(np.linspace(0, 30, 31), np.linspace(0, 3, 31),
                                  np.full(31, 1.0), interval_s=1.0)
    nodes = model.quadrature_nodes(meas, 0.1)
    rng = np.random.default_rng(seed)
    px, py = rng.uniform(0, 3, 300), rng.uniform(0, 2, 300)
    return nodes, px, py, rng.uniform(0.5, 1.5, nodes.x.size)


def test_the_interval_kernel_in_blocks_is_the_whole_product(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from radmap import model

    nodes, px, py, weights = _kernel_case(0)
    whole = nodes.per_interval(weights[:, None] * model.kernel(nodes, px, py, 0.1) ** 2)
    monkeypatch.setattr(model, "PLACE_BLOCK", 7)  # 300 places: 42 full blocks and a part
    blocks = model.interval_kernel(nodes, px, py, 0.1, weights, lambda k: k**2)
    np.testing.assert_allclose(blocks, whole, rtol=1e-12)


def test_the_plain_interval_kernel_in_one_pass_is_the_whole_product() -> None:
    from radmap import model

    nodes, px, py, weights = _kernel_case(1)
    whole = nodes.per_interval(weights[:, None] * model.kernel(nodes, px, py, 0.1))
    np.testing.assert_allclose(model.interval_kernel(nodes, px, py, 0.1, weights), whole,
                               rtol=1e-12)
