"""The thesis controllers: point following (section 4.4.1) and segment following (section 4.4.2).

Both follow the spline sampled at equal arc length (0.067 m in the thesis room, section 5.3.3).
Where the thesis leaves a detail open the choice is stated on the parameter.
"""

from __future__ import annotations

import math

import numpy as np

from trajopt._checks import positive
from trajopt.control.base import Controller
from trajopt.control.reference import Reference
from trajopt.errors import InvalidLimitsError
from trajopt.path import wrap
from trajopt.robot_model import THESIS_SPEED_MPS, Limits


class PointFollower(Controller):
    """Thesis point following, eq. 4.23-4.27 with the slow-down of Figure 4.13.

    The robot steers toward the next trajectory point: ``theta_e = atan2(y_n - y, x_n - x) - theta``
    (eq. 4.23-4.24, read as atan2), ``w_ref = K_prop theta_e`` (eq. 4.25) at ``V = V_ref``, which
    falls linearly to zero within ``dist_end`` of the last point.

    Parameters
    ----------
    v_ref : float
        Cruise speed, m/s (Table 5.7: 0.05).
    k_prop : float
        Heading gain (Table 5.7: 30).
    dist_end : float
        Slow-down distance to the last point, m (not given in the thesis; 0.1 m assumed).
    reach : float
        The next point becomes the target once the robot is within this distance of the current
        one or has passed it (its projection on the direction of travel lies beyond it). The thesis
        gives no rule; 0.1 m is assumed (1.5 sample spacings: with 0.05 m the simulated Pozyx noise
        makes K_prop = 30 chatter at the wheel limits and crawl), and the "passed" test
        keeps a noisy pose from circling back for a missed point.
    spacing : float
        Arc-length spacing of the followed points, m (0.067 m as in section 5.3.3).
    stop_tol : float
        Finished within this distance of the last point, or once past it, m.
    limits : Limits, optional

    Examples
    --------
    >>> ctrl = PointFollower()
    >>> ctrl.reset(Reference.from_points([[0, 0], [1, 0]], speed=0.05))
    >>> left, right = ctrl.command([0.0, 0.0, 0.0], 0.0)
    >>> round(left, 3), round(right, 3)
    (0.05, 0.05)
    """

    name = "point-following"

    def __init__(
        self,
        v_ref: float = THESIS_SPEED_MPS,
        k_prop: float = 30.0,
        dist_end: float = 0.1,
        reach: float = 0.1,
        spacing: float = 0.067,
        stop_tol: float = 0.02,
        limits: Limits | None = None,
    ) -> None:
        super().__init__(limits)
        self.v_ref = positive(v_ref, "v_ref")
        self.k_prop = positive(k_prop, "k_prop")
        self.dist_end = positive(dist_end, "dist_end")
        self.reach = positive(reach, "reach")
        self.spacing = positive(spacing, "spacing")
        self.stop_tol = positive(stop_tol, "stop_tol")


    def _start(self, reference: Reference) -> None:
        pts = reference.resample(self.spacing)
        self._points = pts[1:]
        self._ahead = np.diff(pts, axis=0)  # direction of travel into each point
        self._n = 0

    def _passed(self, n: int, x: float, y: float) -> bool:
        tx, ty = self._points[n]
        dx, dy = self._ahead[n]
        return (x - tx) * dx + (y - ty) * dy > 0

    def _control(
        self, ref: Reference, x: float, y: float, theta: float, t: float
    ) -> tuple[float, float]:
        last = len(self._points) - 1
        while self._n < last and (
            math.dist((x, y), self._points[self._n]) < self.reach or self._passed(self._n, x, y)
        ):
            self._n += 1
        tx, ty = self._points[self._n]
        d_end = math.dist((x, y), self._points[last])
        if self._n == last and (d_end < self.stop_tol or self._passed(last, x, y)):
            self.finished = True
            return 0.0, 0.0
        theta_e = wrap(math.atan2(ty - y, tx - x) - theta)
        return self.v_ref * min(1.0, d_end / self.dist_end), self.k_prop * theta_e


class SegmentFollower(Controller):
    """Thesis segment following, eq. 4.28-4.33.

    On segment n (from sample n to n+1, heading ``phi_n``): ``theta_error = theta - phi_n``,
    ``D_error = -(x - x_n) sin(phi_n) + (y - y_n) cos(phi_n)``,
    ``W = -k_theta theta_error - k_error D_error`` (D term sign flipped for negative speed), clipped
    to ``|W| <= pi/2``; ``V = Speed cos(W)`` for ``|W| < 4 pi / 9``, else ``0.2 Speed``. The robot
    moves to the next segment once its projection passes the end of the current one (the thesis
    does not say when it switches).

    Parameters
    ----------
    speed : float
        Signed maximum speed, m/s (Table 5.8: 0.05).
    k_theta, k_error : float
        Heading and lateral gains (Table 5.8: 10 and 20; the real robot used 6 and 22).
    spacing : float
        Arc-length spacing of the samples, m (0.067 m as in section 5.3.3).
    limits : Limits, optional

    Examples
    --------
    >>> ctrl = SegmentFollower()
    >>> ctrl.reset(Reference.from_points([[0, 0], [1, 0]], speed=0.05))
    >>> left, right = ctrl.command([0.0, 0.01, 0.0], 0.0)
    >>> bool(left > right)   # the path lies to the robot's right: turn right
    True
    """

    name = "segment-following"

    def __init__(
        self,
        speed: float = THESIS_SPEED_MPS,
        k_theta: float = 10.0,
        k_error: float = 20.0,
        spacing: float = 0.067,
        limits: Limits | None = None,
    ) -> None:
        super().__init__(limits)
        if not (math.isfinite(speed) and speed != 0.0):
            raise InvalidLimitsError(f"speed must be finite and non-zero, got {speed!r}")
        self.speed = float(speed)
        self.k_theta = positive(k_theta, "k_theta")
        self.k_error = positive(k_error, "k_error")
        self.spacing = positive(spacing, "spacing")

    def _start(self, reference: Reference) -> None:
        pts = reference.resample(self.spacing)
        self._a, d = pts[:-1], np.diff(pts, axis=0)
        self._phi = np.arctan2(d[:, 1], d[:, 0])
        self._len = np.hypot(d[:, 0], d[:, 1])
        self._n = 0

    def _control(
        self, ref: Reference, x: float, y: float, theta: float, t: float
    ) -> tuple[float, float]:
        while True:
            xn, yn = self._a[self._n]
            c, s = math.cos(self._phi[self._n]), math.sin(self._phi[self._n])
            if (x - xn) * c + (y - yn) * s < self._len[self._n]:
                break
            if self._n == len(self._phi) - 1:
                self.finished = True
                return 0.0, 0.0
            self._n += 1
        theta_error = wrap(theta - self._phi[self._n])
        d_error = -(x - xn) * s + (y - yn) * c
        sign = 1.0 if self.speed >= 0 else -1.0
        w = -self.k_theta * theta_error - sign * self.k_error * d_error
        w = max(-math.pi / 2, min(math.pi / 2, w))
        v = self.speed * math.cos(w) if abs(w) < 4 * math.pi / 9 else 0.2 * self.speed
        return v, w
