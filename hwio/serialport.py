"""The small part of pyserial's port API the drivers use, and opening a port from a URL."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from hwio.errors import ConfigTypeError, LinkError


@runtime_checkable
class SerialLike(Protocol):
    """What a driver needs of a port: pyserial's ``Serial`` and its URL handlers all fit."""

    @property
    def in_waiting(self) -> int: ...

    def read(self, size: int = 1) -> bytes: ...

    def write(self, data: bytes) -> int | None: ...

    def close(self) -> None: ...


def open_port(port: str | SerialLike, *, baudrate: int, timeout: float) -> SerialLike:
    """Open ``port`` when it is a pyserial URL or device path; pass an open port through.

    Raises
    ------
    LinkError
        When the port cannot be opened (missing device, no permission, bad URL), with pyserial's
        reason.
    ConfigTypeError
        When ``port`` is neither a string nor serial-like.

    Examples
    --------
    >>> p = open_port("loop://", baudrate=115200, timeout=0.01)
    >>> p.write(b"hi"); p.read(2)
    2
    b'hi'
    """
    if isinstance(port, str):
        import serial  # pyserial; imported here so importing hwio stays light

        try:
            return serial.serial_for_url(port, baudrate=baudrate, timeout=timeout)
        except (serial.SerialException, OSError, ValueError) as err:
            raise LinkError(f"cannot open serial port {port!r}: {err}") from err
    if not isinstance(port, SerialLike):
        raise ConfigTypeError(
            f"port must be a pyserial URL or a serial-like object, got {type(port)!r}"
        )
    return port
