"""The Pozyx wrapper, with the real pypozyx talking to the fake tag over a pty."""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator

import pytest

pytest.importorskip("pypozyx", reason="needs pypozyx (the pozyx extra)")

from hwio.errors import HwioError  # noqa: E402
from hwio.fakes import FakePozyx  # noqa: E402
from hwio.pozyx import THESIS_ANCHORS, Anchor, Pozyx, PozyxError  # noqa: E402


@pytest.fixture(scope="module")
def rig() -> Iterator[tuple[FakePozyx, Pozyx]]:
    fake = FakePozyx(position_m=(1.2, 2.5, 0.4)).start()
    tag = Pozyx(fake.url, suppress_warnings=True, timeout_s=1.0)
    yield fake, tag
    fake.stop()


def test_thesis_anchor_layout_is_configured(rig: tuple[FakePozyx, Pozyx]) -> None:
    fake, tag = rig
    assert tag.anchors == THESIS_ANCHORS
    assert fake.anchors == {
        0x6817: (-0.5, 0.3, 0.0),
        0x683F: (4.0, 0.0, 0.0),
        0x6837: (0.0, 4.3, 0.0),
        0x6830: (4.0, 4.0, 0.0),
    }


def test_positioning_2d_and_25d_in_metres(rig: tuple[FakePozyx, Pozyx]) -> None:
    fake, tag = rig
    fix = tag.position()
    assert (fix.x, fix.y) == (1.2, 2.5)
    fix = tag.position("2.5d", height_m=0.4)
    assert (fix.x, fix.y) == (1.2, 2.5)
    assert fake.regs[0x38:0x3C] == (400).to_bytes(4, "little")  # the height reached the tag


def test_ranging_to_each_anchor(rig: tuple[FakePozyx, Pozyx]) -> None:
    fake, tag = rig
    ranges = tag.ranges()
    assert [r.anchor_id for r in ranges] == [a.anchor_id for a in THESIS_ANCHORS]
    for r, a in zip(ranges, THESIS_ANCHORS, strict=True):
        assert r.range_m == pytest.approx(math.dist(fake.position_m, (a.x, a.y, a.z)), abs=1e-3)
    reading = tag.range_to(0x6830)
    assert reading.rss_dbm < 0 and reading.timestamp_ms > 0


def test_failures_map_to_our_errors(rig: tuple[FakePozyx, Pozyx]) -> None:
    fake, tag = rig
    with pytest.raises(PozyxError, match="doRanging to 0x1234 failed: .*anchor are not found"):
        tag.range_to(0x1234)
    fake.fail_ranging = True
    try:
        with pytest.raises(PozyxError, match="Error during ranging|0x11"):
            tag.range_to(0x6817)
    finally:
        fake.fail_ranging = False
    fake.anchors.clear()  # the tag lost its anchors
    try:
        with pytest.raises(PozyxError, match="Not enough anchors available for positioning"):
            tag.position()
    finally:
        tag.configure_anchors(THESIS_ANCHORS)


def test_silent_tag_cannot_be_opened() -> None:
    with FakePozyx() as fake:
        fake.silent = True
        with pytest.raises(PozyxError, match="cannot open Pozyx tag") as err:
            Pozyx(fake.url, suppress_warnings=True, timeout_s=1.0)
        assert isinstance(err.value, HwioError)


def test_bad_arguments(rig: tuple[FakePozyx, Pozyx]) -> None:
    _, tag = rig
    with pytest.raises(ValueError, match="dimension must be one of"):
        tag.position("3d")
    with pytest.raises(ValueError, match="at least 3 anchors for positioning, got 2"):
        tag.configure_anchors(THESIS_ANCHORS[:2])
    with pytest.raises(ValueError, match="distinct ids"):
        tag.configure_anchors(THESIS_ANCHORS[:3] + THESIS_ANCHORS[:1])
    with pytest.raises(ValueError, match="anchor_id must be in 0..0xFFFF, got 0x10000"):
        Anchor(0x10000, 0.0, 0.0)


def test_missing_port_and_missing_pypozyx_are_hwio_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    from hwio.errors import LinkError, MissingDependencyError

    with pytest.raises(LinkError, match="cannot open Pozyx tag on '/dev/ttyRADSCAN_NONE': no such"):
        Pozyx("/dev/ttyRADSCAN_NONE")
    monkeypatch.setitem(sys.modules, "pypozyx", None)  # as if it were not installed
    with pytest.raises(MissingDependencyError, match=r"pip install radscan\[pozyx\]") as err:
        Pozyx("/dev/ttyRADSCAN_NONE")
    assert isinstance(err.value, HwioError) and isinstance(err.value, ImportError)
