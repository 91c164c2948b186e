"""Fake devices speaking the real protocols over a pty or ``socket://``: tests without hardware."""

from hwio.fakes.base import FakeDevice
from hwio.fakes.motorboard import FakeMotorBoard

__all__ = ["FakeDevice", "FakeMotorBoard"]
