"""Exceptions of :mod:`hwio`.

Every error raised by the drivers derives from :class:`HwioError`; the specific ones also
subclass the built-in they refine, so ``except ValueError`` still catches a corrupted frame.
"""

from __future__ import annotations


class HwioError(Exception):
    """Base class of every error raised by :mod:`hwio`."""


class ConfigError(HwioError, ValueError):
    """An argument given to :mod:`hwio` breaks its rule (range, finiteness, kind of value)."""


class ConfigTypeError(ConfigError, TypeError):
    """An argument given to :mod:`hwio` is of the wrong type."""


class LinkError(HwioError, OSError):
    """A port or socket could not be opened (missing device, address in use, no permission)."""


class MissingDependencyError(HwioError, ImportError):
    """An optional package a driver needs is not installed (the message says how to install it)."""


class ProtocolError(HwioError, ValueError):
    """Bytes on a link broke the protocol: bad length, bad layout, bad field."""


class ChecksumError(ProtocolError):
    """A CRC or check character did not match the data it protects."""


class AuthenticationError(ProtocolError):
    """A UDP packet's authentication tag is missing or does not match (unkeyed or forged).

    Attributes
    ----------
    reason : str
        ``"unkeyed"`` (the packet's authentication mode differs from the receiver's) or
        ``"forged"`` (the tag does not match the packet under the receiver's key).
    """

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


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
