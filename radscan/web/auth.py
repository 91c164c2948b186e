"""Bearer-token access: one dependency for the ``/api`` router, one check for the socket.

Only the operator may move the robot, so every ``/api`` route and the live-state WebSocket need
``Authorization: Bearer <token>``. Browsers cannot set headers on a WebSocket, so the socket also
takes the token as a subprotocol: ``new WebSocket(url, ["radscan", "bearer." + token])``; the
server then answers with the subprotocol ``radscan`` (never echoing the token). Every refusal is
logged with the client's address.
"""

from __future__ import annotations

import logging
import os
import re
import secrets
from pathlib import Path

from fastapi import HTTPException, Request, Security, WebSocket, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from hwio.udp import is_loopback
from radscan.web.errors import WebConfigError

logger = logging.getLogger(__name__)

TOKEN_ENV = "RADSCAN_TOKEN"
"""Environment variable that holds the operator's token."""

SUBPROTOCOL = "radscan"
"""The WebSocket subprotocol the server selects; the token comes as ``bearer.<token>`` beside it."""

_TOKEN_PREFIX = "bearer."
# Characters allowed in a Sec-WebSocket-Protocol value (RFC 6455 -> RFC 7230 token), minus the
# few a shell or URL would mangle; 16 characters at least so a token cannot be guessed.
_TOKEN_RULE = re.compile(r"[A-Za-z0-9._~-]{16,256}")
_bearer = HTTPBearer(auto_error=False, description="the operator token (RADSCAN_TOKEN)")


def check_token(token: str) -> str:
    """Return ``token`` if it is usable as the operator token, else raise :class:`WebConfigError`.

    Examples
    --------
    >>> check_token("0123456789abcdef")
    '0123456789abcdef'
    """
    if not isinstance(token, str) or _TOKEN_RULE.fullmatch(token) is None:
        raise WebConfigError(
            f"token: must be 16 to 256 characters from A-Z a-z 0-9 . _ ~ -, "
            f"got {len(token) if isinstance(token, str) else type(token).__name__!r} characters"
        )
    return token


def resolve_token(host: str, environ: dict[str, str] | None = None) -> tuple[str, bool]:
    """The operator token from ``RADSCAN_TOKEN``, or a fresh one; and whether it was generated.

    A generated token is only allowed on a loopback ``host``: on any other address the operator
    must choose the token (so that it is not only known to whoever reads the server's console).

    Examples
    --------
    >>> resolve_token("127.0.0.1", {"RADSCAN_TOKEN": "s3cret-token-0123"})
    ('s3cret-token-0123', False)
    >>> resolve_token("0.0.0.0", {})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    radscan.web.errors.WebConfigError: host: '0.0.0.0' is not a loopback address, so ...
    """
    env = os.environ if environ is None else environ
    given = env.get(TOKEN_ENV)
    if given:
        return check_token(given), False
    if not is_loopback(host):
        raise WebConfigError(
            f"host: {host!r} is not a loopback address, so {TOKEN_ENV} must be set"
        )
    return secrets.token_urlsafe(24), True


class BearerAuth:
    """The token check: a FastAPI dependency for HTTP routes and :meth:`websocket_ok` for sockets.

    Parameters
    ----------
    token : str
        The operator token (see :func:`check_token`).
    """

    def __init__(self, token: str) -> None:
        self._token = check_token(token)

    def matches(self, presented: str | None) -> bool:
        """Constant-time comparison of a presented token with the operator's."""
        return presented is not None and secrets.compare_digest(
            presented.encode(), self._token.encode()
        )

    async def __call__(
        self,
        request: Request,
        credentials: HTTPAuthorizationCredentials | None = Security(_bearer),  # noqa: B008
    ) -> None:
        if credentials is not None and self.matches(credentials.credentials):
            return
        reason = "no bearer token" if credentials is None else "wrong token"
        _log_refusal(request.method, request.url.path, request.client, reason)
        raise HTTPException(
            status_code=status.HTTP_401_UNAUTHORIZED,
            detail=f"Authorization: Bearer <token> required ({reason})",
            headers={"WWW-Authenticate": "Bearer"},
        )

    def websocket_ok(self, websocket: WebSocket) -> bool:
        """Whether the socket presents the token, as a ``bearer.<token>`` subprotocol or a header.

        Refusals are logged.
        """
        header = websocket.headers.get("authorization", "")
        scheme, _, value = header.partition(" ")
        if scheme.lower() == "bearer" and self.matches(value.strip()):
            return True
        for offered in websocket.scope.get("subprotocols", []):
            if offered.startswith(_TOKEN_PREFIX) and self.matches(offered[len(_TOKEN_PREFIX):]):
                return True
        _log_refusal("WEBSOCKET", websocket.url.path, websocket.client, "no valid token")
        return False


def _log_refusal(method: str, path: str, client: object, reason: str) -> None:
    where = f"{client.host}:{client.port}" if client is not None else "unknown"  # type: ignore[attr-defined]
    logger.warning("refused %s %s from %s: %s", method, path, where, reason)


def tls_files(host: str, cert: Path | None, key: Path | None,
              insecure_http: bool) -> tuple[Path, Path] | None:
    """The certificate and key ``serve`` listens with (None: plain HTTP).

    Off the loopback address the token would cross the hospital's network, so plain HTTP needs
    ``insecure_http``; the files must exist and come together.

    Examples
    --------
    >>> tls_files("127.0.0.1", None, None, insecure_http=False) is None
    True
    >>> tls_files("0.0.0.0", None, None, insecure_http=False)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    radscan.web.errors.WebConfigError: host: '0.0.0.0' is not a loopback address: ...
    """
    if (cert is None) != (key is None):
        raise WebConfigError("tls: --tls-cert and --tls-key go together: give both or neither")
    if cert is not None and key is not None:
        for path in (cert, key):
            if not path.is_file():
                raise WebConfigError(f"tls: {path} is not a file")
        return cert, key
    if is_loopback(host) or insecure_http:
        return None
    raise WebConfigError(
        f"host: {host!r} is not a loopback address: the token must not cross the network in "
        f"clear text; give --tls-cert and --tls-key (or [web] in the robot configuration), "
        f"or --insecure-http")
