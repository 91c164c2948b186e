"""Fake devices speaking the real protocols over a pty or ``socket://``: tests without hardware."""

from hwio.fakes.base import FakeDevice
from hwio.fakes.motorboard import FakeMotorBoard
from hwio.fakes.pozyx import FakePozyx
from hwio.fakes.urg import FakeURG, URGFaults

__all__ = ["FakeDevice", "FakeMotorBoard", "FakePozyx", "FakeURG", "URGFaults"]
