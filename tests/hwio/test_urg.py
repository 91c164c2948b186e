"""The URG driver end to end against the fake URG-04LX over a pty and a socket, faults included;
the pure corridor check forward_clearance."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hwio.errors import (
    ChecksumError,
    ConfigError,
    DeviceStatusError,
    DeviceTimeoutError,
    ProtocolError,
)
from hwio.fakes import FakeURG
from hwio.urg import URG, URG_04LX, Scan, forward_clearance


@pytest.fixture(params=["pty", "socket"])
def rig(request: pytest.FixtureRequest) -> Iterator[tuple[FakeURG, URG]]:
    fake = FakeURG(transport=request.param, scan_period_s=0.02).start()
    urg = URG(fake.url, timeout_s=2.0)  # generous: the CI machine may be busy
    yield fake, urg
    urg.close()
    fake.stop()


def test_info_records(rig: tuple[FakeURG, URG]) -> None:
    fake, urg = rig
    assert urg.params == URG_04LX
    assert urg.version().protocol == "SCIP 2.0"
    assert urg.state().laser == "OFF"
    assert fake.received[0] == "SCIP2.0"


def test_scan_sees_the_robot_circle(rig: tuple[FakeURG, URG]) -> None:
    fake, urg = rig
    urg.laser_on()
    urg.laser_on()  # status 02, already on, is not an error
    scan = urg.scan()
    assert scan.codes.size == 682 and scan.steps[0] == 44 and scan.steps[-1] == 725
    assert scan.angles_rad[-1] - scan.angles_rad[0] == pytest.approx(681 * 2 * math.pi / 1024)
    # the robot's circle is straight ahead (45 degrees into the room) at 1.5 * sqrt(2) m
    ahead = scan.ranges_m[scan.steps == 384][0]
    assert ahead == pytest.approx(1.5 * math.sqrt(2) - 0.125, abs=0.05)
    # rays that leave the room through the sensor's corner report "nothing" (code 0) as NaN
    assert np.isnan(scan.ranges_m[0]) and scan.codes[0] == 0
    pts = scan.points()
    assert pts.shape[1] == 2 and len(pts) == np.count_nonzero(~np.isnan(scan.ranges_m))


def test_gs_and_clusters(rig: tuple[FakeURG, URG]) -> None:
    _, urg = rig
    urg.laser_on()
    scan = urg.scan(start=100, end=199, cluster=4, encoding="S")
    assert scan.codes.size == 25 and scan.steps.tolist() == list(range(100, 200, 4))
    assert scan.codes.max() <= 4095


def test_continuous_scans_stop_cleanly(rig: tuple[FakeURG, URG]) -> None:
    fake, urg = rig
    stamps = []
    with urg.scans() as stream:
        for scan in stream:
            stamps.append(scan.timestamp_ms)
            if len(stamps) == 3:
                break
    assert stamps == sorted(stamps) and len(set(stamps)) == 3
    assert fake._stream is None and not fake.laser_on  # QT was sent and answered
    assert stream.closed
    stream.close()  # a second close sends nothing
    assert fake.received.count("QT") == 1
    assert [s.codes.size for s in urg.scans(start=44, end=143, count=2)] == [100, 100]
    urg.laser_on()
    assert urg.scan().codes.size == 682  # the link is in step after the streams


def test_bit_rate_change(rig: tuple[FakeURG, URG]) -> None:
    fake, urg = rig
    urg.set_bit_rate(115200)
    assert fake.received[-1] == "SS115200"
    with pytest.raises(ValueError, match="bps must be one of"):
        urg.set_bit_rate(9600)


def test_laser_off_gives_status_10(rig: tuple[FakeURG, URG]) -> None:
    _, urg = rig
    urg.reset()
    with pytest.raises(DeviceStatusError, match="status '10': laser is off"):
        urg.scan()


def test_fault_bad_check_char(rig: tuple[FakeURG, URG]) -> None:
    fake, urg = rig
    urg.laser_on()
    fake.faults.bad_check = True
    with pytest.raises(ChecksumError, match="check character wrong on data line"):
        urg.scan()


def test_fault_truncated_reply(rig: tuple[FakeURG, URG]) -> None:
    fake, urg = rig
    urg.laser_on()
    fake.faults.truncate = True
    with pytest.raises(ProtocolError):
        urg.scan()


def test_fault_error_status(rig: tuple[FakeURG, URG]) -> None:
    fake, urg = rig
    fake.faults.status["GD"] = "55"
    with pytest.raises(DeviceStatusError, match="hardware fault \\(code 55\\)") as err:
        urg.scan()
    assert err.value.command == "GD0044072501"


def test_fault_error_status_in_continuous_scan(rig: tuple[FakeURG, URG]) -> None:
    fake, urg = rig
    fake.faults.status["MD"] = "06"
    with pytest.raises(DeviceStatusError, match="scan interval is not numeric"):
        urg.scans()


def test_fault_silent_sensor(rig: tuple[FakeURG, URG]) -> None:
    fake, _ = rig
    fake.faults.silent = True
    with pytest.raises(DeviceTimeoutError, match="no whole reply within 0.3 s"):
        URG(fake.url, timeout_s=0.3)


def test_bad_arguments(rig: tuple[FakeURG, URG]) -> None:
    _, urg = rig
    with pytest.raises(ValueError, match="44 <= start <= end <= 725, got 10..725"):
        urg.scan(start=10)
    with pytest.raises(ValueError, match="cluster must be in 1..99, got 0"):
        urg.scan(cluster=0)
    with pytest.raises(ValueError, match="encoding must be one of"):
        urg.scan(encoding="X")
    with pytest.raises(ValueError, match="interval must be in 0..9, got 10"):
        urg.scans(interval=10)
    with pytest.raises(ValueError, match="count must be in 0..99"):
        urg.scans(count=100)
    with pytest.raises(ValueError, match="timeout_s must be > 0"):
        URG("loop://", timeout_s=0)


class _ChattyPort:
    """A port that streams replies to another command forever, one per read, each taking 0.5 s
    of a fake clock; it gives up (an error the driver does not catch) after 1000 of them."""

    def __init__(self, clock: list[float]) -> None:
        self.clock = clock
        self.reads = 0

    in_waiting = 0

    def write(self, data: bytes) -> int:
        return len(data)

    def read(self, size: int = 1) -> bytes:
        self.reads += 1
        if self.reads > 1000:
            raise RuntimeError("the driver still waits after 1000 foreign replies")
        self.clock[0] += 0.5
        return b"MD0044072501000\n99b\n\n"

    def close(self) -> None:
        pass


def test_a_stream_of_foreign_replies_times_out(rig: tuple[FakeURG, URG],
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    # each foreign reply used to restart the per-reply deadline, so the call never returned
    _, urg = rig
    clock = [0.0]
    monkeypatch.setattr("hwio.urg.time.monotonic", lambda: clock[0])
    real_port, urg._port = urg._port, _ChattyPort(clock)
    try:
        with pytest.raises(DeviceTimeoutError, match="within 2.0 s"):
            urg.state()
        assert clock[0] <= 2.0 + 0.5  # one timeout in all, not one per reply
    finally:
        urg._port = real_port


# --- forward_clearance: the corridor ahead -------------------------------------------------------

def _scan(returns: list[tuple[float, float]]) -> Scan:
    """A scan of ``(angle_rad, range_m)`` returns, NaN ranges for error codes."""
    angles = np.array([a for a, _ in returns], dtype=float)
    ranges = np.array([r for _, r in returns], dtype=float)
    mm = np.round(np.nan_to_num(ranges, posinf=0.0) * 1000)
    codes = np.where(np.isnan(ranges), 0, mm).astype(np.int64)
    return Scan(0, np.arange(len(returns)), angles, ranges, codes)


def _polar(x: float, y: float) -> tuple[float, float]:
    return math.atan2(y, x), math.hypot(x, y)


RETURN = st.tuples(
    st.floats(-2.1, 2.1),  # the URG-04LX sees -120..120 degrees
    st.one_of(st.floats(0.02, 6.0), st.just(math.nan)),
)
HALF_WIDTH = st.floats(0.0, 0.5)
REACH = st.floats(0.05, 6.0)


def test_forward_clearance_examples() -> None:
    ahead = _scan([(0.0, 2.0), (math.radians(90), 0.3), (math.pi, 0.3), (0.2, math.nan)])
    assert forward_clearance(ahead, 0.16, 5.6) == pytest.approx(2.0)
    # beside the heading but inside the corridor: x, not the beam's range
    side = _scan([_polar(1.0, 0.15), (0.0, 3.0)])
    assert forward_clearance(side, 0.16, 5.6) == pytest.approx(1.0)
    assert forward_clearance(side, 0.14, 5.6) == pytest.approx(3.0)  # now outside it
    assert forward_clearance(side, 0.14, 2.0) == math.inf  # the wall is beyond reach
    assert forward_clearance(_scan([]), 0.16, 5.6) == math.inf
    assert forward_clearance(_scan([(0.0, math.inf)]), 0.16, 5.6) == math.inf
    with pytest.raises(ConfigError, match="half_width_m must be >= 0"):
        forward_clearance(ahead, -0.1, 5.6)
    with pytest.raises(ConfigError, match="reach_m must be > 0, got nan"):
        forward_clearance(ahead, 0.16, math.nan)


@given(st.lists(RETURN, max_size=40), HALF_WIDTH, REACH)
def test_forward_clearance_is_the_nearest_return_in_the_corridor(
    returns: list[tuple[float, float]], half_width: float, reach: float
) -> None:
    scan = _scan(returns)
    got = forward_clearance(scan, half_width, reach)
    inside = [x for x, y in scan.points().tolist() if x > 0 and abs(y) <= half_width and x <= reach]
    assert got == (min(inside) if inside else math.inf)
    assert got == math.inf or 0 < got <= reach


@given(
    st.lists(RETURN, max_size=30),
    st.lists(
        st.one_of(
            st.tuples(st.floats(-6.0, -1e-6), st.floats(-6.0, 6.0)),  # behind
            st.tuples(st.floats(0.0, 6.0), st.floats(1e-6, 6.0)),  # left of the corridor
            st.tuples(st.floats(0.0, 6.0), st.floats(-6.0, -1e-6)),  # right of it
        ),
        min_size=1,
        max_size=10,
    ),
    HALF_WIDTH,
    REACH,
)
def test_returns_outside_the_corridor_never_count(
    returns: list[tuple[float, float]],
    outside: list[tuple[float, float]],
    half_width: float,
    reach: float,
) -> None:
    extra = []
    for x, y in outside:
        if x >= 0:  # push the point past the corridor's side, clear of rounding
            y = math.copysign(abs(y) + half_width * (1 + 1e-9) + 1e-9, y)
        extra.append(_polar(x, y))
    scan = _scan(returns)
    assert forward_clearance(_scan(returns + extra), half_width, reach) == forward_clearance(
        scan, half_width, reach
    )
    # nor returns beyond reach, even straight ahead
    assert forward_clearance(_scan([*returns, (0.0, reach * 1.001 + 1e-6)]), half_width, reach) == (
        forward_clearance(scan, half_width, reach)
    )


@given(st.lists(RETURN, max_size=30), RETURN, HALF_WIDTH, HALF_WIDTH, REACH)
def test_more_returns_or_a_wider_corridor_never_increase_the_clearance(
    returns: list[tuple[float, float]],
    new: tuple[float, float],
    half_width: float,
    wider_by: float,
    reach: float,
) -> None:
    scan = _scan(returns)
    clearance = forward_clearance(scan, half_width, reach)
    assert forward_clearance(_scan([*returns, new]), half_width, reach) <= clearance
    assert forward_clearance(_scan([new, *returns]), half_width, reach) <= clearance
    assert forward_clearance(scan, half_width + wider_by, reach) <= clearance
    assert forward_clearance(scan, half_width, reach * 2) <= clearance
