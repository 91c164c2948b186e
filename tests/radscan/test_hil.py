"""``radscan hil``: the world model's kinematics and counts (the pure update, exact against the
formulas), the written configuration against ``radscan check``, a clean stop on SIGTERM, and one
whole mission of ``radscan scan --robot`` over the simulated hardware on each board (slow: real
time; the firmware board's also needs simavr, as the firmware tests do)."""

from __future__ import annotations

import copy
import dataclasses
import datetime
import json
import math
import os
import re
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hwio.fakes.avr import PACKAGES, missing_tools
from hwio.hardware import UWB_PERIOD_S
from hwio.motorboard import MsgType
from hwio.robot import THESIS_STEPS_PER_REV, THESIS_TRACK_WIDTH_M, THESIS_WHEEL_DIAMETER_M
from radscan import hilboard, preflight, robots
from radscan.cli import main
from radscan.errors import RobotConfigError
from radscan.hil import Hil, WorldState, advance, world_model
from radscan.robotconfig import EXAMPLE, load_robot_config
from radscan.scenario import load_scenario

STEP_M = math.pi * THESIS_WHEEL_DIAMETER_M / THESIS_STEPS_PER_REV
B = THESIS_TRACK_WIDTH_M
ROOT = Path(__file__).resolve().parents[2]


def _room(sources: list[dict[str, float]], **detector: float) -> dict[str, Any]:
    """The 1.5 x 1.5 m room of 0.5 m cells (four waypoints, start at (0.5, 0.5))."""
    return {"name": "hil room", "room": {"width_m": 1.5, "height_m": 1.5, "cell_m": 0.5},
            "trigger": 0.15, "sources": sources, **({"detector": detector} if detector else {})}


def _still(model: Any, state: WorldState, until_s: float, tick_s: float,
           rng: np.random.Generator) -> WorldState:
    """``state`` advanced at rest to board time ``until_s`` in ticks of ``tick_s``."""
    t0 = state.t_s
    for k in range(1, round((until_s - t0) / tick_s) + 1):
        state = advance(model, state, state.steps, t0 + k * tick_s, rng)
    return state


# --- the world model ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def big_room() -> Any:
    """A 4 x 4 m room with no source and no obstacle (the walls far away)."""
    return world_model(load_scenario({"room": {"width_m": 4.0, "height_m": 4.0, "cell_m": 0.5},
                                      "trigger": 0.15}))


def test_equal_steps_drive_straight_along_the_heading(big_room: Any) -> None:
    state = WorldState(1.0, 1.5, 0.3, (10, 10), 0.0)
    moved = advance(big_room, state, (410, 410), 1.0, np.random.default_rng(0))
    d = 400 * STEP_M
    assert (moved.x, moved.y) == pytest.approx((1.0 + d * math.cos(0.3), 1.5 + d * math.sin(0.3)),
                                               abs=1e-12)
    assert moved.theta == pytest.approx(0.3, abs=1e-12) and moved.steps == (410, 410)


def test_opposite_steps_turn_on_the_spot(big_room: Any) -> None:
    state = WorldState(2.0, 2.0, 0.0, (0, 0), 0.0)
    turned = advance(big_room, state, (-100, 100), 1.0, np.random.default_rng(0))
    assert (turned.x, turned.y) == pytest.approx((2.0, 2.0), abs=1e-12)
    assert turned.theta == pytest.approx(200 * STEP_M / B, abs=1e-12)


def test_unequal_steps_follow_the_circle_about_the_instantaneous_centre(big_room: Any) -> None:
    x0, y0, th0 = 1.2, 1.4, 0.4
    dl, dr = 100 * STEP_M, 300 * STEP_M
    radius, dth = B / 2 * (dl + dr) / (dr - dl), (dr - dl) / B  # the ICC formula
    want = (x0 - radius * math.sin(th0) + radius * math.sin(th0 + dth),
            y0 + radius * math.cos(th0) - radius * math.cos(th0 + dth), th0 + dth)
    state = WorldState(x0, y0, th0, (0, 0), 0.0)
    once = advance(big_room, state, (100, 300), 1.0, np.random.default_rng(0))
    assert (once.x, once.y, once.theta) == pytest.approx(want, abs=1e-12)
    # integrated as the board makes the steps, in 50 ticks at constant rates: the same arc
    ticked = state
    for k in range(1, 51):
        ticked = advance(big_room, ticked, (2 * k, 6 * k), k / 50, np.random.default_rng(0))
    assert (ticked.x, ticked.y, ticked.theta) == pytest.approx(want, abs=1e-12)


def test_a_wall_stops_the_body_and_the_wheels_slip() -> None:
    model = world_model(load_scenario(_room([])))
    state = WorldState(0.5, 0.5, 0.0, (0, 0), 0.0)
    for k in range(1, 101):  # 1 m ahead: through the wall at x = 1.5 if nothing stopped it
        state = advance(model, state, (k * 32, k * 32), k * 0.05, np.random.default_rng(k))
    assert 1.25 < state.x <= 1.5 - model.body_radius_m and state.collisions > 0
    back = advance(model, state, (state.steps[0] - 320, state.steps[1] - 320), 6.0,
                   np.random.default_rng(0))
    assert back.x == pytest.approx(state.x - 320 * STEP_M, abs=1e-12)


@pytest.mark.parametrize("dead_time_s", [0.0, 0.002])
def test_counts_at_rest_near_a_source_come_at_the_recorded_rate(dead_time_s: float) -> None:
    scenario = load_scenario(_room([{"x": 1.0, "y": 1.0, "strength": 0.3}],
                                   dead_time_s=dead_time_s))
    model = world_model(scenario)
    det, seconds = scenario.detector, 600.0
    n = det.cps_per_usv_h * (det.background_usv_h + 0.3 / (0.05**2 + det.height_m**2))
    mean = n / (1 + n * dead_time_s) * seconds  # non-paralysable dead time
    state = _still(model, WorldState(1.05, 1.0, 0.0, (0, 0), 0.0), seconds, 0.01,
                   np.random.default_rng(11))
    # a Poisson band (the dead time makes the counts less variable, never more)
    assert abs(state.counts - mean) < 4 * math.sqrt(mean)
    if dead_time_s:
        assert n * seconds - state.counts > 20 * math.sqrt(mean)  # the losses show


def test_the_counts_do_not_depend_on_how_often_the_board_ticks() -> None:
    model = world_model(load_scenario(_room([{"x": 1.0, "y": 1.0, "strength": 0.3}])))
    start = WorldState(0.5, 0.5, 0.0, (0, 0), 0.0)
    fine = _still(model, start, 60.0, 0.005, np.random.default_rng(3))
    coarse = _still(model, start, 60.0, 0.5, np.random.default_rng(3))
    assert fine.counts == coarse.counts > 0


# --- the devices on their ptys ------------------------------------------------------------------
SEED = 4


def test_the_written_configuration_passes_radscan_check(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = load_scenario(_room([]))
    # 20 board seconds a second: the whole world runs on the board's clock
    hil = Hil(scenario, seed=SEED, time_scale=20.0)
    # the counts at rest are the seed's, whenever they are read: every 30 s window of the first
    # 300 s passes the tube check (so the check's outcome does not hang on the machine's pace)
    at_rest, rng = [], copy.deepcopy(hil.rng)
    state = dataclasses.replace(hil.state, t_s=0.0)
    for k in range(1, 3001):
        state = advance(hil.model, state, (0, 0), k * 0.1, rng)
        at_rest.append(state.counts)
    cps = scenario.detector.cps_per_usv_h * scenario.detector.background_usv_h
    for window in (300, 310):
        counts = np.subtract(at_rest[window:], at_rest[:-window])
        assert all(preflight.judge_counts(int(c), window / 10, cps).passed
                   for c in (counts.min(), counts.max()))
    with hil:
        path = hil.write_config(tmp_path / "robot.toml")
        config = load_robot_config(path)
        assert main(["check", "--robot", str(path), "--out", str(tmp_path)]) == 0
        speeds = {f.payload for f in hil.board.commands if f.msg_type == MsgType.SET_SPEED}
    assert config.simulated and config.name == "radscan-hil"
    assert (config.board_port, config.uwb_port, config.range_port) == (
        hil.board.url, hil.tag.url, hil.urg.url) and config.range_kind == "urg"
    assert [(a.id, a.x, a.y) for a in config.anchors] == [
        (a.anchor_id, a.x, a.y) for a in hil.anchors]
    tube = config.detector
    assert (tube.model, tube.calibrated) == ("simulated", datetime.date.today())
    assert (tube.cps_per_usv_h, tube.dead_time_s) == (2.9, 0.00019)
    out = capsys.readouterr().out
    assert "all checks passed" in out and "4 of 4 anchors answer" in out
    assert speeds == {bytes(4)} and hil.state.steps == (0, 0)  # nothing but standstills
    assert (hil.state.x, hil.state.y) == (0.5, 0.5)


def test_the_devices_share_one_world(tmp_path: Path) -> None:
    scenario = load_scenario(_room([]))
    with Hil(scenario, seed=2) as hil:
        config = load_robot_config(hil.write_config(tmp_path / "robot.toml"))
        robot = robots.hardware_robot(config)(scenario, np.array([0.5, 0.5, 0.0]),
                                              np.random.default_rng(0))
        try:
            simulated, ahead = robot.simulated, robot.forward_range()  # the wall 1 m ahead
            robot.set_wheel_speeds(0.1, 0.1)
            robot.sleep(1.0)
            robot.stop()
            robot.sleep(0.2)
            odo, after = robot.read_odometry(), robot.forward_range()
            fixes = []
            for _ in range(12):
                robot.sleep(UWB_PERIOD_S)  # the tag is asked once per period
                fixes += [(f.x, f.y) for f in [robot.read_uwb()] if f is not None]
        finally:
            robot.close()
        state = hil.state
    assert simulated and robot.real_time
    # the pose is the board's steps on the arc; the URG and the tag see the robot there
    assert odo.left_steps == odo.right_steps == state.steps[0] == state.steps[1] > 0
    moved = state.x - 0.5
    assert moved == pytest.approx(odo.left_steps * STEP_M, abs=1e-9)
    assert (state.y, state.theta) == (0.5, 0.0)
    assert ahead == pytest.approx(1.0, abs=0.05) and after == pytest.approx(1.0 - moved, abs=0.05)
    assert len(fixes) >= 10  # the thesis's mean error (-0.074, -0.013) m shows in their mean
    assert np.mean(fixes, axis=0) == pytest.approx((state.x - 0.074, 0.5 - 0.013), abs=0.04)


def test_the_simulated_flag_of_a_configuration(tmp_path: Path) -> None:
    assert not load_robot_config(EXAMPLE).simulated
    path = tmp_path / "robot.toml"
    path.write_text(EXAMPLE.read_text().replace("[robot]\n", "[robot]\nsimulated = 1\n"))
    with pytest.raises(RobotConfigError, match="robot.simulated must be true or false, got 1"):
        load_robot_config(path)


def _start_hil(tmp_path: Path, scenario: dict[str, Any], seed: int, board: str = "fake"
               ) -> tuple[subprocess.Popen[str], Path]:
    scenario_file, config = tmp_path / "room.json", tmp_path / "robot.toml"
    scenario_file.write_text(json.dumps(scenario))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "radscan", "hil", "--scenario",
                             str(scenario_file), "--write-config", str(config), "--seed",
                             str(seed), "--board", board], stdout=subprocess.PIPE, text=True,
                            env=env)
    assert proc.stdout is not None
    lines = []
    for line in proc.stdout:  # blocks until the hil is ready, or ends if it dies
        lines.append(line)
        if line.startswith("hil running"):
            break
    assert lines and lines[-1].startswith("hil running"), lines
    assert lines[0] == f"robot configuration: {config.resolve()}\n"
    return proc, config


def _stop_hil(proc: subprocess.Popen[str], signum: int) -> str:
    proc.send_signal(signum)
    rest, _ = proc.communicate()
    assert proc.returncode == 0, rest
    return rest


def test_the_hil_runs_until_sigterm_and_stops_cleanly(tmp_path: Path) -> None:
    proc, config = _start_hil(tmp_path, _room([]), seed=1)
    try:
        assert load_robot_config(config).simulated
        assert Path(load_robot_config(config).board_port).exists()
    finally:
        rest = _stop_hil(proc, signal.SIGTERM)
    assert rest.startswith("hil stopped at ") and "0 collisions" in rest


def test_the_firmware_board_without_its_tools_is_refused_naming_them(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(hilboard, "missing_tools", lambda: ["avr-gcc", "libsimavr"])
    # not bad input (exit 2) but a machine without the tools: exit 1, naming them
    assert main(["hil", "--scenario", "thesis-room", "--board", "firmware", "--write-config",
                 str(tmp_path / "robot.toml")]) == 1
    err = capsys.readouterr().err
    assert "--board firmware needs avr-gcc, libsimavr" in err and "make firmware-deps" in err
    assert not (tmp_path / "robot.toml").exists()


def _firmware_tools() -> None:
    """Skip, naming what is missing, where the firmware image cannot be built and simulated."""
    missing = missing_tools()
    if missing:
        pytest.skip(f"AVR toolchain missing ({', '.join(missing)}): `make firmware-deps` "
                    f"installs the Debian packages {PACKAGES}")


@pytest.mark.firmware
def test_the_firmware_drives_the_world_and_counts_its_pulses(tmp_path: Path) -> None:
    _firmware_tools()
    # 2 uSv/h at the start: a rate of about 6 cps (the firmware reports its counts each second)
    scenario = load_scenario(_room([{"x": 0.5, "y": 0.5, "strength": 0.5}]))
    with Hil(scenario, seed=3, board="firmware") as hil:
        config = load_robot_config(hil.write_config(tmp_path / "robot.toml"))
        robot = robots.hardware_robot(config)(scenario, np.array([0.5, 0.5, 0.0]),
                                              np.random.default_rng(0))
        try:
            first = robot.read_geiger()
            robot.set_wheel_speeds(0.1, 0.1)
            robot.sleep(1.0)
            robot.stop()
            robot.sleep(3.0)
            odo, last = robot.read_odometry(), robot.read_geiger()
        finally:
            robot.close()
        state, rate = hil.state, hil.model.count_rate(hil.state.x, hil.state.y, 0.0)
    # the pose is the firmware's steps (the harness counted them on the STEP pins) on the arc
    assert odo.left_steps == odo.right_steps == state.steps[0] == state.steps[1] > 0
    assert state.x - 0.5 == pytest.approx(odo.left_steps * STEP_M, abs=1e-9)
    assert (state.y, state.theta, state.collisions) == (0.5, 0.0, 0)
    # the firmware counted the pulses driven into D9, no more than the harness drove
    assert first is not None and last is not None
    assert 0 < last.counts <= state.counts
    seconds = last.t_s - first.t_s
    mean = rate * seconds  # a lower bound: the rate was higher nearer the source
    assert last.counts - first.counts > mean - 4 * math.sqrt(mean)


# --- one whole mission ---------------------------------------------------------------------------
SOURCE = {"x": 1.0, "y": 0.8, "strength": 0.3}


@pytest.fixture(params=["fake", pytest.param("firmware", marks=pytest.mark.firmware)])
def hil_of_the_spill(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[
        tuple[subprocess.Popen[str], Path]]:
    if request.param == "firmware":
        _firmware_tools()
    proc, config = _start_hil(tmp_path, _room([SOURCE]), seed=5, board=request.param)
    try:
        yield proc, config
    finally:
        if proc.poll() is None:
            _stop_hil(proc, signal.SIGINT)


@pytest.mark.slow
def test_a_scan_over_the_hil_finds_the_source(
        tmp_path: Path, hil_of_the_spill: tuple[subprocess.Popen[str], Path],
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    hil, config = hil_of_the_spill
    out = tmp_path / "scan"
    rc = main(["scan", "--robot", str(config), "--scenario", str(tmp_path / "room.json"),
               "--out", str(out), "--no-db", "--seed", "1"])
    stopped = _stop_hil(hil, signal.SIGINT)  # the true pose, the counts, the hits
    captured = capsys.readouterr()
    printed = captured.out + captured.err
    print(printed)
    assert rc == 0, printed
    # the source is 0.58 m from the start: the tube check notes a field far above the
    # background, and lets the survey that looks for it start
    assert re.search(r"gm tube +ok +.*far above it", captured.out), captured.out
    report = json.loads((out / "report.json").read_text())
    assert report["outcome"] == "done" and report["simulated"] is True
    assert report["robot"]["kind"] == "HardwareRobot" and report["robot"]["range_sensor"]
    assert report["instrument"]["model"] == "simulated"
    cov = report["coverage"]
    assert cov["cells_visited"] == cov["cells_required"] == 4
    # a real-time run's counts depend on the machine's load (when each interval closes), so a
    # weak phantom beside the source can come and go (issue 30); the source itself is found
    nearest = min(math.dist((s["x"], s["y"]), (SOURCE["x"], SOURCE["y"]))
                  for s in report["sources"])
    assert nearest < 0.15
    assert report["verdict"]["status"] == "contaminated"
    # the world the devices shared: the robot stands on the goal cell (1.0, 1.0), hit nothing
    # and its tube counted what the board reported (the scan's counts are some of them)
    pose = re.search(r"pose \((\S+), (\S+), \S+\), (\d+) counts, 0 collisions", stopped)
    assert pose is not None, stopped
    assert math.dist((float(pose[1]), float(pose[2])), (1.0, 1.0)) < 0.1
    assert int(pose[3]) >= report["measurements"]["counts"]
