"""Trackers stronger than the thesis controllers.

* :class:`KanayamaTracker`: the time-varying Lyapunov tracker of Kanayama et al. (1990), which
  follows the reference pose *and* its speed and turn rate (feed-forward), so curves cost no lag.
* :class:`PurePursuit`: regulated pure pursuit (Macenski et al., 2023) with the lookahead measured
  along the path from the robot's projection, and speed reduced in tight curves and at the goal.
"""

from __future__ import annotations

import math

from trajopt._checks import positive
from trajopt.control.base import Controller
from trajopt.control.reference import Reference
from trajopt.path import wrap
from trajopt.robot_model import THESIS_SPEED_MPS, Limits


class KanayamaTracker(Controller):
    """Kanayama time-varying tracker.

    With the error of the reference pose in the robot frame ``(e_x, e_y, e_theta)`` and the
    reference speed ``v_r`` and turn rate ``w_r`` at time ``t``:
    ``v = v_r cos(e_theta) + k_x e_x`` and ``w = w_r + v_r (k_y e_y + k_theta sin(e_theta))``.
    Linearised about the reference the lateral error obeys
    ``e_y'' + v_r k_theta e_y' + v_r^2 k_y e_y = 0``: the defaults give a natural frequency of
    ``v_r sqrt(k_y)`` = 0.5 rad/s at 0.05 m/s, critically damped.

    Parameters
    ----------
    k_x : float
        Along-track gain, 1/s.
    k_y : float
        Lateral gain, 1/m^2.
    k_theta : float
        Heading gain, 1/m.
    stop_tol : float
        Finished once the reference has ended and the robot is this close to its end, m.
    settle_s : float
        Finished at the latest this long after the reference ends, s.
    limits : Limits, optional

    Examples
    --------
    >>> ctrl = KanayamaTracker()
    >>> ctrl.reset(Reference.from_points([[0, 0], [1, 0]], speed=0.05))
    >>> [round(v, 3) for v in ctrl.command([0.0, 0.0, 0.0], 0.0)]
    [0.05, 0.05]
    """

    name = "kanayama"

    def __init__(
        self,
        k_x: float = 1.0,
        k_y: float = 100.0,
        k_theta: float = 20.0,
        stop_tol: float = 0.01,
        settle_s: float = 10.0,
        limits: Limits | None = None,
    ) -> None:
        super().__init__(limits)
        self.k_x = positive(k_x, "k_x")
        self.k_y = positive(k_y, "k_y")
        self.k_theta = positive(k_theta, "k_theta")
        self.stop_tol = positive(stop_tol, "stop_tol")
        self.settle_s = positive(settle_s, "settle_s", allow_zero=True)

    def _start(self, reference: Reference) -> None:
        pass

    def _control(
        self, ref: Reference, x: float, y: float, theta: float, t: float
    ) -> tuple[float, float]:
        if t >= ref.duration and (
            math.dist((x, y), ref.end) < self.stop_tol or t >= ref.duration + self.settle_s
        ):
            self.finished = True
            return 0.0, 0.0
        xr, yr, thr, vr, wr = ref.state(t)
        c, s = math.cos(theta), math.sin(theta)
        ex = c * (xr - x) + s * (yr - y)
        ey = -s * (xr - x) + c * (yr - y)
        eth = wrap(thr - theta)
        v = vr * math.cos(eth) + self.k_x * ex
        w = wr + vr * (self.k_y * ey + self.k_theta * math.sin(eth))
        return v, w


class PurePursuit(Controller):
    """Regulated pure pursuit with an along-path lookahead.

    The robot's progress ``s`` is its projection on the path, searched in a window ahead of the
    last one so it never jumps to a nearby later pass; the goal point lies ``lookahead`` metres of
    arc further. The arc through it has curvature ``kappa = 2 l_y / (l_x^2 + l_y^2)`` (goal in the
    robot frame); the speed drops in proportion where the arc radius is below ``min_radius`` and
    within ``slow_dist`` of the end, and ``w = v kappa``.

    Parameters
    ----------
    speed : float
        Cruise speed, m/s.
    lookahead : float
        Lookahead along the path, m. Shorter cuts corners less (the steady offset on a circle of
        radius R is about ``lookahead^2 / (2 R)``) but reacts more to pose noise.
    min_radius : float
        Arc radius below which the speed is reduced, m.
    slow_dist : float
        Distance to the end over which the speed ramps down, m.
    stop_tol : float
        Finished once the robot's projection is this close to the end of the path, m.
    limits : Limits, optional

    Examples
    --------
    >>> ctrl = PurePursuit()
    >>> ctrl.reset(Reference.from_points([[0, 0], [1, 0]], speed=0.05))
    >>> [round(v, 3) for v in ctrl.command([0.0, 0.0, 0.0], 0.0)]
    [0.05, 0.05]
    """

    name = "pure-pursuit"

    def __init__(
        self,
        speed: float = THESIS_SPEED_MPS,
        lookahead: float = 0.05,
        min_radius: float = 0.2,
        slow_dist: float = 0.05,
        stop_tol: float = 0.01,
        limits: Limits | None = None,
    ) -> None:
        super().__init__(limits)
        self.speed = positive(speed, "speed")
        self.lookahead = positive(lookahead, "lookahead")
        self.min_radius = positive(min_radius, "min_radius", allow_zero=True)
        self.slow_dist = positive(slow_dist, "slow_dist")
        self.stop_tol = positive(stop_tol, "stop_tol")

    def _start(self, reference: Reference) -> None:
        self._s = 0.0

    def _control(
        self, ref: Reference, x: float, y: float, theta: float, t: float
    ) -> tuple[float, float]:
        self._s = ref.project((x, y), self._s - 0.05, self._s + 4 * self.lookahead)
        remaining = math.dist((x, y), ref.end)
        if ref.length - self._s < self.stop_tol:
            self.finished = True
            return 0.0, 0.0
        gx, gy = ref.at_arc(self._s + self.lookahead)
        c, s = math.cos(theta), math.sin(theta)
        lx = c * (gx - x) + s * (gy - y)
        ly = -s * (gx - x) + c * (gy - y)
        kappa = 2.0 * ly / max(lx * lx + ly * ly, 1e-12)
        v = self.speed
        if abs(kappa) * self.min_radius > 1.0:
            v /= abs(kappa) * self.min_radius
        if ref.length - self._s < self.slow_dist:
            v *= max(remaining / self.slow_dist, 0.1)
        return v, v * kappa
