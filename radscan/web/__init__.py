"""The operator web app (the thesis's ControlApp in a browser): ``radscan serve``.

:func:`create_app` builds the FastAPI application around a :class:`MissionSession`, which runs one
mission at a time in its own thread; :func:`serve` runs it on uvicorn. The page
(``static/index.html``, one file, nothing loaded from the network) uses the same token-protected
API as any script: see :mod:`radscan.web.app` for the routes and :mod:`radscan.web.auth` for the
token.
"""

from radscan.web.app import create_app
from radscan.web.errors import MissionConflictError, WebConfigError, WebError
from radscan.web.session import MissionSession

__all__ = ["MissionConflictError", "MissionSession", "WebConfigError", "WebError", "create_app"]
