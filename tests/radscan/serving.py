"""A web app served by uvicorn on 127.0.0.1 in a thread, for the tests that need a socket."""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def served(app: Any, **config: Any) -> Iterator[int]:
    """Serve ``app`` (uvicorn ``Config`` options in ``config``) until the block ends; yields
    the port."""
    import uvicorn

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", **config))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    hang = time.monotonic() + 60  # ends a run that would hang; the server starts in well under 1 s
    while not server.started:
        assert time.monotonic() < hang, "the server did not start within 60 s: the test hangs"
        time.sleep(0.05)
    try:
        yield sock.getsockname()[1]
    finally:
        server.should_exit = True
        thread.join(20)
