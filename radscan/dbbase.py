"""What every backend of :class:`radscan.SurveyDB` shares: its errors, its :class:`Dialect`, the
:class:`Backend` seam and how a URL is told from a path and shown without its password.

Apart from :mod:`radscan.db` so that a backend (:mod:`radscan.dbpg`) needs nothing of the
database it serves.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from radscan.errors import RadscanError


class DatabaseError(RadscanError, RuntimeError):
    """The survey database cannot be opened or refuses a record."""


class DatabaseUnavailable(DatabaseError, ValueError):
    """The ``--db`` given cannot be opened: a bad path or URL, a server that does not answer,
    wrong credentials (bad input: exit code 2 from the command line)."""


@dataclass(frozen=True)
class Dialect:
    """What differs between the databases; every other statement is shared (``?`` parameters).

    Attributes
    ----------
    name : str
    identity : str
        The type of an id the database numbers itself.
    keep_triggers : tuple of str
        The statements that make every table refuse changes (``{table}`` in each).
    simulated : str
        SQL of whether a verdict's ``report_json`` is of a simulated survey.
    tiebreak : str
        The order of surveys started in the same second.
    """

    name: str
    identity: str
    keep_triggers: tuple[str, ...]
    simulated: str
    tiebreak: str


class Backend(Protocol):
    """One database's connection: what :class:`SurveyDB` runs its shared statements on."""

    dialect: Dialect
    where: str  # the database as messages name it (a URL without its password)

    def run(self, sql: str, args: Sequence[Any] = ()) -> list[tuple[Any, ...]]:
        """Run one statement (committed at once, outside :meth:`transaction`); its rows."""
        ...

    def transaction(self) -> AbstractContextManager[None]:
        """The statements run inside it commit together, and no other connection migrates at
        the same time."""
        ...

    def has_table(self, name: str) -> bool: ...

    def close(self) -> None: ...


def is_url(where: str | Path) -> bool:
    """Whether ``where`` names a URL (``scheme://...``) rather than a file.

    Examples
    --------
    >>> is_url("postgresql://radscan@db.example/records"), is_url("surveys.sqlite")
    (True, False)
    """
    return isinstance(where, str) and re.match(r"^[A-Za-z][A-Za-z0-9+.-]*://", where) is not None


def redact(url: str) -> str:
    """``url`` without its password, as messages and logs show it.

    Examples
    --------
    >>> redact("postgresql://radscan:s3cret@db.example:5432/records")
    'postgresql://radscan:***@db.example:5432/records'
    """
    return re.sub(r"(://[^:/@]*):[^@/]*@", r"\1:***@", url)
