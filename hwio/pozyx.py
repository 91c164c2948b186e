"""A thin layer over pypozyx for the Pozyx UWB tag: anchors, positioning and ranging, in metres.

The thesis places four anchors in the test room (Table 5.11, :data:`THESIS_ANCHORS`). pypozyx
reports millimetres and status codes; this class returns metres and raises
:class:`PozyxError` (with the tag's error message) or :class:`~hwio.errors.DeviceTimeoutError`.
pypozyx is an optional dependency (``pip install radscan[pozyx]``), imported when a tag is opened.

Example
-------
>>> from hwio.fakes import FakePozyx
>>> with FakePozyx(position_m=(1.0, 2.0, 0.0)) as fake:
...     tag = Pozyx(fake.url, suppress_warnings=True, timeout_s=1.0)
...     fix = tag.position()
>>> (fix.x, fix.y)
(1.0, 2.0)
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from hwio.errors import (
    ConfigError,
    DeviceTimeoutError,
    HwioError,
    LinkError,
    MissingDependencyError,
)
from hwio.robot import AnchorRange, UwbFix

POZYX_SUCCESS, POZYX_TIMEOUT = 1, 8
DIMENSIONS = {"2d": 2, "2.5d": 1}
"""Positioning dimensions: pypozyx's POZYX_2D = 2 and POZYX_2_5D = 1."""
UWB_ONLY = 0


class PozyxError(HwioError, RuntimeError):
    """The Pozyx tag failed an operation or could not be reached."""


@dataclass(frozen=True)
class Anchor:
    """A UWB anchor: 16-bit network id and position in metres."""

    anchor_id: int
    x: float
    y: float
    z: float = 0.0

    def __post_init__(self) -> None:
        if not 0 <= self.anchor_id <= 0xFFFF:
            raise ConfigError(f"anchor_id must be in 0..0xFFFF, got {self.anchor_id:#x}")


THESIS_ANCHORS = (
    Anchor(0x6817, -0.5, 0.3),
    Anchor(0x683F, 4.0, 0.0),
    Anchor(0x6837, 0.0, 4.3),
    Anchor(0x6830, 4.0, 4.0),
)
"""The anchor layout of the thesis's test room (Table 5.11); heights are not given: 0 m."""


@dataclass(frozen=True)
class RangeReading:
    """One ranging result: the tag's time stamp (ms), distance (m) and signal strength (dBm)."""

    anchor_id: int
    timestamp_ms: int
    range_m: float
    rss_dbm: int


class Pozyx:
    """The Pozyx tag on a serial port.

    Parameters
    ----------
    port : str or pypozyx.PozyxSerial
        Serial device path (pypozyx needs a real device or pty) or an open ``PozyxSerial``.
    anchors : sequence of Anchor
        Anchors to configure on connection; the thesis layout by default. Empty: keep the tag's.
    suppress_warnings : bool
        Passed to pypozyx; needed on a pty, where pypozyx cannot identify the device.
    timeout_s : float
        Serial read timeout of pypozyx (its default 0.1 s); a reply later than this is lost.
    """

    def __init__(
        self,
        port: Any,
        anchors: Sequence[Anchor] = THESIS_ANCHORS,
        *,
        suppress_warnings: bool = False,
        timeout_s: float = 0.1,
    ) -> None:
        try:
            import pypozyx
            from pypozyx.core import PozyxException
        except ImportError as err:
            raise MissingDependencyError(
                f"Pozyx needs the optional package pypozyx: pip install radscan[pozyx] ({err})"
            ) from err

        self._px = pypozyx
        if isinstance(port, str):
            if not os.path.exists(port):  # else pypozyx fails with an AttributeError inside
                raise LinkError(f"cannot open Pozyx tag on {port!r}: no such serial port")
            try:
                port = pypozyx.PozyxSerial(
                    port, timeout=timeout_s, suppress_warnings=suppress_warnings
                )
            except PozyxException as err:
                raise PozyxError(f"cannot open Pozyx tag on {port!r}: {err}") from err
        self._tag = port
        self.anchors: tuple[Anchor, ...] = ()
        if anchors:
            self.configure_anchors(anchors)

    def configure_anchors(self, anchors: Sequence[Anchor]) -> None:
        """Replace the tag's anchor list; more than 4 anchors switch on automatic selection."""
        if len(anchors) < 3:
            raise ConfigError(
                f"anchors must hold at least 3 anchors for positioning, got {len(anchors)}"
            )
        ids = [a.anchor_id for a in anchors]
        if len(set(ids)) != len(ids):
            raise ConfigError(f"anchors must have distinct ids, got {[hex(i) for i in ids]}")
        px = self._px
        self._check(self._tag.clearDevices(), "clearDevices")
        for a in anchors:
            coords = px.Coordinates(round(a.x * 1000), round(a.y * 1000), round(a.z * 1000))
            self._check(
                self._tag.addDevice(px.DeviceCoordinates(a.anchor_id, 1, coords)), "addDevice"
            )
        if len(anchors) > 4:
            self._check(
                self._tag.setSelectionOfAnchors(px.PozyxConstants.ANCHOR_SELECT_AUTO, len(anchors)),
                "setSelectionOfAnchors",
            )
        self.anchors = tuple(anchors)

    def position(self, dimension: str = "2d", height_m: float = 0.0) -> UwbFix:
        """One UWB position fix in metres (``"2.5d"`` uses the known tag height ``height_m``).

        Raises
        ------
        PozyxError
            When the tag reports a failure (message from its error register).
        DeviceTimeoutError
            When positioning timed out or the tag did not answer.
        """
        if dimension not in DIMENSIONS:
            raise ConfigError(f"dimension must be one of {sorted(DIMENSIONS)}, got {dimension!r}")
        pos = self._px.Coordinates()
        status = self._tag.doPositioning(
            pos, DIMENSIONS[dimension], round(height_m * 1000), UWB_ONLY
        )
        self._check(status, "doPositioning")
        return UwbFix(time.monotonic(), pos.x / 1000.0, pos.y / 1000.0)

    def range_to(self, anchor_id: int) -> RangeReading:
        """Range to one anchor."""
        r = self._px.DeviceRange()
        self._check(self._tag.doRanging(anchor_id, r), f"doRanging to {anchor_id:#06x}")
        return RangeReading(anchor_id, int(r.timestamp), r.distance / 1000.0, int(r.RSS))

    def ranges(self) -> list[AnchorRange]:
        """Range to every configured anchor, as the :class:`~hwio.robot.Robot` interface reports."""
        out = []
        for a in self.anchors:
            reading = self.range_to(a.anchor_id)
            out.append(AnchorRange(time.monotonic(), a.anchor_id, reading.range_m))
        return out

    def _check(self, status: int, what: str) -> None:
        if status == POZYX_SUCCESS:
            return
        if status == POZYX_TIMEOUT:
            raise DeviceTimeoutError(f"Pozyx {what} timed out")
        code = self._px.SingleRegister()
        if self._tag.getErrorCode(code) != POZYX_SUCCESS:
            # pypozyx turns a serial read that got no reply into a failure status: a dead tag
            raise DeviceTimeoutError(
                f"Pozyx {what} failed and the tag did not answer its error register "
                "(silent or disconnected)"
            )
        raise PozyxError(f"Pozyx {what} failed: {self._tag.getErrorMessage(code[0])}")
