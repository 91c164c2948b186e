"""A mission's folder: what it keeps on disk so that it can be resumed and reported.

``scenario.json`` and ``mission.json`` (written once), ``state.json`` (each transition),
``legs/NNN.pkl`` (each planned leg), ``checkpoint.pkl`` (each counting interval: the progress,
the robot unless it is one on ports, and the pose estimator, pickled), ``measurements.csv``
(:class:`MeasurementLog`), ``run.log`` (the libraries' log lines while the mission runs) and the
reports.
"""

from __future__ import annotations

import logging
import pickle
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import radmap
from radscan.errors import ResumeError
from radscan.files import MeasurementLog, read_json, read_measurements, write_atomic, write_json
from radscan.motion import Leg

log = logging.getLogger(__name__)

#: Libraries whose log lines go into the run's log.
LOGGERS = ("radscan", "covplan", "trajopt", "localize", "hwio", "radmap")


def utc_now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class MissionFolder:
    """The files of one mission in ``path`` (see the module's summary)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._legs: dict[int, Leg] = {}
        self.checkpoints = True  # False once the robot proved it does not pickle

    def create(self, scenario: dict[str, Any], info: dict[str, Any]) -> None:
        """Write the scenario and the mission's fixed facts (id, seed, limits)."""
        self.path.mkdir(parents=True, exist_ok=True)
        write_json(self.path / "scenario.json", scenario)
        write_json(self.path / "mission.json", {**info, "created_at": utc_now()})

    def info(self) -> dict[str, Any]:
        """``mission.json``."""
        return read_json(self.path / "mission.json")  # type: ignore[no-any-return]

    def check_resumable(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """The scenario and ``mission.json`` of a mission that can go on.

        Raises
        ------
        ResumeError
            No mission here, or one that ended (aborted or failed ones are kept as they are),
            or one that could not keep checkpoints.
        """
        where = f"--resume {str(self.path)!r}"
        if not (self.path / "mission.json").is_file():
            raise ResumeError(f"{where}: no mission.json, no mission to resume")
        state = self.state()
        phase = state.get("phase", "plan")
        if phase in ("aborted", "failed"):
            raise ResumeError(f"{where}: the mission ended {phase}")
        if phase != "plan" and not self.has_checkpoint():
            raise ResumeError(f"{where}: no checkpoint (its robot does not pickle), so it "
                              "cannot go on")
        return read_json(self.path / "scenario.json"), self.info()

    def state(self) -> dict[str, Any]:
        """``state.json`` ({} before the first transition)."""
        path = self.path / "state.json"
        return read_json(path) if path.is_file() else {}

    def write_state(self, state: dict[str, Any]) -> None:
        write_json(self.path / "state.json", {**state, "updated_at": utc_now()})

    def has_checkpoint(self) -> bool:
        return (self.path / "checkpoint.pkl").is_file()

    def save_checkpoint(self, saved: dict[str, Any]) -> None:
        """Pickle ``saved``; a robot whose ports do not pickle turns checkpoints off (the
        mission runs on but cannot be resumed), said once in the log."""
        if not self.checkpoints:
            return
        try:
            data = pickle.dumps(saved)
        except (pickle.PicklingError, AttributeError, TypeError) as exc:
            log.warning("no checkpoints: the robot does not pickle (%s); this mission cannot "
                        "be resumed", exc)
            self.checkpoints = False
            (self.path / "checkpoint.pkl").unlink(missing_ok=True)
            return
        write_atomic(self.path / "checkpoint.pkl", data, sync=False)

    def robot_kept(self) -> bool | None:
        """Whether the checkpoint holds its robot (False: a robot on ports, opened again on
        resume from its configuration; None: no checkpoint yet)."""
        return self.load_checkpoint()["robot"] is not None if self.has_checkpoint() else None

    def load_checkpoint(self) -> dict[str, Any]:
        return pickle.loads((self.path / "checkpoint.pkl").read_bytes())  # type: ignore[no-any-return]

    def save_leg(self, n: int, leg: Leg) -> None:
        legs = self.path / "legs"
        legs.mkdir(exist_ok=True)
        write_atomic(legs / f"{n:03d}.pkl", pickle.dumps(leg))
        self._legs[n] = leg

    def leg(self, n: int) -> Leg:
        """Leg ``n`` (read once, then kept)."""
        if n not in self._legs:
            self._legs[n] = pickle.loads((self.path / "legs" / f"{n:03d}.pkl").read_bytes())
        return self._legs[n]

    def measurement_log(self, keep: int | None = None) -> MeasurementLog:
        """``measurements.csv``, new (``keep=None``) or its first ``keep`` rows kept."""
        return MeasurementLog(self.path / "measurements.csv", keep=keep)

    def measurements(self) -> radmap.Measurements:
        """The counting intervals written so far."""
        rows = read_measurements(self.path / "measurements.csv")
        t0, t1, x0, y0, x1, y1 = rows[:, :6].T
        return radmap.Measurements(t0, t1, x0, y0, x1, y1, rows[:, 6].astype(int))

    @contextmanager
    def run_log(self) -> Iterator[None]:
        """Copy the libraries' INFO lines and above into ``run.log`` while the block runs."""
        handler = logging.FileHandler(self.path / "run.log", encoding="utf-8")
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        handler.setLevel(logging.INFO)
        loggers = [logging.getLogger(name) for name in LOGGERS]
        old = [lg.level for lg in loggers]
        for lg in loggers:
            lg.addHandler(handler)
            if lg.getEffectiveLevel() > logging.INFO:
                lg.setLevel(logging.INFO)
        try:
            yield
        finally:
            for lg, level in zip(loggers, old, strict=True):
                lg.removeHandler(handler)
                lg.setLevel(level)
            handler.close()
