"""A throwaway PostgreSQL server, to try the PostgreSQL records (and test them) with no server.

:class:`TempPostgres` runs Debian's ``initdb`` and ``pg_ctl`` (``/usr/lib/postgresql/*/bin``, the
``postgresql`` package) in a temporary folder: the server listens on 127.0.0.1 only, on a free
port, its unix socket in that folder, with password (SCRAM) authentication over TCP. The server
refuses to run as root, so when this process is root it runs as ``nobody``, who owns the folder.
Durability is off (``fsync``): it is for trials and tests, never for records.
"""

from __future__ import annotations

import glob
import logging
import os
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Any

log = logging.getLogger(__name__)

SUPERUSER = "postgres"


def server_bin() -> Path | None:
    """The folder of the newest installed ``initdb`` and ``pg_ctl`` (None: not installed)."""
    found = [Path(p).parent for p in glob.glob("/usr/lib/postgresql/*/bin/initdb")]
    found = [d for d in found if (d / "pg_ctl").is_file()]
    return max(found, key=lambda d: int(d.parent.name) if d.parent.name.isdigit() else 0,
               default=None)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class TempPostgres:
    """A PostgreSQL server in a temporary folder (see the module's summary).

    Examples
    --------
    >>> with TempPostgres() as pg:  # doctest: +SKIP
    ...     url = pg.add_database("records", owner="radscan", password="pw")
    """

    def __init__(self) -> None:
        bin_dir = server_bin()
        if bin_dir is None:
            raise FileNotFoundError("no /usr/lib/postgresql/*/bin/initdb: install Debian's "
                                    "postgresql package")
        self.bin = bin_dir
        self.root = Path(tempfile.mkdtemp(prefix="radscan-pg-"))
        self.socket_dir = self.root / "socket"
        self.data = self.root / "data"
        self.port = 0
        self._as: dict[str, Any] = {}
        if os.geteuid() == 0:  # postgres refuses root: the server and its folder are nobody's
            self._as = {"user": "nobody", "group": "nogroup", "extra_groups": []}
        self.socket_dir.mkdir()
        if self._as:
            for path in (self.root, self.socket_dir):
                shutil.chown(path, "nobody", "nogroup")

    def _run(self, *argv: str) -> None:
        env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "LC_ALL": "C",
               "HOME": str(self.root)}
        done = subprocess.run([str(self.bin / argv[0]), *argv[1:]], capture_output=True,
                              text=True, env=env, cwd=self.root, timeout=120, check=False,
                              **self._as)
        if done.returncode != 0:
            raise RuntimeError(f"{argv[0]} failed ({done.returncode}): "
                               f"{(done.stderr or done.stdout).strip()[-800:]}")

    def start(self) -> None:
        """``initdb`` and start the server (a few seconds)."""
        self._run("initdb", "-D", str(self.data), "-U", SUPERUSER, "-E", "UTF8", "--no-locale",
                  "--auth-local=trust", "--auth-host=scram-sha-256")
        for attempt in range(3):  # a free port can be taken between the probe and the start
            self.port = _free_port()
            options = (f"-c listen_addresses=127.0.0.1 -c port={self.port} "
                       f"-c unix_socket_directories={self.socket_dir} -c fsync=off "
                       "-c synchronous_commit=off -c full_page_writes=off")
            try:
                self._run("pg_ctl", "-D", str(self.data), "-l", str(self.root / "server.log"),
                          "-w", "-t", "60", "-o", options, "start")
                break
            except RuntimeError:
                if attempt == 2:
                    raise
        log.info("temporary PostgreSQL on 127.0.0.1:%d in %s", self.port, self.root)

    def stop(self) -> None:
        """Stop the server and remove its folder."""
        if (self.data / "postmaster.pid").exists():
            self._run("pg_ctl", "-D", str(self.data), "-m", "immediate", "-w", "stop")
        shutil.rmtree(self.root, ignore_errors=True)

    def __enter__(self) -> TempPostgres:
        try:
            self.start()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()

    def add_role(self, role: str, password: str) -> None:
        """A login role with ``password`` and no other privilege."""
        from psycopg import sql

        self.superuser_sql(sql.SQL("CREATE ROLE {} LOGIN PASSWORD {}").format(
            sql.Identifier(role), sql.Literal(password)))

    def add_database(self, dbname: str, owner: str, password: str) -> str:
        """A database owned by a new role ``owner``; the URL to reach it as that role."""
        from psycopg import sql

        self.add_role(owner, password)
        self.superuser_sql(sql.SQL("CREATE DATABASE {} OWNER {}").format(sql.Identifier(dbname),
                                                               sql.Identifier(owner)))
        # PostgreSQL 15 gives PUBLIC no CREATE on the schema public: the owner gets it
        self.superuser_sql(sql.SQL("ALTER SCHEMA public OWNER TO {}").format(sql.Identifier(owner)),
                  dbname)
        return self.url(owner, password, dbname)

    def url(self, role: str, password: str, dbname: str) -> str:
        """``postgresql://role:password@127.0.0.1:port/dbname``."""
        return f"postgresql://{role}:{password}@127.0.0.1:{self.port}/{dbname}"

    def superuser_sql(self, statement: Any, dbname: str = "postgres") -> None:
        """Run ``statement`` (text or a ``psycopg.sql`` object) as the superuser, over the
        unix socket."""
        import psycopg

        with psycopg.connect(host=str(self.socket_dir), port=self.port, user=SUPERUSER,
                             dbname=dbname, autocommit=True) as con:
            con.execute(statement)
