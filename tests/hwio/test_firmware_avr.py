"""The motor-board firmware as built for the Arduino Uno (avr-gcc, Arduino AVR core), run on a
simulated ATmega328P at 16 MHz (libsimavr, firmware/simavr/radscan_sim.c) with :class:`MotorBoard`
talking to it over the simulated UART0's pty. The harness counts the STEP pulses (signed by the DIR
pins) and watches the drivers' enable pin, all in simulated time, so these tests check what the
board does, not what the board code computes.

The harness paces the simulation at wall-clock speed at most, so the host's timeouts mean what they
mean on the robot; on a loaded machine simulated time runs slower, which the tests allow for by
measuring in simulated time only.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterator

import pytest

from hwio.fakes.avr import (
    CYCLES_PER_MS,
    CYCLES_PER_S,
    PACKAGES,
    UNO_FLASH,
    UNO_RAM,
    Build,
    SimulatedBoard,
    build_firmware,
    missing_tools,
    step_rate,
)
from hwio.fakes.motorboard import FIRMWARE_VERSION
from hwio.framing import FrameDecoder, encode_frame
from hwio.motorboard import (
    MAX_STEPS_PER_S,
    PROTOCOL_VERSION,
    WATCHDOG_MS,
    Ack,
    AckStatus,
    Battery,
    FirmwareVersion,
    Geiger,
    MotorBoard,
    MsgType,
    Odometry,
    speed_payload,
)

pytestmark = pytest.mark.firmware


@pytest.fixture(scope="session")
def avr_build() -> Build:
    missing = missing_tools()
    if missing:
        pytest.skip(
            f"AVR toolchain missing ({', '.join(missing)}): `make firmware-deps` installs the "
            f"Debian packages {PACKAGES}"
        )
    build = build_firmware()
    assert "firmware size: flash" in build.report  # the build prints the sizes
    return build


@pytest.fixture()
def simulate(avr_build: Build) -> Iterator[Callable[..., SimulatedBoard]]:
    started: list[SimulatedBoard] = []

    def start(*args: str) -> SimulatedBoard:
        started.append(SimulatedBoard(avr_build, *args))
        return started[-1]

    yield start
    for sim in started:
        sim.close()


def open_board(sim: SimulatedBoard) -> MotorBoard:
    # one try with a long wait: a command lost on the link fails the test instead of being resent
    return MotorBoard(sim.port, ack_timeout_s=2.0, retries=1)


def test_firmware_fits_the_uno(avr_build: Build) -> None:
    assert 0 < avr_build.flash <= UNO_FLASH
    # static RAM must leave a quarter of the 2 KiB to the stack
    assert 0 < avr_build.ram <= UNO_RAM * 3 // 4


def test_firmware_reports_its_version(simulate: Callable[..., SimulatedBoard]) -> None:
    sim = simulate()
    with open_board(sim) as board:
        board.wait_ready(timeout_s=60.0)  # generous: a loaded machine runs the AVR slower
        version = board.version(timeout_s=60.0)
        assert version == FirmwareVersion(PROTOCOL_VERSION, *FIRMWARE_VERSION)
        assert board.version_info is version and str(version) == "1.1.0"
        assert (board.lost_frames, board.bad_frames) == (0, 0)


@pytest.mark.parametrize(
    ("left", "right"), [(1000, -600), (MAX_STEPS_PER_S, -MAX_STEPS_PER_S), (37, 250)]
)
def test_wheel_speeds_become_step_rates_and_odometry(
    simulate: Callable[..., SimulatedBoard], left: int, right: int
) -> None:
    sim = simulate()
    with open_board(sim) as board:
        sim.hold(board, left, right, 0.1)  # past the start, the speeds are in force
        first, odo_first = sim.now, board.wait_odometry(1.0)
        sim.hold(board, left, right, 1.0)
        last, odo_last = sim.now, board.wait_odometry(1.0)
        # the right motor is mounted mirrored: forward is DIR low on its driver
        assert step_rate(first, last, "left") == pytest.approx(left, rel=2e-3)
        assert step_rate(first, last, "right") == pytest.approx(-right, rel=2e-3)
        dt = (odo_last.t_ms - odo_first.t_ms) / 1000
        for wheel, sps in (("left_steps", left), ("right_steps", right)):
            steps = getattr(odo_last, wheel) - getattr(odo_first, wheel)
            assert steps == pytest.approx(sps * dt, rel=0.01, abs=3)
        board.set_speeds(0, 0)
        stopped = sim.wait(0.1, board)
        odo = board.wait_odometry(1.0)
    # once the wheels stand, the board's counts are exactly the pulses it sent
    assert (odo.left_steps, odo.right_steps) == (stopped.left, -stopped.right)


def test_watchdog_stops_the_wheels_half_a_second_after_the_last_command(
    simulate: Callable[..., SimulatedBoard],
) -> None:
    sim = simulate()
    board = open_board(sim)
    sim.hold(board, 800, -800, 0.2)
    sim.wait(1.0, board)  # no more commands
    last_command = sim.delimiters[-1]
    first_enable, *_, (stop, enabled) = sim.enables
    assert first_enable[0] > sim.delimiters[0]  # drivers off until the first command
    assert not enabled and stop > last_command
    stop_s = (stop - last_command) / CYCLES_PER_S
    # WATCHDOG_MS counted in the firmware's millis() from the loop pass that took the command,
    # then at most a few loop passes: the drivers are off within 0.5 s
    assert WATCHDOG_MS / 1000 <= stop_s <= 0.5
    after = [s for s in sim.samples if s.cycle > stop]
    assert after and all((s.left, s.right) == (after[0].left, after[0].right) for s in after)
    assert max(after[-1].left_last_step, after[-1].right_last_step) < stop
    while board.status is None or board.status.t_ms * CYCLES_PER_MS < stop:
        sim.wait(0.1, board)
    assert board.status.watchdog_stopped


def corrupted(rng: random.Random, wire: bytes) -> bytes:
    """One damaged frame, ending in its delimiter so the next frame is intact."""
    kind = rng.randrange(3)
    if kind == 0:  # one flipped bit; CRC-16 catches every single-bit error
        damaged = bytearray(wire[:-1])
        damaged[rng.randrange(len(damaged))] ^= 1 << rng.randrange(8)
        return bytes(damaged) + b"\x00"
    if kind == 1:  # truncated
        return wire[: rng.randrange(1, len(wire) - 1)] + b"\x00"
    return bytes(rng.randrange(1, 256) for _ in range(rng.randrange(50, 90))) + b"\x00"  # too long


def test_bad_frames_are_rejected_and_counted_while_good_ones_pass(
    simulate: Callable[..., SimulatedBoard],
) -> None:
    rng = random.Random(9)
    sim = simulate()
    board = open_board(sim)
    injected = []
    for i in range(40):
        speeds = rng.randrange(-2000, 2000), rng.randrange(-2000, 2000)
        assert board.set_speeds(*speeds).status == AckStatus.OK
        bad = corrupted(
            rng, encode_frame(200 + i % 50, MsgType.SET_SPEED, speed_payload(3999, 3999))
        )
        sim.port.write(bad)
        injected.append(bad)
    reference = FrameDecoder()
    assert reference.feed(b"".join(injected)) == []
    sent_at = sim.now.cycle
    while board.status is None or board.status.t_ms * CYCLES_PER_MS < sent_at:
        sim.hold(board, 10, 10, 0.1)
    assert board.status.rx_errors == reference.errors
    assert (board.bad_frames, board.lost_frames) == (0, 0)


@pytest.mark.slow
def test_soak_of_thousands_of_frames_loses_nothing(
    simulate: Callable[..., SimulatedBoard],
) -> None:
    rng = random.Random(8)
    sim = simulate()
    board = open_board(sim)
    window, commands = 4, 2000
    acked: list[int] = []
    odometry: list[Odometry] = []
    for start in range(0, commands, window):
        seqs = [(start + k) % 256 for k in range(window)]
        sim.port.write(
            b"".join(
                encode_frame(
                    s,
                    MsgType.SET_SPEED,
                    speed_payload(rng.randrange(-4000, 4001), rng.randrange(-4000, 4001)),
                )
                for s in seqs
            )
        )
        got: list[Ack] = []
        # the acks take milliseconds of simulated time: half a simulated second means one is lost
        until = sim.now.cycle + CYCLES_PER_S // 2
        idle = 0  # polls in a row during which no simulated time passed
        while len(got) < window and (before := sim.now.cycle) < until:
            for msg in board.poll():
                if isinstance(msg, Ack):
                    got.append(msg)
                elif isinstance(msg, Odometry):
                    odometry.append(msg)
            idle = idle + 1 if sim.now.cycle == before else 0
            assert idle < 1000, "the simulation stopped: 1000 polls without a simulated cycle"
        assert got == [Ack(s, AckStatus.OK) for s in seqs]
        acked += seqs
    board.set_speeds(0, 0)
    stopped = sim.wait(0.1, board)
    final = board.wait_odometry(1.0)
    assert len(acked) == commands
    # every board frame arrived (no sequence gap), none was damaged, the board saw no bad frame
    assert (board.lost_frames, board.bad_frames) == (0, 0)
    assert board.status is not None and board.status.rx_errors == 0
    assert max(b.t_ms - a.t_ms for a, b in zip(odometry, odometry[1:], strict=False)) <= 60
    # thousands of speed and direction changes, and not one step miscounted
    assert (final.left_steps, final.right_steps) == (stopped.left, -stopped.right)


@pytest.mark.slow
def test_battery_current_and_geiger_reports(simulate: Callable[..., SimulatedBoard]) -> None:
    # 12 V through the 1:3 divider on A0; 1 A on the ACS712 (2.5 V + 185 mV/A) on A1; 50 counts/s
    sim = simulate("--a0-mv", "4000", "--a1-mv", "2685", "--geiger-hz", "50")
    board = open_board(sim)
    reports: list[Battery | Geiger] = []
    while sum(isinstance(r, Geiger) for r in reports) < 3:
        sim.wait(0.05)
        reports += [m for m in board.poll() if isinstance(m, Battery | Geiger)]
    battery = next(r for r in reports if isinstance(r, Battery))
    assert battery.voltage_mv == pytest.approx(12000, abs=30)  # one ADC step is 14.7 mV here
    assert battery.current_ma == pytest.approx(1000, abs=30)  # and 26 mA here
    geiger = [r for r in reports if isinstance(r, Geiger)]
    for a, b in zip(geiger, geiger[1:], strict=False):
        assert b.counts - a.counts == pytest.approx(50 * (b.t_ms - a.t_ms) / 1000, abs=1)
    assert geiger[-1].counts <= sim.now.geiger
