"""The radiation side of a mission, through :mod:`radmap`: the verdict and the report.

Every function takes plain data (the scenario, the measurements, the mission's progress record)
and returns values; the runner keeps the verdict it computed last (:class:`VerdictCache`).

* :func:`clearance`: the clearance verdict on the measurements so far;
* :func:`sequential_test` and :func:`sequential_add`: with adaptive timing, the sequential test
  (:class:`radmap.SequentialClearance`) the runner feeds every counting row;
  :func:`adaptive_verdict` combines its result with the clearance verdict;
* :func:`build_report`: the fit, the verdict with its per-place limits and the dose map as the
  report's dict; :func:`write_report` writes it as ``report.json`` (the one source of truth) and
  renders it into ``report.html``; :class:`ScanReport` is what ``Mission.run`` returns.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import radmap
from radmap.sequential import ALARM, UNDECIDED, SequentialClearance, Step
from radscan.core import Progress
from radscan.files import Row, write_atomic, write_json
from radscan.motion import Leg
from radscan.scenario import Scenario
from radscan.version import __version__


@dataclass(frozen=True)
class ScanReport:
    """What a scan found, as written to ``report.json`` (:meth:`to_dict`).

    Attributes
    ----------
    outcome : str
        How the mission ended: ``"done"`` or ``"aborted"``.
    status : str
        The verdict: ``"clean"``, ``"contaminated"`` or ``"undetermined"``.
    sources : list of dict
        The sources found, strongest first (``x``, ``y``, ``strength`` and their sigmas).
    coverage : dict
        ``cells_required``, ``cells_visited``, ``cells_blocked``, ``cells_unreachable``.
    duration_s : float
        Robot time of the scan, s.
    out_dir : Path
        The mission's folder (``report.json``, ``report.html``, ``measurements.csv``).
    """

    outcome: str
    status: str
    sources: list[dict[str, Any]]
    coverage: dict[str, Any]
    duration_s: float
    out_dir: Path
    data: dict[str, Any]

    @classmethod
    def from_dict(cls, data: dict[str, Any], out_dir: Path) -> ScanReport:
        return cls(outcome=data["outcome"], status=data["verdict"]["status"],
                   sources=data["sources"], coverage=data["coverage"],
                   duration_s=float(data["duration_s"]), out_dir=out_dir, data=data)

    @property
    def verdict(self) -> dict[str, Any]:
        """The verdict part of the report (status, reason, error rates, undetermined places)."""
        return self.data["verdict"]  # type: ignore[no-any-return]

    def to_dict(self) -> dict[str, Any]:
        """The report as ``report.json`` holds it (a deep copy)."""
        return json.loads(json.dumps(self.data))  # type: ignore[no-any-return]


class VerdictCache:
    """The verdict on the first ``rows`` measurements, computed once per row count."""

    def __init__(self) -> None:
        self._rows = -1
        self._verdict: radmap.Verdict | None = None

    def get(self, rows: int, compute: Any) -> radmap.Verdict:
        if self._verdict is None or rows != self._rows:
            self._rows, self._verdict = rows, compute()
        return self._verdict


def decay(scenario: Scenario, t_start: float) -> radmap.Decay | None:
    """The decay of the scenario's isotope, strengths at ``t_start`` (None: unknown isotope,
    no decay)."""
    if scenario.isotope not in radmap.HALF_LIFE_S:
        return None
    return radmap.Decay(scenario.isotope, reference_time_s=t_start)


def clearance(meas: radmap.Measurements, scenario: Scenario, t_start: float) -> radmap.Verdict:
    """The clearance verdict on ``meas`` for the scenario's room and trigger."""
    s = scenario
    # places tested every detector height: the width of the sharpest response (radmap's advice)
    return radmap.clearance(meas, s.detector, s.room.bounds, s.trigger,
                            spacing_m=s.detector.height_m, decay=decay(s, t_start))


#: The sequential test's room-level rates: a trigger-level source anywhere is cleared at most
#: ``SEQUENTIAL_BETA`` of the time (the clearance verdict's 5 %), a clean room raises an alarm at
#: most ``SEQUENTIAL_ALPHA`` of the time (clean rooms pass at least 90 %).
SEQUENTIAL_BETA, SEQUENTIAL_ALPHA = 0.05, 0.10
#: Undecided places within this distance of the robot keep the planned pace, m (the benchmark's).
PACE_REACH_M = 0.5


def sequential_test(scenario: Scenario) -> SequentialClearance:
    """The sequential test of a trigger-level source at every place of the room, on the
    detector's known background, its clock in mission time (the isotope's decay from the start).

    Examples
    --------
    >>> from radscan.scenario import load_scenario
    >>> test = sequential_test(load_scenario({"room": {"width_m": 2, "height_m": 2,
    ...                                                "cell_m": 0.5}, "trigger": 0.15}))
    >>> test.beta, test.alpha_room, str(test.status)
    (0.05, 0.1, 'undetermined')
    """
    s = scenario
    return SequentialClearance(s.detector, s.room.bounds, s.trigger, beta=SEQUENTIAL_BETA,
                               alpha_room=SEQUENTIAL_ALPHA, decay=decay(s, 0.0))


def sequential_add(test: SequentialClearance, row: Row, t_start: float) -> Step:
    """Feed one counting row ``(t0, t1, x0, y0, x1, y1, counts)`` of a mission that started at
    robot time ``t_start`` to ``test``.

    Examples
    --------
    >>> from radscan.scenario import load_scenario
    >>> test = sequential_test(load_scenario({"room": {"width_m": 2, "height_m": 2,
    ...                                                "cell_m": 0.5}, "trigger": 0.15}))
    >>> step = sequential_add(test, (10.0, 11.0, 1.0, 1.0, 1.0, 1.0, 0), 10.0)
    >>> step.touched > 0, test.clock_s
    (True, 1.0)
    """
    # the clock at the row's own start: an interval dropped on a resume leaves a gap the
    # isotope decays over
    test.clock_s = float(row[0] - t_start)
    return test.update(float(row[1] - row[0]), float(row[2]), float(row[3]), float(row[4]),
                       float(row[5]), int(row[6]))


def sequential_settled(test: SequentialClearance, xy: tuple[float, float]) -> bool:
    """Whether no place within :data:`PACE_REACH_M` of ``xy`` is undecided.

    Examples
    --------
    >>> from radscan.scenario import load_scenario
    >>> test = sequential_test(load_scenario({"room": {"width_m": 2, "height_m": 2,
    ...                                                "cell_m": 0.5}, "trigger": 0.15}))
    >>> sequential_settled(test, (1.0, 1.0))
    False
    """
    idx = test.near(xy[0], xy[1], xy[0], xy[1], PACE_REACH_M)
    return not bool(np.any(test.undecided[idx]))


def sequential_summary(test: SequentialClearance) -> dict[str, Any]:
    """The test's result as the report and the live state give it: :meth:`to_dict` with the
    places alarmed and left undecided and the pace reach."""
    out = test.to_dict()
    for key, state in (("alarm_places", ALARM), ("undecided_places", UNDECIDED)):
        idx = np.flatnonzero(test.state == state)
        out[key] = np.column_stack([test.x[idx], test.y[idx]]).round(3).tolist()
    out["pace_reach_m"] = PACE_REACH_M
    return out


def adaptive_verdict(verdict: dict[str, Any], test: SequentialClearance) -> dict[str, Any]:
    """The verdict of an adaptive survey: the clearance verdict's part (``verdict``, as the
    report holds it) with its status replaced by the combination with the sequential test.

    * ``"contaminated"`` when the test raised an alarm (a place crossed the upper boundary) or
      the clearance verdict located a source above the trigger: either alone keeps the room shut;
    * ``"clean"`` when the test cleared every place and the verdict located no such source: the
      test is the stated basis (a trigger-level source anywhere is cleared at most ``beta`` of
      the time, Ville's inequality, whatever the pace the counts set), since the survey stopped
      as soon as it could and the fixed-time verdict on fewer counts is mostly undetermined;
    * ``"undetermined"`` otherwise, even where the verdict alone says clean: one basis of
      "clean" keeps one stated false-clean rate.

    The verdict's own status stays as ``clearance_status``.

    Examples
    --------
    >>> from radscan.scenario import load_scenario
    >>> test = sequential_test(load_scenario({"room": {"width_m": 2, "height_m": 2,
    ...                                                "cell_m": 0.5}, "trigger": 0.15}))
    >>> test.state[:] = 1  # every place cleared
    >>> v = adaptive_verdict({"status": "undetermined"}, test)
    >>> v["status"], v["clearance_status"], v["basis"]
    ('clean', 'undetermined', 'sequential test')
    """
    out = dict(verdict)
    fixed = str(verdict["status"])
    seq = test.status.value
    out["clearance_status"] = fixed
    out["sequential_status"] = seq
    if seq == "contaminated" or fixed == "contaminated":
        out["status"] = "contaminated"
        out["basis"] = " and ".join(b for b, hit in (
            ("sequential test", seq == "contaminated"),
            ("clearance", fixed == "contaminated")) if hit)
    elif seq == "clean":
        out["status"], out["basis"] = "clean", "sequential test"
        out["false_clean_rate"] = test.beta
    else:
        out["status"], out["basis"] = "undetermined", "sequential test"
    return out


def write_report(folder: Path, report: dict[str, Any]) -> ScanReport:
    """Write ``report.html``, ``report.pdf`` (where a browser can print it), ``report.json``
    and, where the report numbers its measurement points, ``places.csv`` into ``folder``; the
    report as read back (its ``pdf`` says what became of the PDF)."""
    from radscan.report import render_html, write_pdf

    data = json.loads(json.dumps(report))  # as report.json reads
    if data.get("points"):
        _write_points(folder / "places.csv", data["points"])
    write_atomic(folder / "report.html", render_html(data).encode())
    data["pdf"] = write_pdf(folder, data)  # never fails the scan: no PDF says why
    write_json(folder / "report.json", data)
    return ScanReport.from_dict(data, folder)


def _write_points(path: Path, points: list[dict[str, Any]]) -> None:
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=POINT_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(points)
    write_atomic(path, out.getvalue().encode())


def build_report(scenario: Scenario, p: Progress, legs: list[Leg], verdict: radmap.Verdict | None,
                 facts: dict[str, Any], meas: radmap.Measurements | None = None
                 ) -> dict[str, Any]:
    """The report of a mission: what a technician signs (see :mod:`radscan.report`).

    ``facts`` holds what the runner knows beside the progress: ``mission_id``, ``outcome``,
    ``started_at``, ``seed``, ``cells_required``, ``cells_visited``, ``robot`` (its
    capabilities) and ``simulated`` (whether the robot was a simulation).
    """
    started, cpu_started = time.perf_counter(), time.process_time()
    s = scenario
    room, grid, d = s.room, s.room.grid, p.drive
    report: dict[str, Any] = {
        "title": ("SIMULATED radiological clearance survey" if facts["simulated"]
                  else "Radiological clearance survey"),
        "simulated": facts["simulated"],
        "radscan_version": __version__,
        "mission_id": facts["mission_id"],
        "outcome": facts["outcome"],
        "started_at": facts["started_at"],
        "finished_at": facts["finished_at"],
        "surveyor": s.surveyor,
        "room": {"name": s.name, **s.data["room"], "grid_shape": list(grid.shape),
                 "bounds": list(room.bounds)},
        "instrument": {**s.instrument, **_detector_dict(s.detector)},
        "robot": facts["robot"],
        "isotope": s.isotope,
        "decay_reference": (f"{facts['started_at']} (start of the survey); strengths decay-"
                            f"corrected to it" if decay(s, p.t_start) is not None else
                            "none: no decay correction"),
        "trigger": s.trigger,
        "duration_s": float(d.t_last - p.t_start),
        "seed": facts["seed"],
        "coverage": {
            "cells_required": facts["cells_required"],
            "cells_visited": facts["cells_visited"],
            "cells_blocked": [list(c) for c in p.plans.blocked],
            "cells_unreachable": [list(c) for c in p.plans.unreachable],
        },
        "plan": p.plans.plan,
        "survey": p.plans.survey,
        "replans": p.plans.replans,
        "extra_passes": p.plans.extra_passes,
        "route": {"planned": [leg.waypoints.tolist() for leg in legs],
                  "passes": [leg.pass_no for leg in legs],
                  "driven": [list(xy) for xy in p.driven]},
        "measurements": {"file": "measurements.csv", "rows": p.counting.rows,
                         "counts": p.counting.counts},
        "timing_s": dict(p.wall),
        "cpu_s": dict(p.cpu),
        "collisions": d.collisions,
        "incidents": {"stalls_s": [list(span) for span in d.stall.stalls],
                      "fault": p.counting.fault},
    }
    if facts["simulated"]:
        report["simulation"] = {"sources": [vars(src) for src in s.sources],
                                "driven_true": p.truth}
    reason = p.counting.fault or "fewer than 2 counting intervals"
    report.update(_verdict_part(verdict, s, reason))
    if p.sequential is not None:
        report["sequential"] = sequential_summary(p.sequential)
        if verdict is not None:  # a faulty counter's silence would clear every place
            report["verdict"] = adaptive_verdict(report["verdict"], p.sequential)
    if verdict is not None:
        report["dose_map"] = dose_map(verdict.fit, s)
        if meas is not None and legs:
            report["points"] = measurement_points(legs[0].waypoints, meas, verdict, s.detector)
    report["timing_s"]["decide"] = time.perf_counter() - started
    report["cpu_s"]["decide"] = time.process_time() - cpu_started
    return report


#: The columns of ``places.csv``, a measurement point per row (see :func:`measurement_points`).
POINT_COLUMNS = ("point", "x_m", "y_m", "seconds", "counts", "cpm", "cpm_sd", "usv_h", "usv_h_sd",
                 "decision_threshold_usv_h_at_1m", "detection_limit_usv_h_at_1m", "cleared")


def measurement_points(waypoints: np.ndarray, meas: radmap.Measurements, verdict: radmap.Verdict,
                       det: radmap.Detector) -> list[dict[str, Any]]:
    """The first pass's waypoints as numbered measurement points, each with what was counted
    nearest to it (the intervals whose middle is closer to it than to any other point) and the
    verdict's places nearest to it: the reading (cpm as counted; uSv/h dead-time corrected) with
    its Poisson standard deviation, and the largest decision threshold and detection limit of
    its places (a source's strength at 1 m, as the trigger), cleared when all its places are.

    Examples
    --------
    >>> det = radmap.Detector(cps_per_usv_h=3.0, background_usv_h=0.1, dead_time_s=0.0)
    >>> meas = radmap.Measurements([0, 60], [60, 120], [0, 1], [0, 0], [0, 1], [0, 0], [18, 36])
    >>> class V:  # the verdict's places and their limits
    ...     x, y = np.array([0.0, 1.0]), np.array([0.0, 0.0])
    ...     cleared = np.array([True, False])
    ...     decision_threshold = detection_limit = np.array([0.05, 0.2])
    >>> [(q["point"], q["cpm"], q["usv_h"], q["cleared"])
    ...  for q in measurement_points(np.array([[0.0, 0.0], [1.0, 0.0]]), meas, V(), det)]
    [(1, 18.0, 0.1, True), (2, 36.0, 0.2, False)]
    """
    points = np.unique(np.asarray(waypoints, dtype=float), axis=0, return_index=True)
    xy = points[0][np.argsort(points[1])]  # the order the robot first reached them

    def nearest(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.argmin(np.hypot(x[:, None] - xy[:, 0], y[:, None] - xy[:, 1]), axis=1)

    by_interval = nearest((meas.x0 + meas.x1) / 2, (meas.y0 + meas.y1) / 2)
    by_place = nearest(np.asarray(verdict.x), np.asarray(verdict.y))
    seconds = np.bincount(by_interval, weights=meas.t1 - meas.t0, minlength=len(xy))
    counts = np.bincount(by_interval, weights=meas.counts, minlength=len(xy))
    rows = []
    for i, ((x, y), t, n) in enumerate(zip(xy, seconds.tolist(), counts.tolist(), strict=True)):
        cps = n / t if t > 0 else 0.0
        true_cps = cps / max(1.0 - cps * det.dead_time_s, 1e-9)  # non-paralysable dead time
        mine = by_place == i
        rows.append({
            "point": i + 1, "x_m": round(float(x), 3), "y_m": round(float(y), 3),
            "seconds": round(float(t), 2), "counts": int(n), "cpm": round(60 * cps, 2),
            "cpm_sd": round(60 * math.sqrt(n) / t, 2) if t > 0 else None,
            "usv_h": round(true_cps / det.cps_per_usv_h, 5),
            "usv_h_sd": (round(math.sqrt(n) / t / det.cps_per_usv_h, 5) if t > 0 else None),
            "decision_threshold_usv_h_at_1m": _largest(verdict.decision_threshold, mine),
            "detection_limit_usv_h_at_1m": _largest(verdict.detection_limit, mine),
            "cleared": bool(np.all(verdict.cleared[mine])) if mine.any() else None,
        })
    return rows


def _largest(values: Any, mine: np.ndarray) -> float | None:
    return round(float(np.max(np.asarray(values)[mine])), 5) if mine.any() else None


def _detector_dict(det: radmap.Detector) -> dict[str, float]:
    return {"cps_per_usv_h": det.cps_per_usv_h, "dead_time_s": det.dead_time_s,
            "background_usv_h": det.background_usv_h, "height_m": det.height_m}


def dose_map(fit: Any, s: Scenario, spacing_m: float = 0.1) -> dict[str, Any]:
    """The fitted dose rate (uSv/h) at detector height over the room, with its standard
    deviation (:func:`radmap.dose_map`), as flat lists of places."""
    dmap = radmap.dose_map(fit, s.detector, s.room.bounds, spacing_m=spacing_m)
    gx, gy = (a.ravel() for a in np.meshgrid(dmap.x, dmap.y))
    return {"x": _rounded(gx), "y": _rounded(gy), "dose_usv_h": _rounded(dmap.dose.ravel()),
            "std_usv_h": _rounded(dmap.std.ravel())}


def _verdict_part(verdict: Any, s: Scenario, reason: str) -> dict[str, Any]:
    background = s.detector.background_usv_h
    if verdict is None:
        return {"verdict": {"status": "undetermined", "reason": reason},
                "sources": [], "background": {"expected_usv_h": background}, "places": None}
    fit = verdict.fit
    sources = []
    for src in fit.sources:
        sd = np.sqrt(np.clip(np.diag(src.cov), 0.0, None))
        entry = {"x": src.x, "y": src.y, "strength": src.strength, "sigma_x": float(sd[0]),
                 "sigma_y": float(sd[1]), "sigma_strength": float(sd[2]), "cov": src.cov.tolist()}
        gamma = radmap.DOSE_RATE_CONSTANTS.get(s.isotope)
        if gamma is not None:  # the activity of a bare point source giving that dose rate
            entry["activity_mbq"] = src.strength / gamma
            entry["sigma_activity_mbq"] = float(sd[2]) / gamma
        sources.append(entry)
    summary = verdict.to_dict()
    summary.pop("fit")
    return {
        "verdict": summary,
        "sources": sources,
        # sources beyond the walls (the room next door): a nuisance, never contamination
        "external_field": [e.to_dict() for e in fit.external],
        "background": {"expected_usv_h": background, "model": fit.background_model,
                       "fitted_usv_h": fit.background_usv_h, "std_usv_h": fit.background_std},
        "places": {"x": _rounded(verdict.x), "y": _rounded(verdict.y),
                   "cleared": verdict.cleared.tolist(),
                   "decision_threshold": _rounded(verdict.decision_threshold),
                   "detection_limit": _rounded(verdict.detection_limit)},
    }


def _rounded(values: np.ndarray) -> list[float]:
    return [round(float(v), 5) for v in values]
