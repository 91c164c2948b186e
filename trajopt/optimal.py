"""Minimum-time trajectories of the unicycle model with CasADi and IPOPT.

The robot's state is ``(x, y, theta, v_l, v_r)`` and its controls are the wheel accelerations
``(a_l, a_r)``, constant on each of ``n`` intervals per waypoint-to-waypoint phase; each interval
has its own free length, so a few intervals can hold a bang-coast-bang speed profile. With constant
wheel accelerations the wheel speeds are linear in time and the heading is quadratic, both
integrated exactly; the position is integrated with composite Simpson. Then the wheel limits are
plain bounds, met exactly at the knots and so everywhere between them:
``|v +- w b/2| <= wheel_speed`` and ``|a +- alpha b/2| <= wheel_accel``.

The knot that ends phase ``k`` must lie within ``tolerance`` of waypoint ``k + 1`` (the first knot
is the first waypoint itself, at rest, with the spline's heading), the robot ends at rest, and,
given a grid, every knot of phase ``k`` stays inside the box of the two free cells that phase joins
(:func:`trajopt.segment_boxes`), shrunk by ``margin``. The objective is the total time plus an
optional weight on the change of wheel acceleration (a jerk penalty). IPOPT starts from the
time-parametrised thesis spline.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt._checks import as_waypoints, positive
from trajopt.corridor import GridLike, on_free_cells, segment_boxes
from trajopt.errors import InfeasibleError, InvalidLimitsError
from trajopt.robot_model import Limits, body_velocity
from trajopt.spline import thesis_spline
from trajopt.timing import time_parametrize
from trajopt.trajectory import Trajectory

FloatArray = NDArray[np.float64]
_SUBSTEPS = 8
_LIMIT_TOL = 1e-6
logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class OptimalResult:
    """What :func:`optimal_trajectory` found.

    Attributes
    ----------
    trajectory : Trajectory
        What the robot drives under the optimal controls, integrated independently of the NLP
        (:func:`integrate_controls`, knots every 1/8 interval).
    states : ndarray, shape (N + 1, 5)
        ``x, y, theta, v_l, v_r`` at the knots.
    controls : ndarray, shape (N, 2)
        Wheel accelerations ``a_l, a_r`` on each interval.
    dt : ndarray, shape (N,)
        Interval lengths in seconds.
    status : str
        IPOPT's return status (``"Solve_Succeeded"`` when it converged).
    iterations : int
        IPOPT iterations.
    solve_time_s : float
        Wall time of building and solving the NLP.
    warm_start : Trajectory
        The spline trajectory the solver started from.
    """

    trajectory: Trajectory
    states: FloatArray
    controls: FloatArray
    dt: FloatArray
    status: str
    iterations: int
    solve_time_s: float
    warm_start: Trajectory = field(repr=False)

    @property
    def duration(self) -> float:
        """Total time of the optimised trajectory."""
        return float(self.dt.sum())


def optimal_trajectory(
    waypoints: ArrayLike,
    tolerance: float = 0.05,
    limits: Limits | None = None,
    grid: GridLike | None = None,
    *,
    intervals_per_segment: int = 3,
    margin: float = 0.02,
    jerk_weight: float = 0.0,
    start_heading: float | None = None,
    panels: int = 2,
    max_iter: int = 500,
    time_limit: float | None = None,
) -> OptimalResult:
    """Minimum-time trajectory through ``waypoints`` (each within ``tolerance``, in order).

    Parameters
    ----------
    waypoints : array_like, shape (k, 2)
        The route in metres; the robot starts at rest on the first waypoint.
    tolerance : float
        Largest allowed distance (m) from each later waypoint to the knot that visits it.
    limits : Limits, optional
        Wheel speed and acceleration limits (and optional ``|v|``, ``|w|`` caps).
    grid : grid-like, optional
        Keep each phase inside the free cells it joins; waypoints must then be 4-adjacent cells.
    intervals_per_segment : int
        Control intervals per waypoint-to-waypoint phase.
    margin : float
        Distance kept from the edge of the corridor boxes (m), for the motion between knots.
    jerk_weight : float
        Weight on the squared change of wheel acceleration between intervals (0: pure minimum
        time).
    start_heading : float, optional
        Initial heading; the spline's (eq. 4.22) by default.
    panels : int
        Simpson panels per interval for the position integral in the NLP.
    max_iter : int
        IPOPT iteration limit.
    time_limit : float, optional
        IPOPT wall-time limit (s). On either limit the last iterate is returned if, integrated,
        it meets every constraint (``status`` then names the limit); otherwise the spline warm
        start, which always does, with ``status`` ``"fallback-spline (<IPOPT status>)"``.

    Raises
    ------
    InfeasibleError
        If IPOPT converges but its controls, integrated, break a constraint (a waypoint missed,
        a limit exceeded by more than 1e-6, a free cell left, not ending at rest): the
        discretisation is too coarse.

    Examples
    --------
    >>> res = optimal_trajectory([[0, 0], [1, 0], [1, 1]], tolerance=0.05)
    >>> res.status, res.duration < 12
    ('Solve_Succeeded', True)
    """
    p = as_waypoints(waypoints)
    limits = Limits() if limits is None else limits
    if not isinstance(limits, Limits):
        raise InvalidLimitsError(f"limits must be a trajopt.Limits, got {type(limits).__name__}")
    tolerance = positive(tolerance, "tolerance")
    jerk_weight = positive(jerk_weight, "jerk_weight", allow_zero=True)
    if time_limit is not None:
        time_limit = positive(time_limit, "time_limit")
    if not (isinstance(intervals_per_segment, int) and intervals_per_segment >= 1):
        raise InvalidLimitsError(
            f"intervals_per_segment must be an int >= 1, got {intervals_per_segment!r}"
        )
    boxes = None if grid is None else segment_boxes(grid, p, margin=margin)
    t0 = time.perf_counter()
    spline = thesis_spline(p, grid=grid)
    warm = time_parametrize(spline.path(), limits)
    heading0 = float(spline.heading_out[0] if start_heading is None else start_heading)
    n = intervals_per_segment
    nlp = _Nlp(p, n, limits, heading0, tolerance, boxes, panels, jerk_weight)
    states, controls, dts, stats = nlp.solve(warm, max_iter, time_limit)
    b = limits.track_width
    t_fine, fine = integrate_controls(states[0], controls, dts, b, substeps=_SUBSTEPS)
    problems = _violations(fine, controls, dts, p, n * _SUBSTEPS, tolerance, limits, grid)
    status = str(stats["return_status"])
    elapsed = time.perf_counter() - t0
    logger.debug("optimal_trajectory: %s in %d iterations, %.3f s", status,
                 stats["iter_count"], elapsed)
    if problems and stats["success"]:
        raise InfeasibleError(
            f"optimal_trajectory: IPOPT converged but its controls, integrated, break: "
            f"{'; '.join(problems)}; raise intervals_per_segment or panels"
        )
    if problems:  # anytime: the spline warm start is feasible, so it is the best so far
        logger.warning("optimal_trajectory: %s with an infeasible iterate; returning the spline",
                       status)
        return _fallback(warm, f"fallback-spline ({status})", int(stats["iter_count"]), elapsed)
    v, w = body_velocity(fine[:, 3], fine[:, 4], b)
    driven = Trajectory(t_fine, fine[:, 0], fine[:, 1], fine[:, 2], v, w, track_width=b,
                        waypoint_times=t_fine[:: n * _SUBSTEPS])
    return OptimalResult(
        trajectory=driven,
        states=states,
        controls=controls,
        dt=dts,
        status=status,
        iterations=int(stats["iter_count"]),
        solve_time_s=elapsed,
        warm_start=warm,
    )


class _Nlp:
    """The minimum-time NLP of :func:`optimal_trajectory` (CasADi Opti): per interval j (in phase
    j // n) the state (x, y, theta, v_left, v_right) at its start, constant wheel accelerations
    and its own length; waypoints reached within the tolerance at phase ends, limits, corridor
    boxes, rest at both ends."""

    def __init__(self, p: NDArray[np.float64], n: int, limits: Limits, heading0: float,
                 tolerance: float, boxes: NDArray[np.float64] | None, panels: int,
                 jerk_weight: float) -> None:
        import casadi as ca

        self.n = n
        self.total = total = n * (len(p) - 1)
        b = limits.track_width
        self.opti = opti = ca.Opti()
        self.X = X = opti.variable(5, total + 1)
        self.U = U = opti.variable(2, total)
        self.dt = dt = opti.variable(1, total)  # interval j lies in phase j // n
        xk, yk, thk, vl, vr = (X[i, :-1] for i in range(5))
        al, ar = U[0, :], U[1, :]
        dx, dy, theta_end = _interval_motion(thk, vl, vr, al, ar, dt, b, panels, ca.cos, ca.sin)
        opti.subject_to(X[0, 1:] == xk + dx)
        opti.subject_to(X[1, 1:] == yk + dy)
        opti.subject_to(X[2, 1:] == theta_end)
        opti.subject_to(X[3, 1:] == vl + al * dt)
        opti.subject_to(X[4, 1:] == vr + ar * dt)

        opti.subject_to(X[:, 0] == ca.DM([p[0, 0], p[0, 1], heading0, 0.0, 0.0]))
        opti.subject_to(X[3:, -1] == 0)
        at_wp = X[:2, n::n]
        # aim inside the tolerance by `slack`: the NLP's Simpson positions drift from the exact
        # integral by well under a millimetre over a tour; the result is checked exactly after
        slack = min(0.1 * tolerance, 0.005)
        opti.subject_to(ca.sum1((at_wp - ca.DM(p[1:].T)) ** 2) <= (tolerance - slack) ** 2)
        opti.subject_to(opti.bounded(-limits.wheel_speed, X[3:, :], limits.wheel_speed))
        opti.subject_to(opti.bounded(-limits.wheel_accel, U, limits.wheel_accel))
        if math.isfinite(limits.v_max):
            opti.subject_to(opti.bounded(-limits.v_max, (X[3, :] + X[4, :]) / 2, limits.v_max))
        if math.isfinite(limits.w_max):
            opti.subject_to(opti.bounded(-limits.w_max, (X[4, :] - X[3, :]) / b, limits.w_max))
        opti.subject_to(dt >= 1e-3)
        if boxes is not None:
            lo_x, hi_x, lo_y, hi_y = (np.repeat(boxes[:, i], n) for i in range(4))
            for row, lo, hi in ((0, lo_x, hi_x), (1, lo_y, hi_y)):
                opti.subject_to(opti.bounded(ca.DM(lo).T, X[row, 1:], ca.DM(hi).T))
                opti.subject_to(opti.bounded(ca.DM(lo).T, X[row, :-1], ca.DM(hi).T))

        cost = ca.sum2(dt)
        if jerk_weight > 0 and total > 1:
            cost += jerk_weight * ca.sumsqr(U[:, 1:] - U[:, :-1])
        opti.minimize(cost)

    def solve(self, warm: Trajectory, max_iter: int, time_limit: float | None
              ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                         dict[str, Any]]:
        """IPOPT from the warm start: states, controls, interval lengths and IPOPT's stats; on
        a limit (not converged) the last iterate, which the caller checks."""
        opti = self.opti
        _warm_start(opti, self.X, self.U, self.dt, warm, self.n)
        ipopt: dict[str, Any] = {"print_level": 0, "sb": "yes", "max_iter": max_iter,
                                 "tol": 1e-8, "constr_viol_tol": 1e-9, "mu_strategy": "adaptive"}
        if time_limit is not None:
            ipopt["max_wall_time"] = time_limit
        opti.solver("ipopt", {"expand": True, "print_time": False}, ipopt)
        try:
            values = opti.solve().value
        except RuntimeError:  # not converged: keep the last iterate if it passes every check
            values = opti.debug.value
        states = np.asarray(values(self.X)).T
        controls = np.asarray(values(self.U)).reshape(2, self.total).T
        dts = np.asarray(values(self.dt)).ravel()
        return states, controls, dts, opti.stats()


def _fallback(warm: Trajectory, status: str, iterations: int, elapsed: float) -> OptimalResult:
    """The warm start as a result: its knots as states, its wheel accelerations as controls."""
    k = warm.knots
    left, right = warm.wheel_speeds()
    accel_l, accel_r = warm.wheel_accelerations()
    return OptimalResult(
        trajectory=warm,
        states=np.column_stack([k.x, k.y, np.unwrap(k.theta), left, right]),
        controls=np.column_stack([accel_l, accel_r]),
        dt=np.diff(k.t),
        status=status,
        iterations=iterations,
        solve_time_s=elapsed,
        warm_start=warm,
    )


def _violations(fine, controls, dts, waypoints, stride, tolerance, limits, grid) -> list[str]:
    """Every constraint the integrated controls break (empty when all hold to 1e-6)."""
    found = []
    miss = np.hypot(*(fine[::stride, :2] - waypoints).T)
    if miss.max() > tolerance:
        found.append(f"waypoint {int(miss.argmax())} passed at {miss.max():.4f} m > "
                     f"tolerance {tolerance} m")
    if np.abs(fine[:, 3:]).max() > limits.wheel_speed + _LIMIT_TOL:
        found.append(f"wheel speed {np.abs(fine[:, 3:]).max():.6f} > {limits.wheel_speed}")
    if np.abs(controls).max() > limits.wheel_accel + _LIMIT_TOL:
        found.append(f"wheel acceleration {np.abs(controls).max():.6f} > {limits.wheel_accel}")
    v, w = body_velocity(fine[:, 3], fine[:, 4], limits.track_width)
    if np.abs(v).max() > limits.v_max + _LIMIT_TOL or np.abs(w).max() > limits.w_max + _LIMIT_TOL:
        found.append("|v| or |w| cap")
    if np.any(dts <= 0):
        found.append("non-positive interval length")
    if np.abs(fine[-1, 3:]).max() > _LIMIT_TOL:
        found.append("does not end at rest")
    if grid is not None and not np.all(on_free_cells(grid, fine[:, :2])):
        found.append("leaves the free cells")
    return found


def _warm_start(opti, X, U, dt_var, warm: Trajectory, n: int) -> None:
    """Initial guess: the spline trajectory sampled evenly in time within each phase."""
    reached = np.asarray(warm.waypoint_times)
    reached[-1] = warm.duration
    t = np.concatenate(
        [np.linspace(a, b, n, endpoint=False) for a, b in zip(reached[:-1], reached[1:],
                                                               strict=True)]
        + [[warm.duration]]
    )
    s = warm(t)
    left, right = warm.wheel_speeds(t)
    opti.set_initial(X, np.vstack([s.x, s.y, np.unwrap(s.theta), left, right]))
    dt = np.diff(t)
    opti.set_initial(U, np.vstack([np.diff(left) / dt, np.diff(right) / dt]))
    opti.set_initial(dt_var, dt[None, :])


def _interval_motion(theta, vl, vr, al, ar, dt, b, panels, cos, sin):
    """Displacement and final heading over intervals of constant wheel accelerations.

    Heading (quadratic in time) is exact; the position integral of ``v cos(theta)``,
    ``v sin(theta)`` uses composite Simpson with ``panels`` panels. Works on casadi or numpy rows.
    """
    v0, w0 = (vl + vr) / 2, (vr - vl) / b
    a, alpha = (al + ar) / 2, (ar - al) / b
    dx = dy = 0.0
    nodes = 2 * panels
    for j in range(nodes + 1):
        tau = dt * (j / nodes)
        weight = 1 if j in (0, nodes) else (4 if j % 2 else 2)
        v = v0 + a * tau
        th = theta + w0 * tau + alpha / 2 * tau**2
        dx = dx + weight * v * cos(th)
        dy = dy + weight * v * sin(th)
    scale = dt / (3 * nodes)
    return dx * scale, dy * scale, theta + w0 * dt + alpha / 2 * dt**2


def integrate_controls(
    start: ArrayLike,
    controls: ArrayLike,
    dt: ArrayLike,
    track_width: float,
    substeps: int = 16,
    panels: int = 16,
) -> tuple[FloatArray, FloatArray]:
    """Drive the unicycle from ``start`` with piecewise-constant wheel accelerations.

    An independent check of the NLP's discretisation: wheel speeds and heading follow exactly
    from the controls; positions come from composite Simpson with ``panels`` panels per substep
    (error far below a micrometre at the thesis robot's speeds).

    Parameters
    ----------
    start : array_like, shape (5,)
        ``x, y, theta, v_l, v_r`` at time 0.
    controls : array_like, shape (N, 2)
        Wheel accelerations ``a_l, a_r`` on each interval.
    dt : array_like, shape (N,)
        Interval lengths (s).
    track_width : float
        Track width b (m).
    substeps : int
        Output states per interval.

    Returns
    -------
    t : ndarray, shape (N * substeps + 1,)
    states : ndarray, shape (N * substeps + 1, 5)

    Examples
    --------
    >>> t, s = integrate_controls([0, 0, 0, 0, 0], [[1.0, 1.0]], [1.0], 0.25)
    >>> s[-1].round(6).tolist()
    [0.5, 0.0, 0.0, 1.0, 1.0]
    """
    s0 = np.asarray(start, dtype=float)
    u = np.repeat(np.asarray(controls, dtype=float).reshape(-1, 2), substeps, axis=0)
    h = np.repeat(np.asarray(dt, dtype=float).ravel() / substeps, substeps)
    vl = s0[3] + np.concatenate([[0.0], np.cumsum(u[:, 0] * h)])
    vr = s0[4] + np.concatenate([[0.0], np.cumsum(u[:, 1] * h)])
    w0 = (vr[:-1] - vl[:-1]) / track_width
    alpha = (u[:, 1] - u[:, 0]) / track_width
    theta = s0[2] + np.concatenate([[0.0], np.cumsum(w0 * h + alpha / 2 * h**2)])
    dx, dy, _ = _interval_motion(theta[:-1], vl[:-1], vr[:-1], u[:, 0], u[:, 1], h,
                                 track_width, panels, np.cos, np.sin)
    x = s0[0] + np.concatenate([[0.0], np.cumsum(dx)])
    y = s0[1] + np.concatenate([[0.0], np.cumsum(dy)])
    t = np.concatenate([[0.0], np.cumsum(h)])
    return t, np.column_stack([x, y, theta, vl, vr])
