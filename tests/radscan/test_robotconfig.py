"""The robot configuration file: the shipped example loads, every bad field is named with the
file, calibrations are written back keeping the file's comments."""

from __future__ import annotations

import datetime
import shutil
from pathlib import Path

import pytest

from radscan.cli import main
from radscan.errors import RobotConfigError
from radscan.robotconfig import EXAMPLE, load_robot_config, write_calibration


def _config(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


MINIMAL = """
[board]
port = "/dev/ttyACM0"
[detector]
model = "SBM-20"
serial = "A1"
calibrated = 2026-06-15
"""


def test_the_shipped_example_is_the_thesis_robot() -> None:
    config = load_robot_config(EXAMPLE)
    assert (config.track_width_m, config.wheel_diameter_m, config.steps_per_rev) == (
        0.255, 0.10, 200)
    assert [(a.id, a.x, a.y) for a in config.anchors] == [
        (0x6817, -0.5, 0.3), (0x683F, 4.0, 0.0), (0x6837, 0.0, 4.3), (0x6830, 4.0, 4.0)]
    assert (config.range_kind, config.range_port) == ("urg", "/dev/ttyACM2")
    assert config.detector.detector().cps_per_usv_h == 2.92


def test_a_minimal_file_takes_the_defaults_of_the_thesis_robot_and_the_preset(
        tmp_path: Path) -> None:
    config = load_robot_config(_config(tmp_path, MINIMAL))
    assert config.uwb_port is None and config.anchors == () and config.range_kind == "none"
    assert config.detector.cps_per_usv_h == 2.92 and config.detector.dead_time_s == 190e-6
    assert config.detector.record()["calibrated"] == "2026-06-15"


@pytest.mark.parametrize(("change", "message"), [
    (("[board]", "[board]\nbaud = 9600"), r"\[board\] has unknown field\(s\) baud"),
    (("[board]\nport = \"/dev/ttyACM0\"", "[board]"), r"board.port is missing"),
    (("calibrated = 2026-06-15", "calibrated = \"last June\""), r"detector.calibrated must be a "
     r"date"),
    (("model = \"SBM-20\"", "model = \"homemade\""), r"detector.cps_per_usv_h is missing"),
    (("[detector]", "[uwb]\nport = \"/dev/x\"\nanchors = [{ id = 0x6817, x = 1.0 }]\n[detector]"),
     r"uwb.anchors\[0\].y is missing"),
    (("[detector]", "[uwb]\nport = \"/dev/x\"\nanchors = [{ id = -3, x = 1, y = 2 }]\n"
                    "[detector]"), r"uwb.anchors\[0\].id must be a 16-bit network id"),
    (("[detector]", "[range]\nkind = \"urg\"\n[detector]"), r"range.port is missing"),
    (("[detector]", "[range]\nkind = \"sonar\"\n[detector]"), r"range.kind must be one of"),
    (("[detector]", "[web]\ntls_cert = \"c.pem\"\n[detector]"), r"web.tls_cert and web.tls_key "
     r"go together"),
    (("[board]", "[robots]\n[board]"), r"the file has unknown field\(s\) robots"),
    (("[board]", "[board"), r"not valid TOML"),
])
def test_a_bad_field_is_named_with_the_file(tmp_path: Path, change: tuple[str, str],
                                            message: str) -> None:
    path = _config(tmp_path, MINIMAL.replace(*change, 1))
    with pytest.raises(RobotConfigError, match=message) as error:
        load_robot_config(path)
    assert str(error.value).startswith(f"{path}: ")


def test_a_missing_file_is_one_line_and_exit_2(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", "--robot", str(tmp_path / "nope.toml")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "nope.toml: cannot read the robot configuration" in err


def test_calibration_age_follows_10_cfr_35_61(tmp_path: Path) -> None:
    config = load_robot_config(_config(tmp_path, MINIMAL))
    assert config.calibration_problem(datetime.date(2027, 6, 15)) is None  # 365 days
    assert "366 days old" in str(config.calibration_problem(datetime.date(2027, 6, 16)))
    never = load_robot_config(_config(tmp_path, MINIMAL.replace("calibrated = 2026-06-15", "")))
    assert "never calibrated" in str(never.calibration_problem(datetime.date(2026, 7, 1)))


def test_writing_a_calibration_keeps_the_other_lines_and_comments(tmp_path: Path) -> None:
    path = tmp_path / "robot.toml"
    shutil.copy(EXAMPLE, path)
    before = path.read_text().splitlines()
    new = write_calibration(load_robot_config(path), 3.05, datetime.date(2026, 12, 22),
                            'check "source" B')
    after = path.read_text().splitlines()
    assert (new.detector.cps_per_usv_h, new.detector.calibrated) == (
        3.05, datetime.date(2026, 12, 22))
    assert new.detector.reference == 'check "source" B'
    changed = [(a, b) for a, b in zip(before, after, strict=True) if a != b]
    assert len(changed) == 3
    assert all("#" not in a or "#" in b for a, b in changed)  # comments kept
    assert new.anchors == load_robot_config(EXAMPLE).anchors
