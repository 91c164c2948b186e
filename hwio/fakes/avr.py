"""The motor-board firmware as built for the Arduino Uno, run on a simulated ATmega328P.

``firmware/avr`` builds the sketch with avr-gcc and the Debian Arduino AVR core, and the libsimavr
harness ``firmware/simavr/radscan_sim.c`` runs it at 16 MHz with UART0 on a pty, reporting the
STEP pulses (signed by the DIR pins), the drivers' enable pin and each frame delimiter reaching the
UART, all in simulated cycles. :class:`SimulatedBoard` wraps a running harness so that
:class:`hwio.MotorBoard` talks to the real firmware image. Needs a source checkout (the
``firmware/`` folder) and the Debian packages of :data:`PACKAGES` (``make firmware-deps``).
"""

from __future__ import annotations

import shutil
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from hwio.errors import DeviceTimeoutError, HwioError
from hwio.motorboard import MotorBoard

ROOT = Path(__file__).resolve().parents[2]
#: The sources; an installed wheel has no firmware/ beside hwio/, only a source checkout has.
FIRMWARE = ROOT / "firmware"
ARDUINO_CORE = Path("/usr/share/arduino/hardware/arduino/avr/cores/arduino/Arduino.h")
PACKAGES = "gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libelf-dev"
CYCLES_PER_S = 16_000_000
CYCLES_PER_MS = CYCLES_PER_S // 1000
UNO_FLASH = 32256  # 32 KiB less the bootloader
UNO_RAM = 2048


def missing_tools() -> list[str]:
    """What the AVR build and the harness need that this machine lacks."""
    tools = ["avr-gcc", "avr-g++", "avr-objcopy", "avr-size", "gcc", "make", "pkg-config"]
    missing = [t for t in tools if shutil.which(t) is None]
    if not (FIRMWARE / "avr" / "Makefile").is_file():
        missing.insert(0, f"a source checkout of radscan (no firmware sources at {FIRMWARE})")
    if not ARDUINO_CORE.exists():
        missing.append("the Arduino AVR core")
    if shutil.which("pkg-config") is not None:
        probe = subprocess.run(["pkg-config", "--exists", "simavr", "simavrparts"], check=False)
        if probe.returncode != 0:
            missing.append("libsimavr")
    return missing


@dataclass(frozen=True)
class Build:
    """The firmware image, the harness, and the image's flash and static RAM in bytes."""

    elf: Path
    sim: Path
    flash: int
    ram: int
    report: str  # what the build printed about the sizes


def build_firmware(build_dir: Path = ROOT / "build" / "avr") -> Build:
    """Build the Uno image and the simavr harness (``make -C firmware/avr``)."""
    missing = missing_tools()
    if missing:
        raise HwioError(f"the firmware build needs {', '.join(missing)}; in a source checkout "
                        f"`make firmware-deps` installs the Debian packages {PACKAGES}")
    out = subprocess.run(["make", "-C", str(FIRMWARE / "avr"), f"BUILD={build_dir}"],
                         check=True, capture_output=True, text=True).stdout
    sizes = subprocess.run(["avr-size", "-A", str(build_dir / "radscan_motor.elf")],
                           check=True, capture_output=True, text=True).stdout
    section = {f[0]: int(f[1]) for f in map(str.split, sizes.splitlines())
               if len(f) == 3 and f[1].isdigit()}
    report = next((line for line in out.splitlines() if "firmware size" in line), "")
    return Build(elf=build_dir / "radscan_motor.elf", sim=build_dir / "radscan_sim",
                 flash=section[".text"] + section[".data"],
                 ram=section[".data"] + section.get(".bss", 0), report=report)


@dataclass(frozen=True)
class Sample:
    """Pin counters at one instant of simulated time (``cycle`` at 16 MHz)."""

    cycle: int
    left: int
    right: int
    enabled: bool
    geiger: int
    left_last_step: int
    right_last_step: int


class SimulatedBoard:
    """radscan_sim running the firmware; ``port`` is its UART0 opened through pyserial.

    Examples
    --------
    >>> sim = SimulatedBoard(build_firmware())                   # doctest: +SKIP
    >>> board = MotorBoard(sim.port)                             # doctest: +SKIP
    """

    def __init__(self, build: Build, *args: str) -> None:
        self._proc = subprocess.Popen(
            [str(build.sim), str(build.elf), *args], stdout=subprocess.PIPE, text=True
        )
        self.samples: list[Sample] = []
        self.enables: list[tuple[int, bool]] = []
        """(cycle, enabled) at each change of the drivers' enable."""
        self.delimiters: list[int] = []
        """Cycle at which each 0x00 frame delimiter reached the board's UART."""
        self.stopped: str | None = None
        pty = self._read_pty()
        threading.Thread(target=self._read_events, daemon=True).start()
        import serial

        self.port = serial.Serial(pty, 115200, timeout=0.01)

    def _read_pty(self) -> str:
        if self._proc.stdout is None:
            raise HwioError("radscan_sim has no output pipe")
        for line in self._proc.stdout:
            if line.startswith("PTY "):
                return line.split()[1]
        raise HwioError("radscan_sim exited before it opened its pty")

    def _read_events(self) -> None:
        if self._proc.stdout is None:
            return
        for line in self._proc.stdout:
            kind, *fields = line.split() or [""]
            if kind == "S":
                s = [int(f) for f in fields]
                self.samples.append(Sample(s[0], s[1], s[2], s[3] == 1, s[4], s[5], s[6]))
            elif kind == "E":
                self.enables.append((int(fields[0]), fields[1] == "1"))
            elif kind == "R":
                self.delimiters.append(int(fields[0]))
            elif kind == "X":
                self.stopped = fields[0]

    @property
    def now(self) -> Sample:
        while not self.samples:
            self._check_running()
            time.sleep(0.005)
        return self.samples[-1]

    def wait(self, seconds: float, board: MotorBoard | None = None) -> Sample:
        """Let ``seconds`` of simulated time pass, reading the board's reports meanwhile."""
        target = self.now.cycle + round(seconds * CYCLES_PER_S)
        deadline = time.monotonic() + 30 * seconds + 10  # a loaded machine runs the AVR slower
        while self.now.cycle < target:
            self._check_running()
            if time.monotonic() > deadline:
                raise DeviceTimeoutError("the simulation stalled")
            if board is not None:
                board.poll()
            else:
                time.sleep(0.005)
        return self.now

    def hold(self, board: MotorBoard, left: int, right: int, seconds: float) -> None:
        """Command the speeds and keep re-sending them (feeding the watchdog) for ``seconds``."""
        end = self.now.cycle + round(seconds * CYCLES_PER_S)
        while self.now.cycle < end:
            board.set_speeds(left, right)
            self.wait(0.05, board)

    def _check_running(self) -> None:
        if self.stopped is not None:
            raise HwioError(f"the simulated CPU stopped (simavr state {self.stopped})")
        if self._proc.poll() is not None:
            raise HwioError(f"radscan_sim exited with {self._proc.returncode}")

    def close(self) -> None:
        self.port.close()
        self._proc.terminate()
        self._proc.wait(timeout=5)


def step_rate(first: Sample, last: Sample, wheel: str) -> float:
    """Mean step rate between the last pulses before two samples: exact up to the step timing."""
    steps = getattr(last, wheel) - getattr(first, wheel)
    cycles = getattr(last, f"{wheel}_last_step") - getattr(first, f"{wheel}_last_step")
    return steps * CYCLES_PER_S / cycles
