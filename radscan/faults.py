"""How a mission notices faults of its robot: a stalled drive and a silent counter.

* :class:`StallWatch`: wheels commanded but no step counted for :data:`STALL_S` means the motor
  board is not driving (it restarted, or the link to it is down and its watchdog stopped the
  wheels). The runner holds the clock of the move it drives, keeps sending the command and goes on
  once the wheels turn again; the filter re-synchronises its odometry on the board's restarted
  step counts (:class:`localize.EkfPose`). Each stall is an incident in the report.
* :class:`CounterWatch`: a Geiger-Muller tube that gives no count for :data:`SILENT_S` although
  the background alone should have given many is broken, not a sign of a clean room: the mission
  aborts with a detector fault and its verdict is "undetermined".

A fault injected in the simulator (:class:`hwio.sim.Fault`) exercises each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

STALL_S = 0.3
"""Commanded wheels that count no step for this long are stalled (the board's 0.5 s watchdog and
a restart both stop them for longer; accelerating from rest takes one control period)."""
MIN_SPEED_MPS = 0.01
"""Commands slower than this may rightly count no step in :data:`STALL_S` (6 steps/s on the thesis
wheels): they never count as a stall."""
SILENT_S = 30.0
"""Seconds without a count after which a tube is suspect (the issue's 30 s)."""
FALSE_ALARM = 1e-3
"""Largest probability that a working tube gives no count in the silent span, for the span to
count as a detector fault: the thesis background (0.1 uSv/h, 2.9 cps per uSv/h) gives 8.7 counts
in 30 s on average, none with probability 1.7e-4."""


@dataclass
class StallWatch:
    """Tells when commanded wheels stopped counting steps, and keeps each stall's span.

    Examples
    --------
    >>> watch = StallWatch()
    >>> [watch.update(t, (0.1, 0.1), (0, 0)) for t in (0.0, 0.2, 0.4, 0.6)]
    [False, False, False, True]
    >>> watch.update(0.7, (0.1, 0.1), (3, 3)), watch.stalls
    (False, [(0.2, 0.7)])
    """

    since: float | None = None
    steps: tuple[int, int] | None = None
    stalled: bool = False
    stalls: list[tuple[float, float]] = field(default_factory=list)

    def update(self, t: float, command: tuple[float, float], steps: tuple[int, int]) -> bool:
        """Feed the time, the command in force and the step counts; True while stalled."""
        moving = steps != self.steps
        self.steps = steps
        if moving or max(abs(command[0]), abs(command[1])) < MIN_SPEED_MPS:
            if self.stalled and self.since is not None:
                self.stalls.append((self.since, t))
            self.since, self.stalled = None, False
            return False
        if self.since is None:
            self.since = t
        self.stalled = t - self.since >= STALL_S
        return self.stalled


@dataclass
class CounterWatch:
    """Raises the alarm when the counter stays at zero implausibly long.

    Parameters
    ----------
    background_cps : float
        Count rate the background alone gives (counts/s), the least a working tube reads.

    Examples
    --------
    >>> watch = CounterWatch(background_cps=0.29)
    >>> [watch.add(10.0, 0) for _ in range(2)], watch.add(10.0, 0)[:34]
    ([None, None], 'detector fault: no count for 30 s,')
    """

    background_cps: float
    silent_s: float = 0.0

    def add(self, seconds: float, counts: int) -> str | None:
        """Add one counting interval; the fault's description once the silence is a fault."""
        self.silent_s = self.silent_s + seconds if counts == 0 else 0.0
        expected = self.background_cps * self.silent_s
        if self.silent_s < SILENT_S - 1e-9 or math.exp(-expected) > FALSE_ALARM:
            return None
        return (f"detector fault: no count for {self.silent_s:.0f} s, where the background "
                f"alone gives {expected:.1f} (a working tube gives none with probability "
                f"{math.exp(-expected):.2g})")
