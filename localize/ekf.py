"""The thesis EKF fusing wheel odometry with Pozyx UWB (section 4.1.1, eq. 4.1-4.20), corrected.

State ``[x, y, theta]`` (plus the UWB mean error ``[b_x, b_y]`` when it is estimated, and last
the odometry's heading error ``e`` of unequal wheels, true turn rate ``w + e V / b``, when that
is), input ``u = [V, w]`` from the wheel speeds (eq. 3.5-3.6), observation the UWB fix
``[x_p, y_p]`` (eq. 4.7) or a single anchor range. Corrections to the printed text:

* The transition Jacobian (eq. 4.5) lacks the speed: ``d x / d theta = -V dt sin(theta)``, not
  ``-dt sin(theta)``; with the exact arc model it is ``-dy`` and ``dx`` of the step.
* Eq. 4.14 inverts its ratio. From eq. 4.12-4.13 (independent wheel-speed errors of standard
  deviation ``sigma_o``): ``cov(v, v) = sigma_o^2 / 2``, ``cov(w, w) = 2 sigma_o^2 / b^2``, so
  ``cov(v, v) = (b^2 / 4) cov(w, w)``.
* Eq. 4.11 is a covariance of velocities; it enters the state as ``dt^2 G Q_v G^T`` with ``G`` the
  rotation of eq. 4.10 by the heading: the usual discretisation of a velocity error held over
  ``dt``.

The covariance update is the Joseph form, stable for any gain. After each update the innovation
``y``, its covariance ``S``, the gain ``K`` and the normalised innovation squared ``nis`` are kept,
recomputed every time (filterpy's stale ``SI`` is the lesson).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from localize.errors import InvalidInputError
from localize.odometry import THESIS_TRACK_WIDTH_M, check_positive, chord, model_flag, wrap

#: Simulated Pozyx mean error, eq. 3.8-3.9: a fix is on average this far from the truth, metres.
THESIS_UWB_BIAS = (-0.074, -0.013)
#: Pozyx observation noise covariance, eq. 3.10, m^2.
THESIS_UWB_R = ((0.0015, 0.0002), (0.0002, 0.0005))

_Arr = NDArray[np.float64]  # what the compiled kernels read and write in place


@dataclass(frozen=True)
class EkfConfig:
    """Tuning of :class:`Ekf`: the thesis's two constants plus the observation model.

    Attributes
    ----------
    sigma_o : float
        Standard deviation of each wheel-speed error, m/s (eq. 4.12-4.13). The thesis tunes it by
        experiment and prints no value; the default suits the simulated thesis robot.
    sigma_n : float
        Standard deviation of the normal (sideways) velocity, m/s (eq. 4.11).
    track_width : float
        Wheel separation b, metres.
    uwb_R : tuple
        UWB fix covariance (2 x 2), m^2; eq. 3.10 by default.
    uwb_bias : tuple
        Calibrated UWB mean error (fix minus truth), subtracted from each fix; zero by default, the
        thesis's eq. 3.8-3.9 values are ``THESIS_UWB_BIAS``.
    estimate_bias : bool
        Append the UWB mean error to the state and estimate it (starting from ``uwb_bias``).
    bias_sigma0 : float
        Prior standard deviation of the estimated mean error, metres.
    bias_walk : float
        Random-walk intensity of the estimated mean error, m / sqrt(s).
    estimate_wheel_ratio : bool
        Append the odometry's systematic heading error to the state (last entry): ``e`` with
        true turn rate ``w + e V / b``, so ``e`` is the right wheel's diameter error less the
        left's (unequal wheels turn a straight drive into an arc); it starts at 0.
    wheel_ratio_sigma0 : float
        Prior standard deviation of ``e`` (dimensionless; 0.01: wheels 1 % apart).
    gate_probability : float or None
        Reject an observation whose NIS exceeds this chi-square quantile; None keeps all.
    model : {"euler", "arc"}
        Motion model: eq. 3.13 or the exact arc (see :mod:`localize.odometry`).
    """

    sigma_o: float = 0.01
    sigma_n: float = 0.005
    track_width: float = THESIS_TRACK_WIDTH_M
    uwb_R: tuple[tuple[float, float], tuple[float, float]] = THESIS_UWB_R
    uwb_bias: tuple[float, float] = (0.0, 0.0)
    estimate_bias: bool = False
    bias_sigma0: float = 0.1
    bias_walk: float = 0.0
    estimate_wheel_ratio: bool = False
    wheel_ratio_sigma0: float = 0.01
    gate_probability: float | None = None
    model: str = "euler"
    _R: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("sigma_o", "sigma_n", "bias_sigma0", "bias_walk", "wheel_ratio_sigma0"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidInputError(f"{name} must be finite and >= 0, got {value!r}")
        check_positive("track_width", self.track_width)
        model_flag(self.model)
        object.__setattr__(self, "_R", _spd("uwb_R", self.uwb_R, 2))
        if np.asarray(self.uwb_bias, dtype=float).shape != (2,):
            raise InvalidInputError(f"uwb_bias must be two numbers, got {self.uwb_bias!r}")
        p = self.gate_probability
        if p is not None and not 0 < p < 1:
            raise InvalidInputError(f"gate_probability must lie in (0, 1) or be None, got {p!r}")

    def velocity_variances(self) -> tuple[float, float, float]:
        """``(cov(v, v), cov(v_n, v_n), cov(w, w))`` of eq. 4.11-4.13, with eq. 4.14 corrected."""
        so2 = self.sigma_o**2
        return so2 / 2.0, self.sigma_n**2, 2.0 * so2 / self.track_width**2

    def gate_threshold(self, dof: int) -> float:
        """NIS above which an observation of ``dof`` components is rejected (inf: no gate)."""
        if self.gate_probability is None:
            return math.inf
        from scipy.stats import chi2

        return float(chi2.ppf(self.gate_probability, dof))


def _spd(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    arr = np.array(value, dtype=float)
    if arr.shape != (n, n) or not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be a finite {n} x {n} matrix, got shape {arr.shape}")
    if not np.allclose(arr, arr.T) or np.any(np.linalg.eigvalsh((arr + arr.T) / 2) <= 0):
        raise InvalidInputError(f"{name} must be symmetric positive definite, got {arr.tolist()}")
    return arr


def _two_finite(name: str, value: object) -> tuple[float, float]:
    """Two finite floats from a pair; cheap enough for the per-step API (no array is built)."""
    # Anything not iterable, and strings (iterable, never a pair), unpack as () and fail below.
    items = value if isinstance(value, Iterable) and not isinstance(value, (str, bytes)) else ()
    try:
        a, b = (float(v) for v in items)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a pair of numbers, got {value!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise InvalidInputError(f"{name} must be finite, got {value!r}")
    return a, b


@njit(cache=True)
def _predict(
    x: _Arr, P: _Arr, v: float, w: float, dt: float, qv: float, qn: float, qw: float, qb: float,
    arc: bool, nb: int, k: int, b: float,
) -> None:
    """x, P <- f(x, u), F P F^T + Q in place (eq. 4.8, 4.15); ``nb`` bias states follow the
    pose, ``k`` is the index of the wheel-ratio state (-1: none), ``b`` the track width."""
    g = 0.0
    if k >= 0:  # true turn rate w + e V / b
        g = v * dt / b
        w += x[k] * v / b
    dx, dy, heading = chord(x[2], v, w, dt, arc)
    n = x.shape[0]
    # F = I except F[0, 2] = -dy, F[1, 2] = dx and, with the ratio state, F[2, k] = g and, on
    # the arc, F[0, k], F[1, k] = (g / 2) (L dx - dy), (g / 2) (L dy + dx): the chord turns by
    # half the extra heading and its length scales by sinc, L = d ln(sinc(h)) / dh, h = w dt / 2.
    # Only rows/cols 0-2 change; rows 0 and 1 go first, they read row 2 before it changes.
    a0 = a1 = 0.0
    if k >= 0 and arc:
        h = 0.5 * w * dt
        dlog = -h / 3.0 if abs(h) < 1e-4 else 1.0 / math.tan(h) - 1.0 / h
        a0, a1 = 0.5 * g * (dlog * dx - dy), 0.5 * g * (dlog * dy + dx)
    gk = k if k >= 0 else 0
    for j in range(n):
        pk = P[gk, j] if k >= 0 else 0.0
        P[0, j] += a0 * pk - dy * P[2, j]
        P[1, j] += a1 * pk + dx * P[2, j]
        P[2, j] += g * pk
    for i in range(n):
        pk = P[i, gk] if k >= 0 else 0.0
        P[i, 0] += a0 * pk - dy * P[i, 2]
        P[i, 1] += a1 * pk + dx * P[i, 2]
        P[i, 2] += g * pk
    c, s = math.cos(heading), math.sin(heading)
    d2 = dt * dt
    P[0, 0] += d2 * (c * c * qv + s * s * qn)
    P[1, 1] += d2 * (s * s * qv + c * c * qn)
    off = d2 * c * s * (qv - qn)
    P[0, 1] += off
    P[1, 0] += off
    P[2, 2] += d2 * qw
    for i in range(3, 3 + nb):
        P[i, i] += qb * dt
    x[0] += dx
    x[1] += dy
    x[2] = wrap(x[2] + w * dt)


@njit(cache=True)
def _inv_small(S: _Arr, Si: _Arr) -> None:
    """Inverse of a 1 x 1 or 2 x 2 matrix, closed form (no allocation in the hot loop)."""
    if S.shape[0] == 1:
        Si[0, 0] = 1.0 / S[0, 0]
        return
    det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
    Si[0, 0], Si[1, 1] = S[1, 1] / det, S[0, 0] / det
    Si[0, 1], Si[1, 0] = -S[0, 1] / det, -S[1, 0] / det


@njit(cache=True)
def _mul_add(out: _Arr, A: _Arr, B: _Arr, sign: float, b_transposed: bool) -> None:
    """``out += sign * A @ B`` (``B.T`` when ``b_transposed``) by loops: the matrices are at most
    5 x 5, where a BLAS call costs more than the arithmetic, and nothing is allocated."""
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            acc = out[i, j]
            for k in range(A.shape[1]):
                acc += sign * A[i, k] * (B[j, k] if b_transposed else B[k, j])
            out[i, j] = acc


@njit(cache=True)
def _correct(
    x: _Arr, P: _Arr, y: _Arr, H: _Arr, R: _Arr, S: _Arr, K: _Arr, W: _Arr, gate: float
) -> float:
    """Kalman update with innovation y (eq. 4.16-4.19), Joseph-form P; returns the NIS.

    W is scratch space (n x (2 m + 2 n)). S and K are written even when the gate rejects the
    observation; x and P then stay."""
    n, m = x.shape[0], y.shape[0]
    PHt, Si, A, T = W[:, :m], W[:m, m : 2 * m], W[:, 2 * m : 2 * m + n], W[:, 2 * m + n :]
    PHt[:] = 0.0
    _mul_add(PHt, P, H, 1.0, True)
    S[:] = R
    _mul_add(S, H, PHt, 1.0, False)
    _inv_small(S, Si)
    nis = 0.0
    for i in range(m):
        for j in range(m):
            nis += y[i] * Si[i, j] * y[j]
    K[:] = 0.0
    _mul_add(K, PHt, Si, 1.0, False)
    if nis > gate:
        return nis
    for i in range(n):
        for k in range(m):
            x[i] += K[i, k] * y[k]
    x[2] = wrap(x[2])
    # Joseph form: P <- A P A^T + (K R) K^T with A = I - K H; K R goes where P H^T was.
    A[:] = 0.0
    for i in range(n):
        A[i, i] = 1.0
    _mul_add(A, K, H, -1.0, False)
    T[:] = 0.0
    _mul_add(T, A, P, 1.0, False)
    KR = PHt
    KR[:] = 0.0
    _mul_add(KR, K, R, 1.0, False)
    P[:] = 0.0
    _mul_add(P, T, A, 1.0, True)
    _mul_add(P, KR, K, 1.0, True)
    return nis


@njit(cache=True)
def _update_xy(
    x: _Arr, P: _Arr, zx: float, zy: float, bias: _Arr,
    H: _Arr, R: _Arr, y: _Arr, S: _Arr, K: _Arr, W: _Arr, gate: float,
) -> float:
    y[0] = zx - bias[0] - x[0]
    y[1] = zy - bias[1] - x[1]
    if x.shape[0] >= 5:  # the mean error is estimated (entries 3-4)
        y[0] -= x[3]
        y[1] -= x[4]
    return _correct(x, P, y, H, R, S, K, W, gate)


@njit(cache=True)
def _update_range(
    x: _Arr, P: _Arr, ax: float, ay: float, r: float, var: float,
    H: _Arr, R: _Arr, y: _Arr, S: _Arr, K: _Arr, W: _Arr, gate: float,
) -> float:
    ex, ey = x[0] - ax, x[1] - ay
    h = math.sqrt(ex * ex + ey * ey)
    if h < 1e-9:  # the tag on the anchor: the bearing is undefined, skip
        return math.inf
    H[0, 0], H[0, 1] = ex / h, ey / h
    R[0, 0] = var
    y[0] = r - h
    return _correct(x, P, y, H, R, S, K, W, gate)


class Ekf:
    """The thesis EKF with a predict/update API in the manner of filterpy.

    Parameters
    ----------
    x0 : array_like, shape (3,)
        Initial pose [x, y, theta].
    P0 : array_like, shape (3, 3)
        Initial pose covariance. With ``estimate_bias`` the state grows to 5 and the bias block of
        the covariance is ``bias_sigma0^2 I``.
    config : EkfConfig

    Attributes
    ----------
    x, P : ndarray
        Posterior state and covariance (copies).
    x_prior, P_prior : ndarray
        State and covariance after the last predict.
    y, S, K, nis : ndarray, ndarray, ndarray, float
        Innovation, its covariance, gain and NIS of the last update.
    accepted : bool
        Whether the last update passed the chi-square gate.

    Examples
    --------
    >>> ekf = Ekf([0.67, 0.67, np.pi / 2], np.diag([1e-4, 1e-4, 1e-4]))
    >>> ekf.predict([0.05, 0.0], dt=0.1)
    >>> ekf.update([0.672, 0.675])
    True
    >>> ekf.x.round(3)
    array([0.67 , 0.675, 1.571])
    """

    def __init__(self, x0: ArrayLike, P0: ArrayLike, config: EkfConfig | None = None) -> None:
        self.config = config if config is not None else EkfConfig()
        cfg = self.config
        x = np.asarray(x0, dtype=float)
        if x.shape != (3,) or not np.all(np.isfinite(x)):
            raise InvalidInputError(f"x0 must be 3 finite numbers [x, y, theta], got {x0!r}")
        n = 3 + 2 * cfg.estimate_bias + cfg.estimate_wheel_ratio
        self._nb = 2 if cfg.estimate_bias else 0
        self._k = n - 1 if cfg.estimate_wheel_ratio else -1
        self._x = np.zeros(n)
        self._x[:3] = x
        self._x[2] = wrap(x[2])
        self._P = np.zeros((n, n))
        self._P[:3, :3] = _spd("P0", P0, 3)
        self._bias = np.array(cfg.uwb_bias, dtype=float)
        if cfg.estimate_bias:
            self._x[3:5] = self._bias
            self._bias[:] = 0.0
            self._P[3:5, 3:5] = np.eye(2) * cfg.bias_sigma0**2
        if cfg.estimate_wheel_ratio:
            self._P[-1, -1] = cfg.wheel_ratio_sigma0**2
        self._q = (*cfg.velocity_variances(), cfg.bias_walk**2)
        self._arc = model_flag(cfg.model)
        self._gate = (cfg.gate_threshold(1), cfg.gate_threshold(2))
        self._R2 = cfg._R.copy()
        # Per observation size m: H, R, y, S, K and the scratch space of _correct.
        self._work = {
            m: (np.zeros((m, n)), np.zeros((m, m)), np.zeros(m), np.zeros((m, m)),
                np.zeros((n, m)), np.zeros((n, 2 * m + 2 * n)))
            for m in (1, 2)
        }
        # The position fix's Jacobian is constant; it lives in the work slot that H reads.
        self._H2 = self._work[2][0]
        self._H2[0, 0] = self._H2[1, 1] = 1.0
        if cfg.estimate_bias:
            self._H2[0, 3] = self._H2[1, 4] = 1.0
        self._x_prior, self._P_prior = self._x.copy(), self._P.copy()
        self._last_m = 2
        self.nis = math.nan
        self.accepted = False

    # -- state ---------------------------------------------------------------------------------
    x = property(lambda self: self._x.copy(), doc="Posterior state (copy).")
    P = property(lambda self: self._P.copy(), doc="Posterior covariance (copy).")
    x_prior = property(lambda self: self._x_prior.copy(), doc="State after the last predict.")
    P_prior = property(lambda self: self._P_prior.copy(), doc="Covariance after the last predict.")
    y = property(lambda self: self._work[self._last_m][2].copy(), doc="Last innovation.")
    H = property(lambda self: self._work[self._last_m][0].copy(), doc="Last observation Jacobian.")
    S = property(lambda self: self._work[self._last_m][3].copy(), doc="Last innovation covariance.")
    K = property(lambda self: self._work[self._last_m][4].copy(), doc="Last Kalman gain.")

    @property
    def uwb_bias(self) -> NDArray[np.float64]:
        """The UWB mean error in use: estimated (state entries 3-4) or the calibrated constant."""
        return self._x[3:5].copy() if self.config.estimate_bias else self._bias.copy()

    @property
    def wheel_ratio(self) -> float:
        """The estimated systematic heading error ``e`` of the odometry (0 when not estimated)."""
        return float(self._x[self._k]) if self._k >= 0 else 0.0

    # -- filter --------------------------------------------------------------------------------
    def predict(self, u: ArrayLike, dt: float) -> None:
        """Propagate by the input ``u = [V, w]`` held for ``dt`` seconds (eq. 4.8, 4.15)."""
        v, w = _two_finite("u", u)
        if not dt >= 0:
            raise InvalidInputError(f"dt must be >= 0, got {dt!r}")
        _predict(self._x, self._P, v, w, float(dt), *self._q, self._arc, self._nb, self._k,
                 self.config.track_width)
        self._x_prior[:] = self._x
        self._P_prior[:] = self._P

    def predict_wheels(self, v_left: float, v_right: float, dt: float) -> None:
        """Propagate by wheel speeds (eq. 3.5-3.6)."""
        b = self.config.track_width
        self.predict(((v_right + v_left) / 2.0, (v_right - v_left) / b), dt)

    def update(self, z: ArrayLike, R: ArrayLike | None = None) -> bool:
        """Correct with a UWB fix ``z = [x_p, y_p]`` (eq. 4.16-4.20); True when it passed the gate.

        ``R`` overrides the configured fix covariance for this fix only.
        """
        zx, zy = _two_finite("z", z)
        RR = self._R2 if R is None else _spd("R", R, 2)
        _, _, y, S, K, W = self._work[2]
        self._last_m = 2
        self.nis = _update_xy(
            self._x, self._P, zx, zy, self._bias, self._H2, RR, y, S, K, W, self._gate[1]
        )
        self.accepted = self.nis <= self._gate[1]
        return self.accepted

    def update_range(self, anchor: ArrayLike, range_m: float, sigma: float) -> bool:
        """Correct with one anchor's range (tightly coupled UWB); True when it passed the gate.

        Parameters
        ----------
        anchor : array_like, shape (2,)
            Anchor position, metres.
        range_m : float
            Measured tag-anchor distance, metres.
        sigma : float
            Range standard deviation, metres.
        """
        ax, ay = _two_finite("anchor", anchor)
        check_positive("sigma", sigma)
        if not (math.isfinite(range_m) and range_m >= 0.0):
            raise InvalidInputError(f"range_m must be a finite distance >= 0, got {range_m!r}")
        H, R, y, S, K, W = self._work[1]
        self._last_m = 1
        self.nis = _update_range(
            self._x, self._P, ax, ay, float(range_m), float(sigma) ** 2, H, R, y, S, K, W,
            self._gate[0],
        )
        self.accepted = self.nis <= self._gate[0]
        return self.accepted
