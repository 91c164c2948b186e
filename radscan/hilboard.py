"""The motor boards of ``radscan hil``: hwio's Python board (``--board fake``) and the real
ATmega328P image on simavr (``--board firmware``), each behind a pty and each feeding the hil's
world model (:mod:`radscan.hil`) with the wheel steps it makes, on its own clock.

:class:`FirmwareBoard` runs ``firmware/simavr``'s harness (``radscan_sim --rate-stdin``) on the
image ``make firmware`` builds: its UART0 is the pty, its STEP pins are counted (signed by the DIR
pins) in simulated cycles and reported every :data:`REPORT_MS` of simulated time. Each report is
one world update: the steps give the pose, the pose gives the tube's true count rate there, which
goes back down the harness's stdin, where it drives the Geiger input D9 as a Poisson process of
that rate (thinned by the tube's dead time) from that simulated instant on. The firmware counts
those pulses in its pin-change interrupt and reports them in GEIGER as it does on the robot.
Needs a source checkout and the Debian packages of :data:`hwio.fakes.avr.PACKAGES`.
"""

from __future__ import annotations

import logging
import subprocess
import threading
from collections.abc import Callable
from typing import IO

from hwio.errors import HwioError
from hwio.fakes import FakeMotorBoard
from hwio.fakes.avr import CYCLES_PER_S, PACKAGES, Build, build_firmware, missing_tools
from radscan.errors import RadscanError

log = logging.getLogger(__name__)

#: Simulated ms between the harness's step reports, each one world update (the fake board's
#: integration step is 5 ms too).
REPORT_MS = 5
#: The A0 and A1 inputs, mV: 12.0 V on the battery divider and 350 mA on the current sensor
#: (the fake board's defaults; see read_millivolts and read_milliamps in the sketch).
BATTERY_A0_MV, CURRENT_A1_MV = 4000, 2565

#: ``world(steps, now_ms) -> counts``: the fake board's hook (the tube's counts so far).
FakeWorld = Callable[[tuple[int, int], int], int]
#: ``world(steps, t_s, counts) -> rate``: the firmware board's hook, given the pulses the harness
#: drove into D9 so far; returns the tube's true count rate (counts/s) at the new pose.
FirmwareWorld = Callable[[tuple[int, int], float, int], float]


class BoardError(RadscanError, RuntimeError):
    """The hil's firmware board cannot be built or started, or stopped running."""


class FakeBoard(FakeMotorBoard):
    """The fake board, advancing the world whenever it integrates its wheels (before commands):
    ``world(steps, now_ms)`` returns the counts it reports."""

    world: FakeWorld

    def _tick(self) -> None:
        now = self._clock_ms()
        self._integrate(now)
        self.geiger_counts = self.world(self.steps, now)

    def on_bytes(self, data: bytes) -> bytes:
        self._tick()
        return super().on_bytes(data)

    def on_idle(self) -> bytes:
        self._tick()
        return super().on_idle()


def firmware_build() -> Build:
    """The firmware image and the harness, built if needed (``make -C firmware/avr``).

    Raises
    ------
    BoardError
        This machine lacks the tools or the sources; the message names them and the packages.
    """
    missing = missing_tools()
    if missing:
        raise BoardError(f"--board firmware needs {', '.join(missing)}; in a source checkout "
                         f"`make firmware-deps` installs the Debian packages {PACKAGES}")
    try:
        return build_firmware()
    except (HwioError, subprocess.CalledProcessError) as exc:
        raise BoardError(f"--board firmware: the firmware build failed: {exc}") from None


class FirmwareBoard:
    """The firmware image on simavr behind a pty (:attr:`url`), fed by ``world`` (see the
    module's summary); :meth:`start` it, :meth:`stop` it.

    Parameters
    ----------
    world : FirmwareWorld
        Called in the reader thread at each report: the steps (left, right; forward positive),
        the board's time (s) and the pulses driven so far; returns the true count rate there.
    build : Build
        The image and the harness (:func:`firmware_build`).
    seed : int
        Seeds the harness's Poisson pulses.
    dead_time_s : float
        The tube's dead time (a pulse within it of the last counted one is lost).
    speed : float
        Simulated seconds per wall second at most (the harness's ``--speed``).

    Attributes
    ----------
    url : str
        The pty of the board's UART0 once started ("" before).
    error : str or None
        Why the harness stopped, once it has (None while it runs).
    """

    def __init__(self, world: FirmwareWorld, build: Build, *, seed: int, dead_time_s: float,
                 speed: float = 1.0) -> None:
        self.world, self.url = world, ""
        self.error: str | None = None
        self._args = [str(build.sim), str(build.elf), "--rate-stdin", "--seed", str(seed),
                      "--dead-time-us", f"{dead_time_s * 1e6:.3f}", "--speed", f"{speed:g}",
                      "--report-ms", str(REPORT_MS), "--a0-mv", str(BATTERY_A0_MV),
                      "--a1-mv", str(CURRENT_A1_MV)]
        self._proc: subprocess.Popen[str] | None = None
        self._reader: threading.Thread | None = None

    def start(self) -> FirmwareBoard:
        """Start the harness, wait for its pty and follow its reports in a daemon thread."""
        proc = self._proc = subprocess.Popen(self._args, stdin=subprocess.PIPE,
                                             stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None and proc.stdin is not None  # both are pipes
        for line in proc.stdout:
            if line.startswith("PTY "):
                self.url = line.split()[1]
                break
        else:
            raise BoardError(f"radscan_sim exited with {proc.wait()} before it opened its pty")
        self._reader = threading.Thread(target=self._follow, args=(proc.stdout, proc.stdin),
                                        name="hil-firmware", daemon=True)
        self._reader.start()
        return self

    def _follow(self, events: IO[str], rates: IO[str]) -> None:
        """Each step report (``S cycle left right ...``) is one world update; a new rate goes
        back to the harness. The right motor is mounted mirrored: forward is DIR low."""
        sent = -1.0
        for line in events:
            kind, *fields = line.split() or [""]
            if kind == "X":
                self.error = f"the simulated CPU stopped (simavr state {fields[0]})"
            if kind != "S":
                continue
            cycle, left, right, _enabled, pulses = (int(f) for f in fields[:5])
            rate = self.world((left, -right), cycle / CYCLES_PER_S, pulses)
            if rate != sent:
                try:
                    rates.write(f"G {rate:.9g}\n")
                    rates.flush()
                except (BrokenPipeError, ValueError):  # the harness is gone, or stop() closed it
                    break
                sent = rate
        if self.error is None:
            self.error = "radscan_sim exited"
        log.info("hil firmware board: %s", self.error)

    def stop(self) -> None:
        """Stop the harness (its pty goes with it) and the reader."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if self._reader is not None:
            self._reader.join(timeout=5)
        for pipe in (proc.stdin, proc.stdout):
            if pipe is not None:
                try:
                    pipe.close()
                except BrokenPipeError:
                    pass
        self.url = ""
