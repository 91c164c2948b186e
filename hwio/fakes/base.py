"""A fake device in a thread, reachable over a pty or a ``socket://`` URL on 127.0.0.1.

A subclass implements :meth:`FakeDevice.on_bytes` (bytes from the host in, reply bytes out) and may
implement :meth:`FakeDevice.on_idle` (unsolicited bytes, called about every ``period_s``). The host
driver opens :attr:`FakeDevice.url` like any serial port.
"""

from __future__ import annotations

import os
import select
import socket
import threading
import time
import tty

from hwio.errors import ConfigError

TRANSPORTS = ("pty", "socket")


class FakeDevice:
    """Base of the fake devices; use as a context manager to start and stop it.

    Parameters
    ----------
    transport : {"pty", "socket"}
        A pseudo-terminal (the URL is the slave's path) or a TCP socket on 127.0.0.1 (the URL is
        ``socket://127.0.0.1:PORT``).
    period_s : float
        How often :meth:`on_idle` runs.
    """

    def __init__(self, transport: str = "pty", period_s: float = 0.005) -> None:
        if transport not in TRANSPORTS:
            raise ConfigError(f"transport must be one of {TRANSPORTS}, got {transport!r}")
        self.transport = transport
        self.period_s = period_s
        self.url = ""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._fds: list[int] = []
        self._listener: socket.socket | None = None
        self.lock = threading.Lock()
        """Held while the device handles bytes; take it to change the device's state from a test."""

    def on_bytes(self, data: bytes) -> bytes:
        """Bytes from the host arrived; return the bytes to send back."""
        raise NotImplementedError

    def on_idle(self) -> bytes:
        """Called every ``period_s``; return unsolicited bytes (none by default)."""
        return b""

    def start(self) -> FakeDevice:
        """Open the transport and start serving in a daemon thread."""
        if self.transport == "pty":
            master, slave = os.openpty()
            tty.setraw(slave)
            os.set_blocking(master, False)  # a host that stops reading loses bytes, as on USB
            self._fds = [master, slave]  # the slave stays open so the master never sees EIO
            self.url = os.ttyname(slave)
            target = self._serve_pty
        else:
            self._listener = socket.create_server(("127.0.0.1", 0))
            self.url = f"socket://127.0.0.1:{self._listener.getsockname()[1]}"
            target = self._serve_socket
        self._thread = threading.Thread(target=target, name=type(self).__name__, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the transport."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for fd in self._fds:
            os.close(fd)
        self._fds = []
        if self._listener is not None:
            self._listener.close()

    def __enter__(self) -> FakeDevice:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _step(self, data: bytes | None) -> bytes:
        with self.lock:
            reply = self.on_bytes(data) if data else b""
            return reply + self.on_idle()

    def _serve_pty(self) -> None:
        master = self._fds[0]
        while not self._stop.is_set():
            ready, _, _ = select.select([master], [], [], self.period_s)
            out = self._step(os.read(master, 4096) if ready else None)
            if out:
                try:
                    os.write(master, out)
                except BlockingIOError:
                    pass

    def _serve_socket(self) -> None:
        listener = self._listener
        if listener is None:
            return
        listener.settimeout(self.period_s)
        while not self._stop.is_set():
            try:
                conn, _ = listener.accept()
            except (TimeoutError, OSError):
                continue
            with conn:
                self._serve_connection(conn)

    def _serve_connection(self, conn: socket.socket) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([conn], [], [], self.period_s)
            data = conn.recv(4096) if ready else None
            if data == b"":
                return  # host closed the connection
            out = self._step(data)
            if out:
                try:
                    conn.sendall(out)
                except OSError:
                    return


def monotonic_ms() -> int:
    """Milliseconds of the monotonic clock, as a board's ``millis()``."""
    return int(time.monotonic() * 1000)
