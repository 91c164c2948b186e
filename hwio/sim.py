"""A simulated robot behind the :class:`hwio.robot.Robot` interface.

The robot of the thesis (Table 3.1, section 3.2): a differential drive with two 1.8 degree steppers
on 0.10 m wheels, a Pozyx UWB tag with the error model of section 3.3 (eq. 3.8-3.10) and, for
re-planning, a forward range sensor that sees unknown box obstacles (section 5.2).

Model, integrated with a fixed step ``dt_s`` (finer than any control period):

* each wheel's speed follows the command within ``max_wheel_speed_mps`` and
  ``max_wheel_accel_mps2``;
* the stepper driver turns the speed into whole steps (a phase accumulator); the odometry counts the
  steps issued, while the ground moves ``steps * pi * d_true / steps_per_rev`` times an optional
  random slip factor, so unequal wheel diameters, a wrong track width and slip show up as
  systematic and random odometry errors;
* the pose moves along the exact arc of the two wheel displacements (eq. 3.4-3.6);
* a UWB fix every ``1 / uwb_rate_hz`` seconds: the true position plus the mean error of eq. 3.8-3.9
  plus Gaussian noise of covariance R (eq. 3.10), and with probability ``uwb_outlier_prob`` a
  non-line-of-sight spike; anchor ranges (Table 5.11 anchors) come at the same instants;
* an optional Geiger-Muller counter: an injected ``count_rate(x, y)`` gives the true count rate
  (counts/s) at the robot's position; each step adds ``m(n) dt`` to the expected recorded counts,
  with the dead-time loss ``m = n / (1 + n tau)`` (non-paralysable) or ``m = n exp(-n tau)``
  (paralysable), and :meth:`SimRobot.read_geiger` draws the counts accumulated since the previous
  reading from a Poisson law (sums of independent Poisson counts are Poisson, so drawing at the
  readings rather than at each step gives the same law and costs one draw per reading).

Track width: Table 3.1 gives the body width 0.28 m and the wheel thickness 0.025 m but not b. With
the wheels flush with the body sides the contact points are one wheel thickness closer than the
body edges, so b = 0.28 - 0.025 = 0.255 m is assumed.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hwio.errors import ConfigError
from hwio.pozyx import THESIS_ANCHORS
from hwio.robot import (
    THESIS_STEPS_PER_REV,
    THESIS_TRACK_WIDTH_M,
    THESIS_WHEEL_DIAMETER_M,
    AnchorRange,
    GeigerReading,
    OdometryReading,
    Robot,
    UwbFix,
)

#: Mean Pozyx error of eq. 3.8-3.9, metres.
THESIS_UWB_BIAS_M = (-0.074, -0.013)
#: Pozyx noise covariance R of eq. 3.10, m^2.
THESIS_UWB_COV_M2 = ((0.0015, 0.0002), (0.0002, 0.0005))

Box = tuple[float, float, float, float]
FAULT_KINDS = ("uwb_outage", "uwb_outliers", "board_reset", "link_loss", "gm_silent")
WATCHDOG_S = 0.5
"""The motor board's watchdog (HARDWARE.md): with no command for this long, the wheels stop."""
#: Anchor ranges :meth:`SimRobot.read_ranges` keeps between two reads, the newest (10 s of
#: four anchors at 10 Hz).
RANGES_KEPT = 400


class SimConfigError(ConfigError):
    """A simulator parameter or argument is out of its valid range."""


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise SimConfigError(f"{name} must be a positive finite number, got {value!r}")


def _non_negative(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0):
        raise SimConfigError(f"{name} must be a non-negative finite number, got {value!r}")


@dataclass(frozen=True)
class Fault:
    """A fault the simulated robot suffers from ``start_s`` for ``duration_s`` (simulated time).

    ``kind`` is one of :data:`FAULT_KINDS`:

    * ``uwb_outage``: no UWB fix and no anchor range;
    * ``uwb_outliers``: every fix is a non-line-of-sight spike (``uwb_outlier_std_m``);
    * ``board_reset``: the motor board restarts at ``start_s``: the wheels stop, its step counts
      start again from 0, and commands are lost while it boots (``duration_s``);
    * ``link_loss``: no command reaches the board; its watchdog stops the wheels after
      :data:`WATCHDOG_S`;
    * ``gm_silent``: the Geiger-Muller tube gives no counts.

    Examples
    --------
    >>> Fault("uwb_outage", start_s=30.0, duration_s=10.0).active(35.0)
    True
    """

    kind: str
    start_s: float
    duration_s: float

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise SimConfigError(f"fault kind must be one of {FAULT_KINDS}, got {self.kind!r}")
        _non_negative("start_s", self.start_s)
        _positive("duration_s", self.duration_s)

    def active(self, t: float) -> bool:
        """True at time ``t`` while the fault lasts."""
        return self.start_s <= t < self.start_s + self.duration_s


@dataclass(frozen=True)
class SimParams:
    """Parameters of :class:`SimRobot`; every value is checked when the object is made.

    Attributes
    ----------
    track_width_m, wheel_diameter_m, steps_per_rev
        Nominal geometry, what the robot's software believes (Table 3.1; b assumed 0.255 m).
    true_track_width_m : float or None
        The actual track width; None means equal to the nominal one (a "wrong b" otherwise).
    left_diameter_scale, right_diameter_scale : float
        Actual wheel diameter over nominal (unequal wheel diameters when they differ).
    slip_std : float
        Relative standard deviation of the random slip applied to each wheel's travel per step.
    max_wheel_speed_mps, max_wheel_accel_mps2 : float
        Wheel surface speed and acceleration limits.
    dt_s : float
        Fixed integration step, seconds.
    uwb_rate_hz : float
        UWB fix (and anchor range) rate.
    uwb_bias_m, uwb_cov_m2
        Mean error and covariance of a UWB fix (eq. 3.8-3.10).
    uwb_outlier_prob, uwb_outlier_std_m : float
        Probability of a non-line-of-sight spike per fix and its standard deviation per axis.
    uwb_noise_dof : float or None
        Heavier tails: the fix noise is Student-t with this many degrees of freedom (> 2) and scale
        matrix ``uwb_cov_m2`` (covariance ``dof / (dof - 2)`` times it); None: Gaussian.
    uwb_turn_noise : float
        Noise that grows with the turn rate, as the thesis observed on the real Pozyx: extra
        Gaussian noise of standard deviation ``uwb_turn_noise * |w|`` metres per axis, ``w`` the
        true turn rate in rad/s (0: none).
    anchors : dict
        Anchor id -> (x, y), metres (Table 5.11).
    range_std_m : float
        Standard deviation of an anchor range, metres.
    body_radius_m : float
        Radius of the circle around the robot centre used for collisions (half the body diagonal).
    range_max_m : float
        Reach of the forward range sensor, metres.

    Examples
    --------
    >>> SimParams(left_diameter_scale=1.002).right_diameter_scale
    1.0
    """

    track_width_m: float = THESIS_TRACK_WIDTH_M
    wheel_diameter_m: float = THESIS_WHEEL_DIAMETER_M
    steps_per_rev: int = THESIS_STEPS_PER_REV
    true_track_width_m: float | None = None
    left_diameter_scale: float = 1.0
    right_diameter_scale: float = 1.0
    slip_std: float = 0.0
    max_wheel_speed_mps: float = 0.20
    max_wheel_accel_mps2: float = 0.50
    dt_s: float = 0.005
    uwb_rate_hz: float = 10.0
    uwb_bias_m: tuple[float, float] = THESIS_UWB_BIAS_M
    uwb_cov_m2: tuple[tuple[float, float], tuple[float, float]] = THESIS_UWB_COV_M2
    uwb_outlier_prob: float = 0.0
    uwb_outlier_std_m: float = 0.5
    uwb_noise_dof: float | None = None
    uwb_turn_noise: float = 0.0
    anchors: dict[int, tuple[float, float]] = field(
        default_factory=lambda: {a.anchor_id: (a.x, a.y) for a in THESIS_ANCHORS})
    range_std_m: float = 0.05
    body_radius_m: float = 0.224
    range_max_m: float = 1.5

    def __post_init__(self) -> None:
        for name in (
            "track_width_m", "wheel_diameter_m", "left_diameter_scale", "right_diameter_scale",
            "max_wheel_speed_mps", "max_wheel_accel_mps2", "dt_s", "uwb_rate_hz", "range_max_m",
        ):
            _positive(name, getattr(self, name))
        if self.uwb_noise_dof is not None and not (
            math.isfinite(self.uwb_noise_dof) and self.uwb_noise_dof > 2
        ):
            raise SimConfigError(
                f"uwb_noise_dof must be a finite number > 2 or None, got {self.uwb_noise_dof!r}"
            )
        for name in (
            "slip_std", "uwb_outlier_std_m", "range_std_m", "body_radius_m", "uwb_turn_noise",
        ):
            _non_negative(name, getattr(self, name))
        if self.true_track_width_m is not None:
            _positive("true_track_width_m", self.true_track_width_m)
        if not (isinstance(self.steps_per_rev, int) and self.steps_per_rev > 0):
            raise SimConfigError(
                f"steps_per_rev must be a positive int, got {self.steps_per_rev!r}"
            )
        if not 0.0 <= self.uwb_outlier_prob <= 1.0:
            raise SimConfigError(
                f"uwb_outlier_prob must lie in [0, 1], got {self.uwb_outlier_prob!r}"
            )
        cov = np.asarray(self.uwb_cov_m2, dtype=float)
        if cov.shape != (2, 2) or not np.allclose(cov, cov.T) or min(np.linalg.eigvalsh(cov)) < 0:
            raise SimConfigError(
                f"uwb_cov_m2 must be a symmetric positive semi-definite 2x2 matrix, "
                f"got {cov.tolist()}"
            )

    @property
    def step_m(self) -> float:
        """Nominal wheel travel per motor step, metres."""
        return math.pi * self.wheel_diameter_m / self.steps_per_rev


@dataclass
class _Wheel:
    """One stepper wheel: speed state, step phase accumulator and cumulative step count."""

    step_true_m: float
    speed: float = 0.0
    command: float = 0.0
    phase: float = 0.0
    steps: int = 0

    def advance(self, dt: float, accel: float, step_m: float) -> int:
        """Move the speed toward the command, issue the steps due in ``dt``; return them."""
        delta = self.command - self.speed
        limit = accel * dt
        self.speed += max(-limit, min(limit, delta))
        # Truncation toward zero keeps the step counts of opposite speeds exactly opposite.
        before = math.trunc(self.phase)
        self.phase += self.speed * dt / step_m
        issued = math.trunc(self.phase) - before
        self.steps += issued
        return issued


class SimRobot(Robot):
    """Simulated thesis robot; :meth:`sleep` advances the simulation.

    Parameters
    ----------
    params : SimParams, optional
        Model parameters; the defaults are the thesis robot with perfect odometry and no outliers.
    start : array_like, shape (3,)
        Initial true pose ``[x, y, theta]`` (the thesis start state by default).
    obstacles : sequence of (xmin, ymin, xmax, ymax)
        Unknown box obstacles: they stop the robot and are seen by :meth:`forward_range`.
    seed : int, numpy.random.Generator or None
        Seed of the UWB noise, the slip and the Geiger counts.
    count_rate : callable (x, y) -> float, optional
        True count rate in counts/s of a Geiger-Muller counter at the robot's position (for example
        from a radiation model); None means the robot has no counter.
    dead_time_s : float
        The counter's dead time, seconds.
    paralysable : bool
        Paralysable dead time instead of the non-paralysable default.
    faults : sequence of Fault
        Faults injected on a schedule (UWB outages and outlier bursts, a motor-board reset, a
        link loss, a silent counter).

    Examples
    --------
    >>> robot = SimRobot(start=(0.0, 0.0, 0.0), seed=1)
    >>> robot.set_wheel_speeds(0.1, 0.1)
    >>> robot.sleep(1.0)
    >>> round(float(robot.true_pose[0]), 1)
    0.1
    >>> counter = SimRobot(count_rate=lambda x, y: 50.0, seed=1)
    >>> counter.sleep(2.0)
    >>> 60 < counter.read_geiger().counts < 140
    True
    """

    def __init__(
        self,
        params: SimParams | None = None,
        start: ArrayLike = (0.67, 0.67, math.pi / 2),
        obstacles: list[Box] | tuple[Box, ...] = (),
        seed: int | np.random.Generator | None = None,
        count_rate: Callable[[float, float], float] | None = None,
        dead_time_s: float = 0.0,
        paralysable: bool = False,
        faults: list[Fault] | tuple[Fault, ...] = (),
    ) -> None:
        _non_negative("dead_time_s", dead_time_s)
        if not all(isinstance(f, Fault) for f in faults):
            raise SimConfigError(f"faults must be Fault records, got {faults!r}")
        self.faults = tuple(faults)
        self._resets_done = 0
        self.params = params if params is not None else SimParams()
        p = self.params
        pose = np.asarray(start, dtype=float)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise SimConfigError(f"start must be a finite [x, y, theta], got {pose.tolist()}")
        self.track_width_m = p.track_width_m
        self.wheel_diameter_m = p.wheel_diameter_m
        self.steps_per_rev = p.steps_per_rev
        self._rng = np.random.default_rng(seed)
        self._b_true = p.true_track_width_m if p.true_track_width_m is not None else p.track_width_m
        self._left = _Wheel(p.step_m * p.left_diameter_scale)
        self._right = _Wheel(p.step_m * p.right_diameter_scale)
        self._x, self._y, self._theta = (float(v) for v in pose)
        self._ticks = 0
        self._obstacles: list[Box] = []
        for box in obstacles:
            self.add_obstacle(box)
        self._collided = False
        self._uwb_period_ticks = max(1, round(1.0 / (p.uwb_rate_hz * p.dt_s)))
        self._chol = np.linalg.cholesky(np.asarray(p.uwb_cov_m2) + 1e-15 * np.eye(2))
        self._uwb: UwbFix | None = None
        # the newest only: a mission that fuses the fixes never reads the ranges
        self._ranges: deque[AnchorRange] = deque(maxlen=RANGES_KEPT)
        self._count_rate = count_rate
        self._dead_time_s = float(dead_time_s)
        self._paralysable = paralysable
        self._expected_counts = 0.0
        self._counts = 0

    real_time = False
    simulated = True

    # --- Robot interface -------------------------------------------------------------------
    def set_wheel_speeds(self, left_mps: float, right_mps: float) -> None:
        """Command the wheel speeds; values beyond ``max_wheel_speed_mps`` are clipped, a value
        that is not finite stops the wheels and raises :class:`SimConfigError` (as the motor board
        and :class:`~hwio.hardware.HardwareRobot` do)."""
        for name, value in (("left_mps", left_mps), ("right_mps", right_mps)):
            if not math.isfinite(value):
                self._left.command = self._right.command = 0.0
                raise SimConfigError(f"{name} must be finite, got {value!r}")
        if self._faulty("board_reset", "link_loss"):
            return  # the command never reaches a working board
        vmax = self.params.max_wheel_speed_mps
        self._left.command = max(-vmax, min(vmax, float(left_mps)))
        self._right.command = max(-vmax, min(vmax, float(right_mps)))

    def read_odometry(self) -> OdometryReading:
        """Cumulative steps issued to each wheel (what the motor board counts)."""
        return OdometryReading(self.time(), self._left.steps, self._right.steps)

    def read_uwb(self) -> UwbFix | None:
        """The newest UWB fix not yet read, or None."""
        fix, self._uwb = self._uwb, None
        return fix

    def read_ranges(self) -> list[AnchorRange]:
        """Anchor ranges measured since the last call (the newest :data:`RANGES_KEPT`)."""
        ranges = list(self._ranges)
        self._ranges.clear()
        return ranges

    def read_geiger(self) -> GeigerReading | None:
        """Cumulative counts since the start, or None without a ``count_rate``."""
        if self._count_rate is None:
            return None
        if self._faulty("gm_silent"):
            self._expected_counts = 0.0
        self._counts += int(self._rng.poisson(self._expected_counts))
        self._expected_counts = 0.0
        return GeigerReading(self.time(), self._counts)

    def time(self) -> float:
        """Simulated time, seconds."""
        return self._ticks * self.params.dt_s

    def sleep(self, seconds: float) -> None:
        """Advance the simulation by ``seconds`` (rounded to whole integration steps)."""
        _non_negative("seconds", seconds)
        for _ in range(round(seconds / self.params.dt_s)):
            self._step()

    def take_collision(self) -> bool:
        """Whether the body hit an obstacle since the last call (the flag is cleared)."""
        hit, self._collided = self._collided, False
        return hit

    # --- simulation-only ---------------------------------------------------------------------
    @property
    def true_pose(self) -> NDArray[np.float64]:
        """The true pose ``[x, y, theta]`` (theta wrapped to (-pi, pi]), for evaluation."""
        return np.array([self._x, self._y, _wrap(self._theta)])

    def add_obstacle(self, box: Box) -> None:
        """Place an unknown box obstacle ``(xmin, ymin, xmax, ymax)``."""
        xmin, ymin, xmax, ymax = (float(v) for v in box)
        if not (xmin < xmax and ymin < ymax):
            raise SimConfigError(f"box must satisfy xmin < xmax and ymin < ymax, got {box!r}")
        self._obstacles.append((xmin, ymin, xmax, ymax))

    def forward_range(self) -> float:
        """Distance from the robot centre along its heading to the nearest obstacle.

        Returns ``math.inf`` when nothing lies within ``range_max_m``.
        """
        c, s = math.cos(self._theta), math.sin(self._theta)
        best = math.inf
        for box in self._obstacles:
            best = min(best, _ray_box(self._x, self._y, c, s, box))
        return best if best <= self.params.range_max_m else math.inf

    # --- internals ----------------------------------------------------------------------------
    def _faulty(self, *kinds: str) -> bool:
        t = self.time()
        return any(f.kind in kinds and f.active(t) for f in self.faults)

    def _apply_faults(self) -> None:
        t = self.time()
        resets = [f for f in self.faults if f.kind == "board_reset" and f.start_s <= t]
        if len(resets) > self._resets_done:  # the board restarts: wheels stop, counts from 0
            self._resets_done = len(resets)
            for wheel in (self._left, self._right):
                wheel.command = wheel.speed = wheel.phase = 0.0
                wheel.steps = 0
        for f in self.faults:
            if f.kind == "link_loss" and f.active(t) and t - f.start_s >= WATCHDOG_S:
                self._left.command = self._right.command = 0.0

    def _step(self) -> None:
        p = self.params
        if self.faults:
            self._apply_faults()
        dl = self._left.advance(p.dt_s, p.max_wheel_accel_mps2, p.step_m) * self._left.step_true_m
        dr = self._right.advance(p.dt_s, p.max_wheel_accel_mps2, p.step_m) * self._right.step_true_m
        if p.slip_std > 0 and (dl or dr):
            slip = self._rng.normal(0.0, p.slip_std, 2)
            dl *= 1.0 + slip[0]
            dr *= 1.0 + slip[1]
        self._move(dl, dr)
        if self._count_rate is not None:
            rate = self._recorded_rate(self._count_rate(self._x, self._y))
            self._expected_counts += rate * p.dt_s
        self._ticks += 1
        if self._ticks % self._uwb_period_ticks == 0:
            self._measure()

    def _recorded_rate(self, true_rate: float) -> float:
        """Mean recorded count rate: the true rate less the dead-time losses."""
        n = float(true_rate)
        if not (math.isfinite(n) and n >= 0):
            raise SimConfigError(f"count_rate must return a non-negative finite rate, got {n!r}")
        tau = self._dead_time_s
        return n * math.exp(-n * tau) if self._paralysable else n / (1.0 + n * tau)

    def _move(self, dl: float, dr: float) -> None:
        if dl == 0.0 and dr == 0.0:
            return
        ds, dth = (dl + dr) / 2.0, (dr - dl) / self._b_true
        # Exact arc: the chord of length 2 R sin(dth/2) points along the mean heading.
        chord = ds if abs(dth) < 1e-12 else 2.0 * ds / dth * math.sin(dth / 2.0)
        mid = self._theta + dth / 2.0
        x, y = self._x + chord * math.cos(mid), self._y + chord * math.sin(mid)
        if self._blocked(x, y):
            self._collided = True
            return
        self._x, self._y, self._theta = x, y, self._theta + dth

    def _blocked(self, x: float, y: float) -> bool:
        r = self.params.body_radius_m
        for xmin, ymin, xmax, ymax in self._obstacles:
            dx = max(xmin - x, 0.0, x - xmax)
            dy = max(ymin - y, 0.0, y - ymax)
            if dx * dx + dy * dy < r * r:
                return True
        return False

    def _measure(self) -> None:
        p, t = self.params, self.time()
        if self._faulty("uwb_outage"):
            return
        noise = self._chol @ self._rng.standard_normal(2)
        # the extra draws happen only when a knob is set, so default runs keep their numbers
        if p.uwb_noise_dof is not None:
            noise = noise * math.sqrt(p.uwb_noise_dof / self._rng.chisquare(p.uwb_noise_dof))
        if p.uwb_turn_noise > 0:
            w = (self._right.speed - self._left.speed) / self._b_true
            noise = noise + self._rng.normal(0.0, p.uwb_turn_noise * abs(w), 2)
        if self._faulty("uwb_outliers") or (
            p.uwb_outlier_prob > 0 and self._rng.random() < p.uwb_outlier_prob
        ):
            noise = noise + self._rng.normal(0.0, p.uwb_outlier_std_m, 2)
        ex, ey = float(noise[0]), float(noise[1])
        self._uwb = UwbFix(t, self._x + p.uwb_bias_m[0] + ex, self._y + p.uwb_bias_m[1] + ey)
        for anchor_id, (ax, ay) in p.anchors.items():
            d = math.hypot(self._x - ax, self._y - ay) + float(self._rng.normal(0.0, p.range_std_m))
            self._ranges.append(AnchorRange(t, anchor_id, max(d, 0.0)))


def _wrap(angle: float) -> float:
    """Wrap to (-pi, pi]."""
    a = math.remainder(angle, 2.0 * math.pi)
    return math.pi if a == -math.pi else a


def _ray_box(x: float, y: float, c: float, s: float, box: Box) -> float:
    """Distance along the ray (x, y) + t (c, s), t >= 0, to the box (slab method); inf if missed."""
    t_near, t_far = 0.0, math.inf
    for origin, direction, lo, hi in ((x, c, box[0], box[2]), (y, s, box[1], box[3])):
        if abs(direction) < 1e-15:
            if not lo <= origin <= hi:
                return math.inf
            continue
        t1, t2 = (lo - origin) / direction, (hi - origin) / direction
        t_near, t_far = max(t_near, min(t1, t2)), min(t_far, max(t1, t2))
    return t_near if t_near <= t_far else math.inf
