"""firmware: the Uno image under simavr: sizes, step-rate accuracy, watchdog stop time."""

from __future__ import annotations

import argparse
from typing import Any

from benchmarks.common import progress, table
from hwio.fakes.avr import (
    CYCLES_PER_S,
    UNO_FLASH,
    UNO_RAM,
    SimulatedBoard,
    build_firmware,
    missing_tools,
    step_rate,
)
from hwio.motorboard import MAX_STEPS_PER_S, WATCHDOG_MS, MotorBoard

SPEEDS = [(1000, -600), (MAX_STEPS_PER_S, -MAX_STEPS_PER_S), (37, 250), (200, 200)]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--watchdog-runs", type=int, default=3, help="watchdog stops to time")
    parser.add_argument("--seconds", type=float, default=1.0,
                        help="simulated seconds over which each step rate is counted")


def run(args: argparse.Namespace) -> dict[str, Any]:
    missing = missing_tools()
    if missing:
        raise SystemExit(f"firmware: needs {', '.join(missing)} (in a source checkout, "
                         "`make firmware-deps` installs the Debian packages)")
    build = build_firmware()
    print(build.report)
    report: dict[str, Any] = {"suite": "firmware", "flash_bytes": build.flash,
                              "ram_bytes": build.ram, "flash_max": UNO_FLASH, "ram_max": UNO_RAM,
                              "step_rates": [], "watchdog": []}
    rows = []
    for left, right in SPEEDS:
        progress("firmware", f"step rate {left}, {right} ...")
        sim = SimulatedBoard(build)
        try:
            with MotorBoard(sim.port, ack_timeout_s=2.0, retries=1) as board:
                sim.hold(board, left, right, 0.1)  # past the start, the speeds are in force
                first = sim.now
                sim.hold(board, left, right, args.seconds)
                last = sim.now
                board.set_speeds(0, 0)
        finally:
            sim.close()
        # the right motor is mounted mirrored: forward is DIR low on its driver
        counted = (step_rate(first, last, "left"), -step_rate(first, last, "right"))
        errors = [(c - s) / s for c, s in zip(counted, (left, right), strict=True)]
        report["step_rates"].append({"commanded": [left, right], "counted": list(counted),
                                     "relative_error": errors})
        rows.append([f"{left}, {right}", f"{counted[0]:.3f}, {counted[1]:.3f}",
                     f"{errors[0]:.1e}, {errors[1]:.1e}"])
    print(table(["commanded steps/s (L, R)", "counted on the STEP pins", "relative error"], rows))
    rows = []
    for k in range(args.watchdog_runs):
        progress("firmware", f"watchdog run {k + 1}/{args.watchdog_runs} ...")
        report["watchdog"].append(_watchdog_stop(build))
        w = report["watchdog"][-1]
        rows.append([str(k), f"{w['last_step_ms']:.1f}", f"{w['drivers_off_ms']:.1f}"])
    print(table(["run", "last step pulse ms", "drivers off ms"], rows))
    print("times after the last command's final byte reached the board's UART, simulated time; "
          f"the firmware counts WATCHDOG_MS = {WATCHDOG_MS} ms from the loop pass that parsed it")
    return report


def _watchdog_stop(build: Any) -> dict[str, float]:
    sim = SimulatedBoard(build)
    try:
        board = MotorBoard(sim.port, ack_timeout_s=2.0, retries=1)
        sim.hold(board, 800, -800, 0.2)
        sim.wait(1.0, board)  # no more commands
        last_command = sim.delimiters[-1]
        stop, enabled = sim.enables[-1]
        after = [s for s in sim.samples if s.cycle > stop]
        last_step = max(after[-1].left_last_step, after[-1].right_last_step)
        board.close()
    finally:
        sim.close()
    if enabled:
        raise RuntimeError("the watchdog did not switch the drivers off")
    return {"last_step_ms": (last_step - last_command) / CYCLES_PER_S * 1e3,
            "drivers_off_ms": (stop - last_command) / CYCLES_PER_S * 1e3}
