"""The forward model: point sources on the floor, the path integral of the count rate, simulation.

A source of strength ``S`` (uSv/h at 1 m) at ``(xs, ys)`` gives ``S / (dx^2 + dy^2 + h^2)`` uSv/h at
the tube, ``h`` its height (inverse square law, no attenuation, a point tube). The counter's true
rate is the sensitivity times the dose rate (sources plus background) and its recorded rate
:meth:`Detector.recorded_rate` of it. The expected counts of an interval are the time integral of
the recorded rate along the straight segment, computed by Gauss-Legendre quadrature with the dead
time applied at each node (the loss is nonlinear, so it must act on the instantaneous rate, not on
the interval mean). The node count of each interval grows with the distance travelled relative to
the tube height, the width of the sharpest peak a floor source can give.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from radmap.detector import Decay, Detector
from radmap.errors import InputError
from radmap.measurements import Measurements

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Source:
    """A point source on the floor.

    Attributes
    ----------
    x, y : float
        Position, metres.
    strength : float
        Dose rate it gives at 1 m, uSv/h (at the decay reference time, if any).
    cov : ndarray, shape (3, 3)
        Covariance of (x, y, strength) when fitted; zeros for a given source.

    Examples
    --------
    >>> Source(1.0, 2.0, 0.3).strength
    0.3
    """

    x: float
    y: float
    strength: float
    cov: FloatArray = field(default_factory=lambda: np.zeros((3, 3)), compare=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("x", "y", "strength"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"source {name} must be finite, got {getattr(self, name)!r}")
        if self.strength < 0:
            raise InputError(f"source strength must be >= 0, got {self.strength!r}")


def as_sources(sources: Sequence[Source] | Sequence[Sequence[float]]) -> list[Source]:
    """Sources given as :class:`Source` objects or ``(x, y, strength)`` triples."""
    out = []
    for s in sources:
        if isinstance(s, Source):
            out.append(s)
        else:
            x, y, strength = (float(v) for v in s)
            out.append(Source(x, y, strength))
    return out


def source_array(sources: Sequence[Source]) -> FloatArray:
    """The sources as a (k, 3) array of x, y, strength."""
    return np.array([[s.x, s.y, s.strength] for s in sources], dtype=float).reshape(-1, 3)


@dataclass(frozen=True)
class Nodes:
    """Quadrature nodes of the intervals: positions, times, weights (seconds) and their interval."""

    x: FloatArray
    y: FloatArray
    t: FloatArray
    w: FloatArray
    interval: NDArray[np.intp]
    starts: NDArray[np.intp]

    def per_interval(self, values: FloatArray) -> FloatArray:
        """Sum node values (along the first axis) into their intervals."""
        if values.ndim == 1:
            return np.bincount(self.interval, weights=values,
                               minlength=self.starts.size).astype(float)
        # a sparse product: numpy's reduceat along the first axis of a wide array was 20x slower
        return np.asarray(self.summing_matrix @ values)

    @functools.cached_property
    def summing_matrix(self) -> Any:
        """The sparse (intervals x nodes) matrix of ones that sums nodes into intervals."""
        from scipy import sparse

        n = self.interval.size
        return sparse.csr_matrix((np.ones(n), (self.interval, np.arange(n))),
                                 shape=(self.starts.size, n))


_GL_CACHE: dict[int, tuple[FloatArray, FloatArray]] = {}


def _gauss_legendre(n: int) -> tuple[FloatArray, FloatArray]:
    if n not in _GL_CACHE:
        u, w = np.polynomial.legendre.leggauss(n)
        _GL_CACHE[n] = ((u + 1.0) / 2.0, w / 2.0)
    return _GL_CACHE[n]


def quadrature_nodes(meas: Measurements, height_m: float) -> Nodes:
    """Gauss-Legendre nodes of every interval: ``2 + 2.5 length / height`` of them (2 to 64).

    Over a source right under the track the rule's relative error is below 4e-4 for intervals up
    to 2.5 m (checked against the closed-form arctangent integral); the test suite checks it
    against an independent adaptive integration.
    """
    length = np.hypot(meas.x1 - meas.x0, meas.y1 - meas.y0)
    counts = np.clip(np.ceil(2 + 2.5 * length / height_m), 2, 64).astype(np.intp)
    u_all, w_all = [], []
    for n in counts:
        u, w = _gauss_legendre(int(n))
        u_all.append(u)
        w_all.append(w)
    u = np.concatenate(u_all) if u_all else np.zeros(0)
    wq = np.concatenate(w_all) if w_all else np.zeros(0)
    interval = np.repeat(np.arange(len(meas)), counts)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
    dt = (meas.t1 - meas.t0)[interval]
    return Nodes(
        x=meas.x0[interval] + u * (meas.x1 - meas.x0)[interval],
        y=meas.y0[interval] + u * (meas.y1 - meas.y0)[interval],
        t=meas.t0[interval] + u * dt,
        w=wq * dt,
        interval=interval,
        starts=starts,
    )


def kernel(nodes: Nodes, xs: ArrayLike, ys: ArrayLike, height_m: float) -> FloatArray:
    """``1 / r^2`` (1/m^2) from each place (columns) to each node (rows)."""
    dx = nodes.x[:, None] - np.asarray(xs, dtype=float).reshape(1, -1)
    dy = nodes.y[:, None] - np.asarray(ys, dtype=float).reshape(1, -1)
    return 1.0 / (dx * dx + dy * dy + height_m * height_m)


#: Places per block when a node x place kernel is summed into intervals: only one block's
#: kernel (nodes x PLACE_BLOCK) is held, not nodes x places (52622 x 10101 doubles, 4 GB, for
#: the 10 x 8 m ward).
PLACE_BLOCK = 128


def interval_kernel(nodes: Nodes, xs: ArrayLike, ys: ArrayLike, height_m: float,
                    node_weights: FloatArray,
                    transform: Callable[[FloatArray], FloatArray] | None = None) -> FloatArray:
    """``per_interval(node_weights[:, None] * transform(kernel(...)))``, intervals x places,
    built :data:`PLACE_BLOCK` places at a time (the same numbers as in one piece)."""
    xs, ys = np.asarray(xs, dtype=float).ravel(), np.asarray(ys, dtype=float).ravel()
    if transform is None:  # the plain kernel: summed in one pass, no nodes x places block
        return _summed_kernel(nodes.x, nodes.y, np.asarray(node_weights, dtype=float),
                              nodes.interval, nodes.starts.size, xs, ys, height_m * height_m)
    out = np.empty((nodes.starts.size, xs.size))
    for lo in range(0, xs.size, PLACE_BLOCK):
        k = kernel(nodes, xs[lo:lo + PLACE_BLOCK], ys[lo:lo + PLACE_BLOCK], height_m)
        if transform is not None:
            k = transform(k)
        out[:, lo:lo + PLACE_BLOCK] = nodes.per_interval(node_weights[:, None] * k)
    return out


@njit(cache=True)
def _summed_kernel(nx: FloatArray, ny: FloatArray, w: FloatArray, interval: NDArray[np.intp],
                   intervals: int, xs: FloatArray, ys: FloatArray, h2: float) -> FloatArray:
    """``sum over the nodes of each interval of w / (r^2 + h^2)`` per place: the node loop
    outside, so each node's row of places is written in place (4x faster than the blocks of
    :func:`kernel` summed by a sparse product, and no nodes x places temporary)."""
    out = np.zeros((intervals, xs.size))
    for n in range(nx.size):
        row = out[interval[n]]
        for p in range(xs.size):
            dx, dy = nx[n] - xs[p], ny[n] - ys[p]
            row[p] += w[n] / (dx * dx + dy * dy + h2)
    return out


def decay_factor(nodes: Nodes, decay: Decay | None) -> FloatArray:
    """Source strength at each node's time over its reference strength."""
    return np.ones_like(nodes.t) if decay is None else decay.factor(nodes.t)


Background = float | Callable[[FloatArray, FloatArray], FloatArray]


def background_at(background: Background, x: FloatArray, y: FloatArray) -> FloatArray:
    """The background dose rate at the points: a constant, or a field such as a
    :class:`radmap.BackgroundMap`."""
    if callable(background):
        return np.asarray(background(x, y), dtype=float)
    return np.full(np.shape(x), float(background))


def dose_at_nodes(
    nodes: Nodes, det: Detector, src: FloatArray, background: Background, decay: Decay | None
) -> FloatArray:
    """Dose rate (uSv/h) at each node from the sources (k, 3) plus the background."""
    dose = background_at(background, nodes.x, nodes.y)
    if len(src):
        k = kernel(nodes, src[:, 0], src[:, 1], det.height_m)
        dose += decay_factor(nodes, decay) * (k @ src[:, 2])
    return dose


def expected_counts(
    meas: Measurements,
    det: Detector,
    sources: Sequence[Source] | Sequence[Sequence[float]] = (),
    *,
    background_usv_h: Background | None = None,
    decay: Decay | None = None,
    dead_time: bool = True,
) -> FloatArray:
    """Mean recorded counts of every interval.

    Parameters
    ----------
    meas : Measurements
        The intervals (their counts are not used).
    det : Detector
        The counter.
    sources : sequence of Source or (x, y, strength)
        The point sources.
    background_usv_h : float or callable, optional
        Background dose rate, or a field of it (``f(x, y)``, e.g. a :class:`radmap.BackgroundMap`);
        the detector's by default.
    decay : Decay, optional
        Decay of the sources' strengths from their reference time.
    dead_time : bool
        Apply the dead-time loss (False gives the true counts).

    Examples
    --------
    >>> m = Measurements([0], [10], [0], [0], [0], [0], [0])
    >>> det = Detector(dead_time_s=0.0, background_usv_h=0.1, height_m=1.0)
    >>> round(float(expected_counts(m, det, [(0.0, 0.0, 1.0)])[0]), 6)
    31.9
    """
    bg = det.background_usv_h if background_usv_h is None else background_usv_h
    nodes = quadrature_nodes(meas, det.height_m)
    n = det.cps_per_usv_h * dose_at_nodes(nodes, det, source_array(as_sources(sources)), bg, decay)
    rate = det.recorded_rate(n) if dead_time else n
    return nodes.per_interval(nodes.w * rate)


def track_intervals(t: ArrayLike, x: ArrayLike, y: ArrayLike, *, interval_s: float = 1.0
                    ) -> Measurements:
    """Counting intervals (with zero counts) along a piecewise-linear track.

    The track is given by its knots ``(t, x, y)`` (times increasing), between which the detector
    moves in a straight line at constant speed; the intervals are ``interval_s`` long from
    ``t[0]`` and are also cut at the knots, so each row is one straight segment.
    """
    if not (math.isfinite(interval_s) and interval_s > 0):
        raise InputError(f"interval_s must be a positive finite number, got {interval_s!r}")
    tt, xx, yy = (np.asarray(v, dtype=float).reshape(-1) for v in (t, x, y))
    if not tt.size == xx.size == yy.size or tt.size < 2:
        raise InputError(
            f"t, x, y must have equal lengths of at least 2, got {tt.size}, {xx.size}, {yy.size}"
        )
    for name, arr in (("t", tt), ("x", xx), ("y", yy)):
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{name} must be finite, got {arr[~np.isfinite(arr)][0]!r}")
    if np.any(np.diff(tt) <= 0):
        raise InputError("t must be strictly increasing")
    ticks = np.arange(tt[0], tt[-1], interval_s)
    cuts = np.union1d(np.append(ticks, tt[-1]), tt)
    # a sliver shorter than a microsecond from a knot next to a tick adds nothing but rows
    cuts = cuts[np.concatenate([[True], np.diff(cuts) > 1e-6])]
    cuts[-1] = tt[-1]
    px, py = np.interp(cuts, tt, xx), np.interp(cuts, tt, yy)
    return Measurements(cuts[:-1], cuts[1:], px[:-1], py[:-1], px[1:], py[1:],
                        np.zeros(cuts.size - 1, dtype=np.int64))


def simulate(
    sources: Sequence[Source] | Sequence[Sequence[float]],
    det: Detector,
    t: ArrayLike,
    x: ArrayLike,
    y: ArrayLike,
    *,
    interval_s: float = 1.0,
    seed: int | np.random.Generator | None = None,
    decay: Decay | None = None,
    background_usv_h: Background | None = None,
) -> Measurements:
    """Poisson counts per counting interval along a piecewise-linear track.

    The intervals are those of :func:`track_intervals`: ``interval_s`` long from ``t[0]`` (the
    last may be shorter) and cut at the knots ``(t, x, y)``, between which the detector moves in a
    straight line at constant speed. ``background_usv_h`` is as for :func:`expected_counts`.

    Examples
    --------
    >>> det = Detector()
    >>> m = simulate([(1.0, 1.0, 0.3)], det, t=[0, 20], x=[0, 1], y=[1, 1], seed=0)
    >>> len(m), int(m.counts.sum()) > 0
    (20, True)
    """
    rows = track_intervals(t, x, y, interval_s=interval_s)
    rng = np.random.default_rng(seed)
    return rows.with_counts(rng.poisson(expected_counts(
        rows, det, sources, decay=decay, background_usv_h=background_usv_h)))


@dataclass
class CountRate:
    """The true count rate (counts/s, before dead-time losses) of the tube over the floor.

    A plain class, not a closure, so a simulated robot holding it pickles (a mission's checkpoint
    holds its robot). With ``decay`` and ``clock`` set, each source decays from the decay's
    reference time on ``clock`` (the robot's, set once the robot exists); the background does not
    decay.

    Examples
    --------
    >>> rate = CountRate((1.0,), (1.0,), (0.3,), cps_per_usv_h=2.9, background_usv_h=0.1,
    ...                  height_m=0.1)
    >>> round(rate(1.0, 1.0), 2)
    87.29
    >>> rate.decay, rate.clock = Decay("F-18"), lambda: 109.7 * 60.0   # one half-life later
    >>> round(rate(1.0, 1.0), 2)
    43.79
    """

    xs: tuple[float, ...]
    ys: tuple[float, ...]
    strengths: tuple[float, ...]
    cps_per_usv_h: float
    background_usv_h: float
    height_m: float
    decay: Decay | None = None
    clock: Callable[[], float] | None = None
    background_map: Callable[[FloatArray, FloatArray], FloatArray] | None = None

    def __call__(self, x: float, y: float) -> float:
        h2 = self.height_m * self.height_m
        dose = 0.0
        for sx, sy, s in zip(self.xs, self.ys, self.strengths, strict=True):
            dose += s / ((x - sx) ** 2 + (y - sy) ** 2 + h2)
        if self.decay is not None and self.clock is not None:
            # scalar arithmetic, not Decay.factor: the simulated robot calls this every tick
            elapsed = self.clock() - self.decay.reference_time_s
            dose *= 2.0 ** (-elapsed / self.decay.half_life_s)
        background = (self.background_usv_h if self.background_map is None
                      else float(self.background_map(np.array(x), np.array(y))))
        return self.cps_per_usv_h * (background + dose)


def count_rate_function(
    sources: Sequence[Source] | Sequence[Sequence[float]],
    det: Detector,
    *,
    background_usv_h: Background | None = None,
    decay: Decay | None = None,
) -> CountRate:
    """The true count rate (counts/s) at a detector position, for ``hwio.SimRobot(count_rate=)``.

    Dead time is not applied: the simulated robot applies it with its own ``dead_time_s``. With
    ``decay`` the sources decay from its reference time once the returned rate's ``clock`` is
    set.

    Examples
    --------
    >>> rate = count_rate_function([(0.0, 0.0, 1.0)], Detector(height_m=1.0, background_usv_h=0))
    >>> round(rate(0.0, 0.0), 3)
    2.9
    """
    src = source_array(as_sources(sources))
    bg = det.background_usv_h if background_usv_h is None else background_usv_h
    xs, ys, ss = (tuple(src[:, i].tolist()) for i in range(3))
    if callable(bg):
        return CountRate(xs, ys, ss, det.cps_per_usv_h, det.background_usv_h, det.height_m,
                         decay, background_map=bg)
    return CountRate(xs, ys, ss, det.cps_per_usv_h, float(bg), det.height_m, decay)
