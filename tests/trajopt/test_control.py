"""Tests of trajopt.control: limits, the noise-free thesis tour, reproducibility, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hwio import SimRobot
from hwio.sim import SimParams
from localize import EkfPose, path_error
from localize.ekf import THESIS_UWB_BIAS
from trajopt import Limits, thesis_spline
from trajopt.control import (
    ControlError,
    Controller,
    InvalidPoseError,
    KanayamaTracker,
    PointFollower,
    PozyxPose,
    PurePursuit,
    Reference,
    SegmentFollower,
    TruePose,
    run_closed_loop,
    saturate,
)
from trajopt.control.base import MAX_POSITION_M
from trajopt.errors import InvalidLimitsError, InvalidTimeError, InvalidWaypointsError

START = (0.67, 0.67, math.pi / 2)
CONTROLLERS = [PointFollower, SegmentFollower, KanayamaTracker, PurePursuit]


def snake() -> np.ndarray:
    """The boustrophedon tour of the thesis room: columns up and down, row 0 at the bottom."""
    cells = []
    for col in range(5):
        rows = range(5) if col % 2 == 0 else range(4, -1, -1)
        cells += [(row, col) for row in rows]
    return np.array([[0.67 * (c + 1), 0.67 * (r + 1)] for r, c in cells])


@pytest.fixture(scope="module")
def tour() -> tuple[np.ndarray, Reference, np.ndarray]:
    sp = thesis_spline(snake())
    return sp.samples, Reference.from_path(sp.path(ds=0.005), speed=0.05), snake()


@pytest.fixture(scope="module")
def noise_free_runs(tour):
    _, ref, _ = tour
    params = SimParams(uwb_rate_hz=1.0)
    return {
        cls: run_closed_loop(SimRobot(params, start=START, seed=0), cls(), ref, TruePose(), START)
        for cls in CONTROLLERS
    }


@pytest.mark.parametrize("cls", CONTROLLERS, ids=lambda c: c.name)
def test_noise_free_tour_finishes_and_visits_every_waypoint(cls, tour, noise_free_runs) -> None:
    samples, ref, waypoints = tour
    res = noise_free_runs[cls]
    assert res.finished
    assert res.duration_s < 1.3 * ref.duration
    gaps = [np.min(np.hypot(*(res.driven - w).T)) for w in waypoints]
    assert max(gaps) < 0.04, f"{cls.name} missed a waypoint by {max(gaps):.3f} m"
    assert math.dist(res.driven[-1], waypoints[-1]) < 0.05
    # Noise-free, the thesis controllers cut corners a little; the trackers follow the spline.
    bound = 0.05 if cls in (PointFollower, SegmentFollower) else 0.002
    assert path_error(samples, res.driven) < bound


@settings(max_examples=40)
@given(
    cls=st.sampled_from(CONTROLLERS),
    pose=st.tuples(st.floats(-1, 2), st.floats(-1, 2), st.floats(-math.pi, math.pi)),
    t=st.floats(0, 40),
    wheel_speed=st.floats(0.01, 0.5),
)
def test_wheel_commands_respect_the_limits(cls, pose, t, wheel_speed) -> None:
    limits = Limits(wheel_speed=wheel_speed)
    ctrl: Controller = cls(limits=limits)
    ctrl.reset(Reference.from_points([[0, 0], [0.5, 0], [0.5, 0.5], [1.0, 0.6]], speed=0.05))
    left, right = ctrl.command(pose, t)
    assert max(abs(left), abs(right)) <= wheel_speed * (1 + 1e-12)


@settings(max_examples=40)
@given(v=st.floats(-1, 1), w=st.floats(-20, 20), wheel_speed=st.floats(0.01, 0.5))
def test_saturate_keeps_the_curvature(v: float, w: float, wheel_speed: float) -> None:
    limits = Limits(wheel_speed=wheel_speed)
    left, right = saturate(v, w, limits)
    assert max(abs(left), abs(right)) <= wheel_speed * (1 + 1e-12)
    vs, ws = (left + right) / 2, (right - left) / limits.track_width
    assert vs * w == pytest.approx(ws * v, abs=1e-9)  # same ratio w / v


def test_segment_follower_turns_toward_the_segment_and_caps_w() -> None:
    ctrl = SegmentFollower(limits=Limits(wheel_speed=10.0))
    ctrl.reset(Reference.from_points([[0, 0], [1, 0]], speed=0.05))
    # 0.1 m left of the path, aligned: W = -20 * 0.1 = -2 -> capped at -pi/2, V = 0.2 Speed.
    left, right = ctrl.command([0.0, 0.1, 0.0], 0.0)
    b = ctrl.limits.track_width
    assert (right - left) / b == pytest.approx(-math.pi / 2)
    assert (right + left) / 2 == pytest.approx(0.2 * 0.05)
    # A small offset: V = Speed cos(W) (eq. 4.33).
    left, right = ctrl.command([0.1, 0.01, 0.0], 0.0)
    w = (right - left) / b
    assert w == pytest.approx(-0.2)
    assert (right + left) / 2 == pytest.approx(0.05 * math.cos(w))


def test_point_follower_gain_and_slow_down() -> None:
    ctrl = PointFollower(limits=Limits(wheel_speed=10.0), spacing=0.5)
    ctrl.reset(Reference.from_points([[0, 0], [1, 0]], speed=0.05))
    left, right = ctrl.command([0.0, 0.0, 0.1], 0.0)  # target (0.5, 0): theta_e = -0.1
    b = ctrl.limits.track_width
    assert (right - left) / b == pytest.approx(30 * -0.1)
    assert (right + left) / 2 == pytest.approx(0.05)
    left, right = ctrl.command([0.95, 0.0, 0.0], 1.0)  # 0.05 m from the end: half speed
    assert (right + left) / 2 == pytest.approx(0.025)


def test_kanayama_feeds_forward_the_reference_turn_rate(tour) -> None:
    _, ref, _ = tour
    ctrl = KanayamaTracker(limits=Limits(wheel_speed=10.0))
    ctrl.reset(ref)
    t = 20.0  # on the first curve
    x, y, th, v, w = ref.state(t)
    left, right = ctrl.command([x, y, th], t)
    assert (right + left) / 2 == pytest.approx(v)
    assert (right - left) / ctrl.limits.track_width == pytest.approx(w)


@pytest.mark.slow
def test_same_seed_same_run(tour) -> None:
    _, ref, _ = tour
    short = Reference(ref.t[:2000], ref.xy[:2000], ref.heading[:2000], ref.speed[:2000],
                      ref.turn_rate[:2000])

    def run(seed: int) -> np.ndarray:
        robot = SimRobot(SimParams(slip_std=0.01), start=START, seed=seed)
        return run_closed_loop(robot, KanayamaTracker(), short, EkfPose(), START).true_pose

    a, b = run(5), run(5)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, run(6))


def test_pozyx_sources_feed_fixes_and_true_heading() -> None:
    robot = SimRobot(start=(1.0, 1.0, 0.3), seed=1)
    raw, corrected = PozyxPose(), PozyxPose(THESIS_UWB_BIAS)
    for source in (raw, corrected):
        source.reset(robot, (1.0, 1.0, 0.3))
    np.testing.assert_allclose(raw.pose(robot), (1.0, 1.0, 0.3))  # no fix yet: the start
    robot.sleep(0.1)
    fix = robot.read_uwb()
    robot._uwb = fix  # hand the same fix to both sources
    p_raw = raw.pose(robot)
    robot._uwb = fix
    p_cor = corrected.pose(robot)
    np.testing.assert_allclose(p_raw, (fix.x, fix.y, 0.3))
    np.testing.assert_allclose(p_cor[:2] - p_raw[:2], -np.array(THESIS_UWB_BIAS))


def test_ekf_pose_beats_the_raw_fixes(tour) -> None:
    _, ref, _ = tour
    robot = SimRobot(start=START, seed=3)
    res = run_closed_loop(robot, KanayamaTracker(), ref, EkfPose(), START, time_limit_s=60.0)
    err = np.hypot(*(res.estimate[:, :2] - res.true_pose[:, :2]).T)
    assert np.sqrt(np.mean(err**2)) < 0.01  # a raw fix is off by 0.075 m on average


def test_reference_queries() -> None:
    ref = Reference.from_points([[0, 0], [1, 0], [1, 1]], speed=0.1)
    assert ref.length == pytest.approx(2.0)
    assert ref.duration == pytest.approx(20.0)
    np.testing.assert_allclose(ref.at_arc(1.5), [1.0, 0.5])
    assert ref.project([1.2, 0.5]) == pytest.approx(1.5)
    assert ref.project([0.5, 0.0], s_lo=1.2) == pytest.approx(1.2, abs=0.01)
    pts = ref.resample(0.5)
    assert len(pts) == 5
    np.testing.assert_allclose(ref.state(100.0)[:2], [1.0, 1.0])
    assert ref.state(100.0)[3] == 0.0


def test_bad_input_is_refused() -> None:
    ctrl = KanayamaTracker()
    with pytest.raises(ControlError, match=r"call reset\(reference\) before command"):
        ctrl.command([0, 0, 0], 0.0)
    ctrl.reset(Reference.from_points([[0, 0], [1, 0]], speed=0.05))
    with pytest.raises(InvalidPoseError, match=r"pose must be three finite numbers"):
        ctrl.command([0, 0], 0.0)
    with pytest.raises(InvalidPoseError, match=r"pose must be three finite numbers"):
        ctrl.command([0, math.nan, 0], 0.0)
    with pytest.raises(TypeError, match="reference must be a Reference, got list"):
        ctrl.reset([[0, 0], [1, 0]])
    with pytest.raises(InvalidLimitsError, match="k_prop must be finite and > 0, got -1"):
        PointFollower(k_prop=-1)
    with pytest.raises(InvalidLimitsError, match="speed must be finite and non-zero, got 0"):
        SegmentFollower(speed=0)
    with pytest.raises(InvalidLimitsError, match="lookahead must be finite and > 0"):
        PurePursuit(lookahead=0.0)
    with pytest.raises(InvalidWaypointsError, match="t must be strictly increasing from 0"):
        Reference([0, 0], [[0, 0], [1, 0]])
    with pytest.raises(InvalidWaypointsError, match=r"xy must be a finite \(n, 2\) array"):
        Reference([0, 1], [[0, 0, 0], [1, 0, 0]])
    with pytest.raises(InvalidWaypointsError, match="zero length"):
        Reference([0, 1], [[0, 0], [0, 0]])
    with pytest.raises(InvalidLimitsError, match="period_s must be finite and > 0"):
        run_closed_loop(SimRobot(), ctrl, ctrl.reference, period_s=0.0)


def test_true_pose_sources_need_a_simulator() -> None:
    class Blind:
        true_pose = None  # a real robot's: nothing knows its exact pose

    with pytest.raises(ControlError, match="Blind has no true_pose"):
        TruePose().reset(Blind(), (0, 0, 0))  # type: ignore[arg-type]


ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)


def _sane(pose: tuple[float, float, float], t: float) -> bool:
    return (all(math.isfinite(v) for v in (*pose, t))
            and max(abs(pose[0]), abs(pose[1])) <= MAX_POSITION_M)


@settings(max_examples=300)
@given(
    cls=st.sampled_from(CONTROLLERS),
    pose=st.tuples(ANY_FLOAT, st.floats(-1e9, 1e9), ANY_FLOAT),
    t=ANY_FLOAT,
)
def test_fuzz_controllers_emit_finite_limited_speeds_or_refuse(cls, pose, t) -> None:
    # the boundary where wheel speeds are produced: any input gives speeds within the limits or a
    # clear error, never a NaN or a full-speed command made of one
    ctrl: Controller = cls()
    ctrl.reset(Reference.from_points([[0, 0], [0.5, 0], [0.5, 0.5]], speed=0.05))
    try:
        left, right = ctrl.command(pose, t)
    except (InvalidPoseError, InvalidTimeError, ControlError):
        assert not _sane(pose, t)  # refused only what was bad
        return
    assert _sane(pose, t)
    assert max(abs(left), abs(right)) <= ctrl.limits.wheel_speed * (1 + 1e-12)


def test_non_finite_speeds_and_times_are_refused() -> None:
    with pytest.raises(ControlError, match="v and w must be finite to become wheel speeds"):
        saturate(math.nan, 0.0, Limits())
    ctrl = KanayamaTracker()
    ctrl.reset(Reference.from_points([[0, 0], [0.5, 0]], speed=0.05))
    with pytest.raises(InvalidTimeError, match="t must be a finite time in seconds, got nan"):
        ctrl.command((0.0, 0.0, 0.0), math.nan)


def test_closed_loop_stops_the_robot_when_the_estimate_fails() -> None:
    class Broken(TruePose):
        calls = 0

        def pose(self, robot):  # type: ignore[no-untyped-def]
            Broken.calls += 1
            if Broken.calls > 5:
                raise RuntimeError("estimator died")
            return super().pose(robot)

    robot = SimRobot(start=(0.0, 0.0, 0.0), seed=0)
    ref = Reference.from_points([[0, 0], [1.0, 0]], speed=0.1)
    with pytest.raises(RuntimeError, match="estimator died"):
        run_closed_loop(robot, KanayamaTracker(), ref, pose_source=Broken())
    robot.sleep(1.0)  # the wheels were told to stop: the robot comes to rest
    x = robot.true_pose[0]
    robot.sleep(1.0)
    assert robot.true_pose[0] == x

