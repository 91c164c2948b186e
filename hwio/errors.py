"""Exceptions of :mod:`hwio`.

Every error raised by the drivers derives from :class:`HwioError`; the specific ones also
subclass the built-in they refine, so ``except ValueError`` still catches a corrupted frame.
"""

from __future__ import annotations


class HwioError(Exception):
    """Base class of every error raised by :mod:`hwio`."""


class ProtocolError(HwioError, ValueError):
    """Bytes on a link broke the protocol: bad length, bad layout, bad field."""


class ChecksumError(ProtocolError):
    """A CRC or check character did not match the data it protects."""


class DeviceTimeoutError(HwioError, TimeoutError):
    """A device did not answer within the time allowed."""


class DeviceStatusError(HwioError, RuntimeError):
    """A device answered with an error status.

    Attributes
    ----------
    command : str
        The command that failed.
    status : str
        The raw status the device sent.
    meaning : str
        What the status means, from the vendor's documentation.
    """

    def __init__(self, command: str, status: str, meaning: str) -> None:
        super().__init__(f"{command!r} failed with status {status!r}: {meaning}")
        self.command = command
        self.status = status
        self.meaning = meaning
