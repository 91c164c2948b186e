"""Small, fast scenarios for the radscan tests (a 2 x 2 m room of 9 cells, driven at 0.2 m/s).

The tiny room drives the thesis spline at constant speed (``"timing": "constant"``): timing the
pass to the detection limit (radmap.plan_survey, the default) costs seconds of planning per
scan, so only the tests about it use it.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pytest

TINY: dict[str, Any] = {
    "name": "tiny room",
    "room": {"width_m": 2.0, "height_m": 2.0, "cell_m": 0.5},
    "trigger": 0.15,
    "speed_mps": 0.2,
    "timing": "constant",
}


@pytest.fixture
def tiny() -> dict[str, Any]:
    """A fresh copy of the tiny scenario (no source)."""
    return copy.deepcopy(TINY)



@dataclass(frozen=True)
class Records:
    """The records database of :func:`postgres`: its server and the URLs of its two roles."""

    server: Any  # radscan.pgserver.TempPostgres
    owner_url: str  # the tables' owner, who migrates the schema
    app_url: str  # the application's role: SELECT and INSERT only


@pytest.fixture(scope="session")
def postgres() -> Iterator[Records]:
    """A throwaway PostgreSQL server (:class:`radscan.pgserver.TempPostgres`) for the session,
    with a database ``records`` owned by ``radscan_owner`` and an application role
    ``radscan_app`` granted SELECT and INSERT only; skipped, saying why, where Debian's
    postgresql or psycopg is not installed."""
    pytest.importorskip("psycopg", reason="needs psycopg (the postgres extra)")
    from radscan.db import SurveyDB
    from radscan.dbpg import grant_writer
    from radscan.pgserver import TempPostgres, server_bin

    if server_bin() is None:
        pytest.skip("Debian's postgresql is not installed (make postgres-deps)")
    with TempPostgres() as pg:
        owner = pg.add_database("records", owner="radscan_owner", password="owner-pw")
        pg.add_role("radscan_app", "app-pw")
        SurveyDB(owner).close()  # the owner creates the schema
        grant_writer(owner, "radscan_app")
        yield Records(pg, owner, pg.url("radscan_app", "app-pw", "records"))


@pytest.fixture(autouse=True)
def _no_pdf_by_default(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every scan would start a browser for its report.pdf (a second or more each, minutes over
    the suite): here the PDF is off (``RADSCAN_PDF=off``; report.json says so), and the PDF's
    own tests (test_pdf.py, test_export.py) turn it back on."""
    monkeypatch.setenv("RADSCAN_PDF", "off")
