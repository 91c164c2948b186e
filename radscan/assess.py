"""The radiation side of a mission, through :mod:`radmap`: timing, second pass, verdict, report.

* :func:`survey_timing`: the time law of a pass along its route;
* :func:`undetermined_cells`: the cells nearest the places the first pass left undetermined;
* :func:`write_report`: the fit, the verdict with its per-place limits and the dose map from the
  measurements on disk, written as ``report.json`` (the one source of truth) and rendered into
  ``report.html``.
"""

from __future__ import annotations

import json
import logging
import time
from datetime import datetime, timezone
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

import trajopt
from radscan.files import read_json, read_measurements, write_atomic, write_json
from radscan.motion import WHEEL_HEADROOM, TimeLaw
from radscan.scenario import Cell, Scenario
from radscan.version import __version__
from trajopt.robot_model import WHEEL_SPEED_MAX_MPS

if TYPE_CHECKING:
    import radmap
    from radscan.mission import Mission, Phase

log = logging.getLogger(__name__)

#: Dose-rate constants, uSv m^2 / (MBq h): a point source of A MBq gives A times this at 1 m.
#: F-18: 0.143 (AAPM Task Group 108, Madsen et al., Med. Phys. 33 (2006) 4, Table I).
DOSE_RATE_CONSTANTS = {"F-18": 0.143}
#: p-value under background below which a counting interval raises the live alarm.
ALARM_P = 1e-3
#: Later passes drive this much slower than the first (longer counting per place).
SECOND_PASS_SLOWDOWN = 3.0
#: Stop at each cell of the first later pass (s); each further pass stops twice as long.
SECOND_PASS_STOP_S = 10.0
#: Most passes after the first.
MAX_EXTRA_PASSES = 3


def detector(scenario: Scenario) -> radmap.Detector:
    """The scenario's detector as a :class:`radmap.Detector`."""
    import radmap

    d = scenario.detector
    return radmap.Detector(cps_per_usv_h=d["cps_per_usv_h"], dead_time_s=d["dead_time_s"],
                           background_usv_h=d["background_usv_h"], height_m=d["height_m"])


def survey_timing(scenario: Scenario, pass_no: int, track_width_m: float,
                  speed_mps: float | None = None) -> TimeLaw:
    """The time law of pass ``pass_no`` (1, 2, ...) for a robot of that track width.

    The first pass drives at ``speed_mps`` (the scenario's speed by default; after a re-plan,
    the survey's median speed); each later one over the places still undetermined drives slower
    and stops at every cell, twice as long as the pass before.
    """
    if pass_no == 1:
        return TimeLaw(scenario.speed_mps if speed_mps is None else speed_mps, track_width_m)
    stop = SECOND_PASS_STOP_S * 2.0 ** (pass_no - 2)
    return TimeLaw(scenario.speed_mps / SECOND_PASS_SLOWDOWN, track_width_m,
                   dwell=trajopt.Dwell(stop_s=stop))


def decay(mission: Mission) -> radmap.Decay | None:
    """The decay of the scenario's isotope, strengths at the start of the scan (None: unknown
    isotope, no decay)."""
    import radmap

    if mission.scenario.isotope not in radmap.HALF_LIFE_S:
        return None
    return radmap.Decay(mission.scenario.isotope, reference_time_s=mission._p.t_start)


def plan_survey(mission: Mission, cells: NDArray[np.int64]) -> radmap.Survey:
    """The first pass's timing along the cells (straight lines, turns on the spot) such that a
    trigger-level source anywhere in the room is detected with 95 % probability
    (:func:`radmap.plan_survey`), within the robot's wheel limits and the scenario's speed."""
    import radmap

    s = mission.scenario
    limits = trajopt.Limits(v_max=s.speed_mps, wheel_speed=WHEEL_HEADROOM * WHEEL_SPEED_MAX_MPS,
                            track_width=mission._robot.track_width_m)
    return radmap.plan_survey(s.room.grid.to_world(cells), detector(s), s.room.bounds, s.trigger,
                              limits=limits, lattice_m=s.detector["height_m"])


def far_above(counts: int, expected: float) -> bool:
    """Whether ``counts`` lie above a Poisson mean ``expected`` with p < :data:`ALARM_P`.

    Examples
    --------
    >>> far_above(3, 1.0), far_above(12, 1.0)
    (False, True)
    """
    return bool(stats.poisson.sf(counts - 1, max(expected, 1e-12)) < ALARM_P)


def measurements(mission: Mission) -> radmap.Measurements:
    """The mission's counting intervals, as written to ``measurements.csv``."""
    import radmap

    rows = read_measurements(mission.out_dir / "measurements.csv")
    t0, t1, x0, y0, x1, y1 = rows[:, :6].T
    return radmap.Measurements(t0, t1, x0, y0, x1, y1, rows[:, 6].astype(np.int64))


def clearance(mission: Mission) -> radmap.Verdict:
    """The clearance verdict on the measurements so far (computed once per row count)."""
    import radmap

    cached = mission._verdict
    if cached is not None and cached[0] == mission._p.rows:
        return cached[1]
    s = mission.scenario
    # places tested every detector height: the width of the sharpest response (radmap's advice)
    verdict = radmap.clearance(measurements(mission), detector(s), s.room.bounds, s.trigger,
                               lattice_m=s.detector["height_m"], decay=decay(mission))
    mission._verdict = (mission._p.rows, verdict)
    return verdict


def undetermined_cells(mission: Mission) -> list[Cell]:
    """Reachable cells nearest the places the verdict leaves undetermined (none otherwise)."""
    verdict = clearance(mission)
    if verdict.status != "undetermined":
        return []
    grid = mission.scenario.room.grid
    reachable = mission.scenario.room.problem.cover_mask.copy()
    for cell in mission._p.blocked:
        reachable[cell] = False
    cells = np.argwhere(reachable)
    centres = grid.to_world(cells)
    places = np.column_stack([verdict.undetermined_x, verdict.undetermined_y])
    nearest = np.argmin(((places[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2), axis=1)
    return sorted({(int(cells[i, 0]), int(cells[i, 1])) for i in nearest})


def write_report(mission: Mission, outcome: Phase) -> dict[str, Any]:
    """Decide, then write ``report.json`` and ``report.html``; return the report."""
    from radscan.report import render_html

    report = json.loads(json.dumps(build_report(mission, outcome)))  # as report.json reads
    write_json(mission.out_dir / "report.json", report)
    write_atomic(mission.out_dir / "report.html", render_html(report).encode())
    return report


def build_report(mission: Mission, outcome: Phase) -> dict[str, Any]:
    """The report of a mission: what a technician signs (see :mod:`radscan.report`)."""
    started = time.perf_counter()
    s, p = mission.scenario, mission._p
    room, grid = s.room, s.room.grid
    n_rows = p.rows
    verdict = clearance(mission) if n_rows >= 2 and p.fault is None else None
    info = read_json(mission.out_dir / "mission.json")
    legs = [mission._leg_file(i) for i in range(p.legs)]
    report: dict[str, Any] = {
        "title": "Radiological clearance survey",
        "radscan_version": __version__,
        "mission_id": mission.id,
        "outcome": outcome.value,
        "started_at": info["created_at"],
        "finished_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "surveyor": s.surveyor,
        "room": {"name": s.name, **s.data["room"], "grid_shape": list(grid.shape),
                 "bounds": list(room.bounds)},
        "instrument": {**s.instrument, **s.detector},
        "isotope": s.isotope,
        "decay_reference": (f"{info['created_at']} (start of the survey); strengths decay-"
                            f"corrected to it" if decay(mission) is not None else
                            "none: no decay correction"),
        "trigger": s.trigger,
        "duration_s": float(p.t_last - p.t_start),
        "seed": mission.seed,
        "coverage": {
            "cells_required": mission.cells_required,
            "cells_visited": mission.cells_covered,
            "cells_blocked": [list(c) for c in p.blocked],
            "cells_unreachable": [list(c) for c in p.unreachable],
        },
        "plan": p.plan,
        "survey": p.survey,
        "replans": p.replans,
        "extra_passes": p.extra_passes,
        "route": {"planned": [leg.waypoints.tolist() for leg in legs],
                  "passes": [leg.pass_no for leg in legs],
                  "driven": [list(xy) for xy in p.driven]},
        "measurements": {"file": "measurements.csv", "rows": n_rows, "counts": p.counts},
        "timing_s": dict(p.wall),
        "collisions": p.collisions,
        "incidents": {"stalls_s": [list(span) for span in p.stall.stalls], "fault": p.fault},
        "simulation": {"sources": [vars(src) for src in s.sources], "driven_true": p.truth},
    }
    report.update(_verdict_part(verdict, s, p.fault or "fewer than 2 counting intervals"))
    if verdict is not None:
        report["dose_map"] = dose_map(verdict.fit, s)
    report["timing_s"]["decide"] = time.perf_counter() - started
    return report


def dose_map(fit: Any, s: Scenario, spacing_m: float = 0.1) -> dict[str, Any]:
    """The fitted dose rate (uSv/h) at detector height over the room, with its standard
    deviation (:func:`radmap.dose_map`), as flat lists of places."""
    import radmap

    dmap = radmap.dose_map(fit, detector(s), s.room.bounds, spacing_m=spacing_m)
    gx, gy = (a.ravel() for a in np.meshgrid(dmap.x, dmap.y))
    return {"x": _rounded(gx), "y": _rounded(gy), "dose_usv_h": _rounded(dmap.dose.ravel()),
            "std_usv_h": _rounded(dmap.std.ravel())}


def _verdict_part(verdict: Any, s: Scenario, reason: str) -> dict[str, Any]:
    if verdict is None:
        return {"verdict": {"status": "undetermined", "reason": reason},
                "sources": [], "background": {"expected_usv_h": s.detector["background_usv_h"]},
                "places": None}
    fit = verdict.fit
    sources = []
    for src in fit.sources:
        sd = np.sqrt(np.clip(np.diag(src.cov), 0.0, None))
        entry = {"x": src.x, "y": src.y, "strength": src.strength, "sigma_x": float(sd[0]),
                 "sigma_y": float(sd[1]), "sigma_strength": float(sd[2]), "cov": src.cov.tolist()}
        gamma = DOSE_RATE_CONSTANTS.get(s.isotope)
        if gamma is not None:  # the activity of a bare point source giving that dose rate
            entry["activity_mbq"] = src.strength / gamma
            entry["sigma_activity_mbq"] = float(sd[2]) / gamma
        sources.append(entry)
    summary = verdict.to_dict()
    summary.pop("fit")
    return {
        "verdict": summary,
        "sources": sources,
        "background": {"expected_usv_h": s.detector["background_usv_h"],
                       "fitted_usv_h": fit.background_usv_h, "std_usv_h": fit.background_std},
        "places": {"x": _rounded(verdict.x), "y": _rounded(verdict.y),
                   "cleared": verdict.cleared.tolist(),
                   "decision_threshold": _rounded(verdict.decision_threshold),
                   "detection_limit": _rounded(verdict.detection_limit)},
    }


def _rounded(values: np.ndarray) -> list[float]:
    return [round(float(v), 5) for v in values]
