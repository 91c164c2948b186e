"""What a mission keeps in its folder, written so that a kill at any moment loses nothing.

* ``measurements.csv``: one line per counting interval, appended and flushed as it is made (a
  killed process loses none: the kernel holds them) and synced to the disk at most
  at the first row written ``SYNC_PERIOD_S`` after the last sync, and on close (a power cut loses
  at most the rows of that much wall-clock time: on the real robot about one interval; a
  simulation faster than real time syncs once every many rows, which would otherwise dominate
  its run time);
* JSON files (``mission.json``, ``state.json``, ``report.json``) and the checkpoint are written to a
  temporary file and renamed over the old one, so a reader sees the old or the new, never half.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

COLUMNS = ("t0", "t1", "x0", "y0", "x1", "y1", "counts")
HEADER = ",".join(COLUMNS) + "\n"

Row = tuple[float, float, float, float, float, float, int]
#: Longest wall-clock time a written row waits for its sync to the disk, s.
SYNC_PERIOD_S = 1.0


def write_atomic(path: Path, data: bytes, sync: bool = True) -> None:
    """Replace ``path`` by ``data`` in one step (write a sibling, sync it, rename it).

    ``sync=False`` skips the sync: the file then survives the process being killed (the kernel
    holds it) but not a power cut; the checkpoint, rewritten every interval, takes that.
    """
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        if sync:
            f.flush()
            os.fsync(f.fileno())
    os.replace(tmp, path)


def write_json(path: Path, obj: Any) -> None:
    """:func:`write_atomic` of ``obj`` as indented JSON."""
    write_atomic(path, (json.dumps(obj, indent=1) + "\n").encode())


def read_json(path: Path) -> Any:
    """The JSON object in ``path``."""
    return json.loads(path.read_text(encoding="utf-8"))


def format_row(row: Row) -> str:
    """One CSV line; floats as their shortest exact text, so a re-read gives the same numbers."""
    return ",".join(repr(float(v)) for v in row[:6]) + f",{int(row[6])}\n"


class MeasurementLog:
    """``measurements.csv`` of a mission: columns ``t0,t1,x0,y0,x1,y1,counts``.

    Parameters
    ----------
    path : Path
    keep : int or None
        Open an existing log keeping its first ``keep`` rows (a resumed mission drops the rows
        after its checkpoint, which it computes again); None starts a new log.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> log = MeasurementLog(pathlib.Path(tempfile.mkdtemp()) / "m.csv")
    >>> log.append((0.0, 1.0, 0.5, 0.5, 0.55, 0.5, 3))
    >>> log.close(); read_measurements(log.path).shape
    (1, 7)
    """

    def __init__(self, path: Path, keep: int | None = None) -> None:
        self.path = path
        lines: list[str] = []
        if keep is not None and path.exists():
            lines = path.read_text(encoding="utf-8").splitlines(keepends=True)[1:]
            # a kill while writing can leave a last line without its newline: it is dropped too
            lines = [ln for ln in lines if ln.endswith("\n")][:keep]
        # the kept rows replace the file in one step: a kill now loses none of them
        write_atomic(path, (HEADER + "".join(lines)).encode())
        self.rows = len(lines)
        self._file = open(path, "a", encoding="utf-8")
        self._synced = time.monotonic()

    def append(self, row: Row) -> None:
        """Write one interval: flushed now, synced to the disk every ``SYNC_PERIOD_S``."""
        self._file.write(format_row(row))
        self._file.flush()
        self.rows += 1
        if time.monotonic() - self._synced >= SYNC_PERIOD_S:
            self._sync()

    def _sync(self) -> None:
        os.fsync(self._file.fileno())
        self._synced = time.monotonic()

    def close(self) -> None:
        """Sync and close the file."""
        self._file.flush()
        self._sync()
        self._file.close()


def read_measurements(path: Path) -> NDArray[np.float64]:
    """The rows of a ``measurements.csv`` as an (n, 7) float array."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data.reshape(-1, len(COLUMNS))
