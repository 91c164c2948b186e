"""``radscan check`` and ``radscan calibrate`` against the fake board and tag, each failure
injected: the line that names it, exit code 2, and nothing commanded but a standstill."""

from __future__ import annotations

import datetime
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from hwio.fakes import FakeMotorBoard, FakePozyx
from hwio.motorboard import MsgType
from hwio.pozyx import Pozyx
from radscan import preflight
from radscan.cli import main
from radscan.preflight import judge_counts, judge_scatter
from radscan.robotcli import sensitivity
from radscan.robotconfig import load_robot_config

#: Board milliseconds per host millisecond: 30 s of counting take under a second.
FAST = 50
TODAY = datetime.date(2026, 12, 22)


class CountingBoard(FakeMotorBoard):
    """The fake board on a fast clock, its tube a regular pulse train at ``cps``."""

    def __init__(self, cps: float) -> None:
        t0 = time.monotonic()
        super().__init__(clock_ms=lambda: int((time.monotonic() - t0) * 1000 * FAST))
        self.cps = cps

    def on_idle(self) -> bytes:
        self.geiger_counts = int(self.cps * self._clock_ms() / 1000)
        return super().on_idle()


def _robot_file(tmp_path: Path, board_url: str, tag_url: str | None,
                calibrated: str = "2026-06-15") -> Path:
    uwb = "" if tag_url is None else f"""
[uwb]
port = "{tag_url}"
anchors = [
    {{ id = 0x6817, x = -0.5, y = 0.3 }}, {{ id = 0x683F, x = 4.0, y = 0.0 }},
    {{ id = 0x6837, x = 0.0, y = 4.3 }}, {{ id = 0x6830, x = 4.0, y = 4.0 }},
]"""
    path = tmp_path / "robot.toml"
    path.write_text(f"""
[board]
port = "{board_url}"
{uwb}
[detector]
model = "SBM-20"
serial = "T-1"
calibrated = {calibrated}
""")
    return path


@pytest.fixture
def tag() -> Iterator[FakePozyx]:
    with FakePozyx(position_m=(1.5, 2.0, 0.0), noise_m=0.02, seed=3) as fake:
        yield fake


@pytest.fixture
def pty_tag(monkeypatch: pytest.MonkeyPatch) -> None:
    # pypozyx cannot identify a pty as a Pozyx: open it with its warnings off
    monkeypatch.setattr(preflight, "_open_pozyx", lambda config: Pozyx(
        config.uwb_port, anchors=(), suppress_warnings=True, timeout_s=1.0))


def _lines(capsys: pytest.CaptureFixture[str]) -> dict[str, str]:
    out = capsys.readouterr().out.splitlines()
    return {line.split("  ")[0].strip(): line for line in out[1:] if "  " in line}


def _run(path: Path) -> int:
    return main(["check", "--robot", str(path), "--seconds", "30", "--out", str(path.parent)])


@pytest.mark.usefixtures("pty_tag")
def test_a_healthy_robot_passes_every_check_without_moving(
        tmp_path: Path, tag: FakePozyx, capsys: pytest.CaptureFixture[str]) -> None:
    with CountingBoard(cps=0.3) as board:
        assert _run(_robot_file(tmp_path, board.url, tag.url)) == 0
        speeds = [f.payload for f in board.commands if f.msg_type == MsgType.SET_SPEED]
    lines = _lines(capsys)
    assert set(lines) == {"board", "watchdog", "battery", "gm tube", "tag", "anchors",
                          "fix scatter", "calibration", "disk"}
    assert all(" ok " in line for line in lines.values())
    assert "firmware 1.1.0" in lines["board"] and "12.00 V" in lines["battery"]
    assert "wheels held" in lines["watchdog"] and "4 of 4 anchors answer" in lines["anchors"]
    assert speeds and set(speeds) == {bytes(4)}  # only standstills were commanded


@pytest.mark.usefixtures("pty_tag")
@pytest.mark.parametrize(("fault", "name", "says"), [
    ("dead tube", "gm tube", "dead or insensitive tube"),
    ("low battery", "battery", "10.50 V (at least 11.0 V)"),
    ("two anchors", "anchors", "2 of 4 anchors answer; missing 0x6837, 0x6830"),
    ("stale calibration", "calibration", "days old (at most 365: 10 CFR 35.61)"),
])
def test_each_failure_is_named_with_its_figure(
        tmp_path: Path, tag: FakePozyx, capsys: pytest.CaptureFixture[str], fault: str,
        name: str, says: str) -> None:
    cps = {"dead tube": 0.0, "hot tube": 5.0}.get(fault, 0.3)
    with CountingBoard(cps=cps) as board:
        if fault == "low battery":
            board.battery_mv = 10500
        if fault == "two anchors":
            tag.out_of_sight = {0x6837, 0x6830}
        calibrated = "2025-06-15" if fault == "stale calibration" else "2026-06-15"
        assert _run(_robot_file(tmp_path, board.url, tag.url, calibrated)) == 2
    lines = _lines(capsys)
    failed = {n for n, line in lines.items() if " FAIL " in line}
    assert name in failed and says in lines[name]
    if fault != "two anchors":
        assert failed == {name}


def test_a_port_that_is_not_the_board_fails_the_board_checks(
        tmp_path: Path, tag: FakePozyx, capsys: pytest.CaptureFixture[str]) -> None:
    with FakePozyx() as not_a_board:
        assert _run(_robot_file(tmp_path, not_a_board.url, None)) == 2
    lines = _lines(capsys)
    assert "not the motor board" in lines["board"]
    assert all(" FAIL " in lines[n] for n in ("watchdog", "battery", "gm tube", "tag"))
    assert "no [uwb] port" in lines["tag"]


def test_a_missing_port_is_said(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _run(_robot_file(tmp_path, str(tmp_path / "ttyACM9"), None)) == 2
    assert "could not open port" in _lines(capsys)["board"]


def test_counts_are_judged_both_ways_on_the_poisson_tails() -> None:
    mean = 0.3 * 30
    assert judge_counts(0, 30.0, 0.3).passed is False  # P(0) = 1.2e-4
    assert judge_counts(1, 30.0, 0.3).passed is True  # P(X <= 1) = 1.2e-3
    assert judge_counts(round(mean), 30.0, 0.3).passed is True
    hot = judge_counts(22, 30.0, 0.3)  # P(X >= 22) = 2.1e-4: a source nearby, noted
    assert hot.passed is True and "far above it" in hot.figure
    assert "far above" not in judge_counts(20, 30.0, 0.3).figure  # P(X >= 20) = 1.3e-3


def test_fix_scatter_is_the_rms_about_the_mean() -> None:
    still = [(1.0, 2.0)] * 10
    assert judge_scatter(still).figure.startswith("0.0 cm RMS")
    assert not judge_scatter([(0.0, 0.0), (0.4, 0.0)]).passed  # 20 cm
    assert not judge_scatter([(1.0, 2.0)]).passed


def test_sensitivity_recovers_the_tube_and_its_poisson_uncertainty() -> None:
    for counts in (1000, 4000):
        s, u = sensitivity(counts, 100.0, 3.0, 0.1, 0.0)
        assert s == pytest.approx(counts / 100 / 3.1)
        assert u == pytest.approx(s / counts**0.5)
    with pytest.raises(ValueError, match="saturates"):
        sensitivity(10**6, 1.0, 3.0, 0.1, 1e-5)


def test_calibrate_writes_the_sensitivity_and_the_date(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with CountingBoard(cps=31.0) as board:  # 10 uSv/h + 0.1 background on a 3.07 cps tube
        path = _robot_file(tmp_path, board.url, None)
        assert main(["calibrate", "--robot", str(path), "--reference-usv-h", "10",
                     "--seconds", "100", "--source", "Cs-137 check source"]) == 0
    tube = load_robot_config(path).detector
    assert tube.calibrated == datetime.date.today()
    assert tube.cps_per_usv_h == pytest.approx(31.0 / 10.1 / (1 - 31.0 * 190e-6), rel=0.02)
    assert tube.reference.startswith("Cs-137 check source, 10.0 uSv/h:")
    assert "written to" in capsys.readouterr().out



def _scan(path: Path, *extra: str) -> int:
    return main(["scan", "--robot", str(path), "--out", str(path.parent / "out"), "--no-db",
                 "--quiet", *extra])


def test_scan_refuses_a_stale_calibration_before_opening_a_port(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with CountingBoard(cps=0.3) as board:
        assert _scan(_robot_file(tmp_path, board.url, None, "2024-01-01")) == 2
        assert board.commands == []
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "days old" in err and "--allow-stale-calibration" in err


@pytest.mark.usefixtures("pty_tag")
def test_scan_moves_no_wheel_when_a_check_fails(
        tmp_path: Path, tag: FakePozyx, capsys: pytest.CaptureFixture[str]) -> None:
    with CountingBoard(cps=0.0) as board:
        assert _scan(_robot_file(tmp_path, board.url, tag.url)) == 2
        speeds = {f.payload for f in board.commands if f.msg_type == MsgType.SET_SPEED}
    assert speeds == {bytes(4)}
    captured = capsys.readouterr()
    assert "gm tube      FAIL" in captured.out
    assert "preflight failed (gm tube): the wheels were not moved" in captured.err


def test_a_real_report_is_signed_and_a_stale_calibration_is_red() -> None:
    from radscan.report import render_html

    report = {"title": "t", "room": {"name": "r", "bounds": [0, 1, 0, 1]}, "simulated": False,
              "verdict": {"status": "clean"}, "trigger": 0.15, "sources": [],
              "instrument": {"model": "SBM-20", "serial": "T-1", "calibrated": "2025-01-01",
                             "calibration_warning": "718 days old"}}
    page = render_html(report)
    assert "SIMULATED" not in page and "Signature:" in page
    assert "<tr class=warn><th>Calibration WARNING</th><td>718 days old</td></tr>" in page
