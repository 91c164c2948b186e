"""The one controller interface, and the wheel-speed saturation every controller shares."""

from __future__ import annotations

import abc
import math

import numpy as np
from numpy.typing import ArrayLike

from trajopt.control.reference import Reference
from trajopt.errors import InvalidTimeError, TrajoptError
from trajopt.robot_model import Limits


class ControlError(TrajoptError, RuntimeError):
    """A controller was used out of order (a command before :meth:`Controller.reset`) or computed
    a speed that is not finite."""


#: Largest |x| or |y| a controller accepts in a pose, metres.
MAX_POSITION_M = 1e6


class InvalidPoseError(TrajoptError, ValueError):
    """A pose handed to a controller is not three finite numbers ``[x, y, theta]``."""


def saturate(v: float, w: float, limits: Limits) -> tuple[float, float]:
    """Wheel speeds (left, right) of ``(v, w)`` within ``limits``, curvature kept.

    ``v`` and ``w`` are first clipped to ``v_max`` and ``w_max``; when a wheel would still exceed
    ``wheel_speed`` both wheels are scaled down together, so the robot keeps the commanded
    curvature and only slows (eq. 4.26-4.27 for the mapping).

    Examples
    --------
    >>> [round(s, 4) for s in saturate(0.1, 2.0, Limits(wheel_speed=0.2, track_width=0.2))]
    [-0.0667, 0.2]

    Raises
    ------
    ControlError
        When ``v`` or ``w`` is not finite (``min``/``max`` would turn a NaN into a full-speed
        command).
    """
    if not (math.isfinite(v) and math.isfinite(w)):
        raise ControlError(f"v and w must be finite to become wheel speeds, got v={v!r}, w={w!r}")
    v = max(-limits.v_max, min(limits.v_max, v))
    w = max(-limits.w_max, min(limits.w_max, w))
    half = w * limits.track_width / 2.0
    left, right = v - half, v + half
    peak = max(abs(left), abs(right))
    if peak > limits.wheel_speed:
        scale = limits.wheel_speed / peak
        left, right = left * scale, right * scale
    return float(left), float(right)


class Controller(abc.ABC):
    """A tracking controller: :meth:`reset` with a reference, then :meth:`command` each period.

    Subclasses implement :meth:`_start` (prepare for a new reference) and :meth:`_control` (body
    speed and turn rate for a pose at a time); the base class checks input, applies the wheel
    limits and stops the robot once :attr:`finished`.

    Parameters
    ----------
    limits : Limits, optional
        Wheel speed limit and track width used to turn (v, w) into wheel speeds.

    Attributes
    ----------
    finished : bool
        True once the controller considers the reference driven; commands are then (0, 0).
    """

    name = "controller"

    def __init__(self, limits: Limits | None = None) -> None:
        self.limits = limits if limits is not None else Limits()
        self.finished = False
        self._ref: Reference | None = None

    @property
    def reference(self) -> Reference:
        """The reference being tracked."""
        if self._ref is None:
            raise ControlError(f"{type(self).__name__}: call reset(reference) before command()")
        return self._ref

    def reset(self, reference: Reference) -> None:
        """Start tracking ``reference`` from its beginning."""
        if not isinstance(reference, Reference):
            raise TypeError(f"reference must be a Reference, got {type(reference).__name__}")
        self._ref = reference
        self.finished = False
        self._start(reference)

    def command(self, pose: ArrayLike, t: float) -> tuple[float, float]:
        """Wheel speeds (left, right) in m/s for ``pose = [x, y, theta]`` at time ``t`` seconds
        (measured from the start of the reference)."""
        ref = self.reference
        p = np.asarray(pose, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InvalidPoseError(f"pose must be three finite numbers [x, y, theta], got {pose!r}")
        if max(abs(p[0]), abs(p[1])) > MAX_POSITION_M:
            # no estimate of a robot in a room lies this far out; the gains times such an error
            # overflow to an infinite speed
            raise InvalidPoseError(
                f"pose x and y must be within +-{MAX_POSITION_M:g} m, got {pose!r}")
        if not math.isfinite(t):
            raise InvalidTimeError(f"t must be a finite time in seconds, got {t!r}")
        if not self.finished:
            v, w = self._control(ref, float(p[0]), float(p[1]), float(p[2]), float(t))
        if self.finished:
            return 0.0, 0.0
        return saturate(v, w, self.limits)

    @abc.abstractmethod
    def _start(self, reference: Reference) -> None:
        """Prepare internal state for a new reference."""

    @abc.abstractmethod
    def _control(
        self, ref: Reference, x: float, y: float, theta: float, t: float
    ) -> tuple[float, float]:
        """Body speed and turn rate; set ``self.finished`` when done."""
