"""``report.html``: the report a technician signs, rendered from ``report.json`` alone.

One self-contained page: the figures are inline SVG drawn here (no script, no font, no image
loaded from anywhere), so it opens the same on a laptop, in a browser without network, or printed.
It shows the room, date and time, the instrument and its calibration, background, trigger,
isotope and decay reference time, the route and the dose-rate map, the sources found with their
uncertainty, the decision threshold and detection limit per place, the verdict, and lines for the
surveyor's name and signature.

An adaptive survey (``report.json["sequential"]``) says how the sequential test ended, the robot
time of its first alarm, and, where it cleared every place, that it is the basis of "clean" with
its error rate (Ville's bound).

A simulated survey never passes for a real one: its report opens with a SIMULATED banner and has
no sign-off block. A calibration used past its 12 months (``--allow-stale-calibration``) is
stated in red.
"""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from radscan.pdf import PdfJob

#: Viridis colour stops (matplotlib's map, sampled at 0, .25, .5, .75, 1).
_STOPS = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]])
_VERDICT_COLOURS = {"clean": "#1b7f3a", "contaminated": "#b3261e", "undetermined": "#a86b00"}
_STATEMENTS = {
    "clean": "With 95 % confidence no source of {trigger} uSv/h at 1 m or stronger lies in the "
             "surveyed area: every place's detection limit is at or under the trigger (a "
             "trigger-level source anywhere is called clean at most 5 % of the time).",
    "contaminated": "A source was found whose 95 % lower confidence bound on strength is at least "
                    "{trigger} uSv/h at 1 m (see the sources; a source at the trigger is called "
                    "contaminated at most 5 % of the time).",
    "undetermined": "The measurements neither exclude nor show a source of {trigger} uSv/h at "
                    "1 m everywhere: survey again where the detection limit exceeds the trigger.",
}
#: The statement of a room the sequential test certified (adaptive timing).
_SEQUENTIAL_CLEAN = (
    "Every place passed the sequential test (Wald's SPRT) against a source of {trigger} uSv/h at "
    "1 m: a trigger-level source anywhere is called clean at most {beta:.0%} of the time. The "
    "bound is Ville's inequality, exact whatever the pace the counts set and wherever the survey "
    "stopped; the survey ended as soon as the last place was cleared.")
_SIZE = 460  # figure width, px


def render_html(report: dict[str, Any]) -> str:
    """The report as one HTML page.

    Examples
    --------
    >>> page = render_html({"title": "t", "room": {"name": "r", "bounds": [0, 1, 0, 1]},
    ...                     "verdict": {"status": "clean"}, "trigger": 0.1, "sources": []})
    >>> "CLEAN" in page and "<svg" in page
    True
    """
    status = report["verdict"]["status"]
    colour = _VERDICT_COLOURS.get(status, "#444")
    statement = _statement(report)
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{_e(report.get('title', 'report'))}: {_e(report['room'].get('name', ''))}</title>",
        f"<style>{_CSS}{_PRINT_CSS}</style></head><body>",
        _simulated_banner(report),
        f"<h1>{_e(report.get('title', 'Survey report'))}</h1>",
        f"<p class='sub'>{_e(report['room'].get('name', ''))} &middot; mission "
        f"{_e(report.get('mission_id', ''))} &middot; {_e(report.get('outcome', ''))}</p>",
        f"<div class='verdict' style='border-color:{colour}'><span style='background:{colour}'>"
        f"{_e(status.upper())}</span><p>{_e(statement)}</p></div>",
        "<div class='cols'>",
        _table("Survey", _survey_rows(report)),
        _table("Instrument and calibration", _instrument_rows(report)),
        "</div>",
        "<h2>Route and dose rate</h2><div class='figs'>",
        _figure(report, "dose"),
        _figure(report, "limit"),
        "</div>",
        _sequential_table(report),
        _sources_table(report),
        _external_table(report),
        _points_table(report),
        _table("Coverage", _coverage_rows(report)),
        _no_signature() if is_simulated(report) else _signature(report),
        "</body></html>",
    ]
    return "\n".join(parts)


def _statement(r: dict[str, Any]) -> str:
    verdict, seq = r["verdict"], r.get("sequential")
    status = verdict["status"]
    if seq is not None and status == "clean" and verdict.get("basis") == "sequential test":
        return _SEQUENTIAL_CLEAN.format(trigger=r.get("trigger"), beta=seq["beta"])
    text = _STATEMENTS.get(status, "").format(trigger=r.get("trigger"))
    if seq is not None and seq.get("first_alarm_s") is not None:
        text += (f" The sequential test raised the alarm at t = {seq['first_alarm_s']:.1f} s "
                 f"of robot time.")
    return text


def _sequential_table(r: dict[str, Any]) -> str:
    seq = r.get("sequential")
    if seq is None:
        return ""
    alarm = seq.get("first_alarm_s")
    verdict = r["verdict"]
    rows = [("Timing", "adaptive: the pace set by the sequential test"),
            ("Sequential test", seq["status"]),
            ("First alarm (robot time, s)", "none" if alarm is None else f"{alarm:.1f} s"),
            ("Places cleared / alarmed / undecided",
             f"{seq['cleared']} / {seq['alarmed']} / {seq['undecided']} of {seq['places']}"),
            ("False clean at most (beta, Ville's bound)", seq["beta"]),
            ("False alarm at most (room)", seq["alpha_room"]),
            ("Basis of the verdict", verdict.get("basis", "")),
            ("Clearance verdict on the same counts", verdict.get("clearance_status", ""))]
    return _table("Sequential test (adaptive survey)", rows)


def pdf_job(report: dict[str, Any], html_file: Path, pdf_file: Path) -> PdfJob:
    """The :class:`radscan.pdf.PdfJob` that prints ``html_file`` (this report's page): each
    page's footer names the survey, and a simulated survey's pages say SIMULATED at the top."""
    from radscan.pdf import PdfJob

    footer = (f"{report.get('title', 'Survey report')}: {report['room'].get('name', '')}, "
              f"mission {report.get('mission_id', '')}, {report.get('started_at', '')}")
    header = ("SIMULATED SURVEY: no robot drove and no room was measured; not a survey record"
              if is_simulated(report) else "")
    return PdfJob(html_file, pdf_file, footer, header)


def write_pdf(folder: Path, report: dict[str, Any]) -> dict[str, Any]:
    """Print ``folder/report.html`` (already written) to ``folder/report.pdf``; what
    ``report.json`` says of it (``file`` and ``pages``, or ``file`` None and the ``reason``).
    Never raises for the PDF's sake: a scan never fails for it."""
    from radscan.pdf import print_pdfs

    (outcome,) = print_pdfs([pdf_job(report, folder / "report.html", folder / "report.pdf")])
    return outcome.to_dict()


def _e(value: Any) -> str:
    return html.escape(str(value))


def _fmt(value: Any, digits: int = 3) -> str:
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return _e(value)


def _table(title: str, rows: list[tuple[str, Any]]) -> str:
    body = "".join(f"<tr{' class=warn' if 'WARNING' in k else ''}><th>{_e(k)}</th>"
                   f"<td>{_fmt(v)}</td></tr>" for k, v in rows)
    return f"<section><h2>{_e(title)}</h2><table>{body}</table></section>"


def _survey_rows(r: dict[str, Any]) -> list[tuple[str, Any]]:
    bg = r.get("background", {})
    rows = [("Room", r["room"].get("name", "")), ("Started (UTC)", r.get("started_at", "")),
            ("Finished (UTC)", r.get("finished_at", "")),
            ("Trigger (uSv/h at 1 m)", r.get("trigger")),
            ("Isotope", r.get("isotope", "")),
            ("Decay reference time", r.get("decay_reference", "start of the survey")),
            ("Background expected (uSv/h)", bg.get("expected_usv_h", "")),
            ("Background fitted (uSv/h, room mean)",
             _pm(bg.get("fitted_usv_h"), bg.get("std_usv_h"))),
            ("Background model", bg.get("model", "constant")),
            ("Survey duration (s)", r.get("duration_s", "")),
            ("Counting intervals", r.get("measurements", {}).get("rows", "")),
            ("Counts", r.get("measurements", {}).get("counts", ""))]
    return rows


def _instrument_rows(r: dict[str, Any]) -> list[tuple[str, Any]]:
    inst = r.get("instrument", {})
    names = {"model": "Model", "serial": "Serial number", "calibrated": "Calibrated on",
             "calibration_factor": "Calibration factor",
             "cps_per_usv_h": "Sensitivity (cps per uSv/h)",
             "dead_time_s": "Dead time (s)", "background_usv_h": "Nominal background (uSv/h)",
             "height_m": "Height above floor (m)", "reference": "Calibration reference",
             "calibration_warning": "Calibration WARNING"}
    return [(names.get(k, k), v) for k, v in inst.items()]


def _coverage_rows(r: dict[str, Any]) -> list[tuple[str, Any]]:
    cov = r.get("coverage", {})
    plan = r.get("plan", {})
    return [("Cells to visit", cov.get("cells_required", "")),
            ("Cells visited", cov.get("cells_visited", "")),
            ("Cells found blocked", ", ".join(map(str, cov.get("cells_blocked", []))) or "none"),
            ("Cells cut off by obstacles",
             ", ".join(map(str, cov.get("cells_unreachable", []))) or "none"),
            ("Plan (waypoints, proven bound)",
             f"{plan.get('cost', '')} ({plan.get('lower_bound', '')}, {plan.get('status', '')})"),
            ("Re-plans", len(r.get("replans", []))),
            ("Later passes (cells each)",
             ", ".join(str(len(c)) for c in r.get("extra_passes", [])) or "none")]


def _pm(value: Any, sd: Any) -> str:
    if value is None:
        return ""
    return f"{value:.3g} \u00b1 {sd:.2g}" if sd is not None else f"{value:.3g}"


def _sources_table(r: dict[str, Any]) -> str:
    sources = r.get("sources", [])
    if not sources:
        return "<section><h2>Sources found</h2><p>None.</p></section>"
    head = ("<tr><th>#</th><th>x (m)</th><th>y (m)</th><th>strength (uSv/h at 1 m)</th>"
            f"<th>activity ({_e(r.get('isotope', ''))} point source)</th></tr>")
    rows = "".join(
        f"<tr><td>{i + 1}</td><td>{_pm(s['x'], s.get('sigma_x'))}</td>"
        f"<td>{_pm(s['y'], s.get('sigma_y'))}</td>"
        f"<td>{_pm(s['strength'], s.get('sigma_strength'))}</td>"
        f"<td>{_activity(s)}</td></tr>" for i, s in enumerate(sources))
    return (f"<section><h2>Sources found</h2><table class='wide'>{head}{rows}</table>"
            "<p class='note'>&plusmn; one standard deviation (inverse observed information).</p>"
            "</section>")


def _external_table(r: dict[str, Any]) -> str:
    external = r.get("external_field", [])
    if not external:
        return ""
    rows = "".join(
        f"<tr><td>{_e(e['wall'])}</td><td>{e['x']:.2f}, {e['y']:.2f}</td>"
        f"<td>{e['strength']:.3g}</td><td>{e['dose_at_wall_usv_h']:.3g}</td></tr>"
        for e in external)
    head = ("<tr><th>beyond the wall</th><th>fitted at x, y (m)</th>"
            "<th>strength through the wall (uSv/h at 1 m)</th>"
            "<th>dose rate it adds at the surveyed area's edge (uSv/h)</th></tr>")
    return ("<section><h2>External field</h2><table class='wide'>" + head + rows + "</table>"
            "<p class='note'>Sources beyond the surveyed area (the room next door, an injected "
            "patient behind a wall) fitted as a nuisance: they raise the counts and the detection "
            "limits near that wall but are not contamination of this room.</p></section>")


def _activity(source: dict[str, Any]) -> str:
    mbq = source.get("activity_mbq")
    return "" if mbq is None else _pm(mbq, source.get("sigma_activity_mbq")) + " MBq"


def is_simulated(report: dict[str, Any]) -> bool:
    """Whether the report is of a simulated robot (no robot drove in a room)."""
    return bool(report.get("simulated", "simulation" in report))


def _simulated_banner(r: dict[str, Any]) -> str:
    if not is_simulated(r):
        return ""
    return ("<div class='simulated'>SIMULATED SURVEY: no robot drove and no room was measured. "
            "The counts come from a simulated detector; this is not a survey record.</div>")


def _no_signature() -> str:
    return ("<section class='sign'><h2>Sign-off</h2><p class='note'>None: a simulated survey "
            "is not signed.</p></section>")


def _signature(r: dict[str, Any]) -> str:
    name = _e(r.get("surveyor", "")) or "&nbsp;"
    return ("<section class='sign'><h2>Sign-off</h2>"
            f"<p>Surveyor: <span class='line'>{name}</span></p>"
            "<p>Signature: <span class='line'>&nbsp;</span> Date: <span class='line short'>"
            "&nbsp;</span></p></section>")


# --- figures --------------------------------------------------------------------------------------
_MARGIN_LEFT, _MARGIN_BOTTOM = 30, 20  # px for the axes' labels in metres


def _figure(r: dict[str, Any], kind: str) -> str:
    xmin, xmax, ymin, ymax = _walls(r)
    scale = _SIZE / max(xmax - xmin, 1e-9)
    height = (ymax - ymin) * scale

    def px(x: float, y: float) -> tuple[float, float]:
        return (_MARGIN_LEFT + (x - xmin) * scale, (ymax - y) * scale)

    layer, legend, caption = _field_layer(r, kind, px, scale)
    bx0, by1 = px(r["room"]["bounds"][0], r["room"]["bounds"][2])
    bx1, by0 = px(r["room"]["bounds"][1], r["room"]["bounds"][3])
    items = [f"<svg xmlns='http://www.w3.org/2000/svg' width='{_SIZE + _MARGIN_LEFT}' "
             f"height='{height + _MARGIN_BOTTOM:.0f}' viewBox='0 0 {_SIZE + _MARGIN_LEFT} "
             f"{height + _MARGIN_BOTTOM:.0f}' role='img'>",
             f"<rect x='{_MARGIN_LEFT}' width='{_SIZE}' height='{height:.0f}' fill='#f4f4f4'/>",
             layer,
             # the bounds where a source is looked for (dashed) inside the walls (solid)
             f"<rect x='{bx0:.1f}' y='{by0:.1f}' width='{bx1 - bx0:.1f}' height='{by1 - by0:.1f}' "
             "fill='none' stroke='#777' stroke-dasharray='3 2'/>",
             f"<rect x='{_MARGIN_LEFT}' width='{_SIZE}' height='{height:.0f}' fill='none' "
             "stroke='#222' stroke-width='3'/>"]
    if kind == "dose":
        items += _route_layer(r, px)
        items += _points_layer(r, px)
    items += _source_layer(r, px, scale)
    items += _external_layer(r, px, (xmin, xmax, ymin, ymax))
    items += _axes(xmin, xmax, ymin, ymax, px, height)
    items.append("</svg>")
    return f"<figure>{''.join(items)}{legend}<figcaption>{_e(caption)}</figcaption></figure>"


def _walls(r: dict[str, Any]) -> tuple[float, float, float, float]:
    """The room's walls (a rectangular room's) or else its bounds, metres."""
    room = r["room"]
    if "width_m" in room and "height_m" in room:
        return 0.0, float(room["width_m"]), 0.0, float(room["height_m"])
    xmin, xmax, ymin, ymax = (float(v) for v in room["bounds"])
    return xmin, xmax, ymin, ymax


def _axes(xmin: float, xmax: float, ymin: float, ymax: float, px: Any,
          height: float, width: float = _SIZE) -> list[str]:
    """Tick labels in metres along the bottom and the left (of a plot ``width`` px wide)."""
    step = 1.0 if max(xmax - xmin, ymax - ymin) <= 8 else 2.0 if max(xmax - xmin,
                                                                      ymax - ymin) <= 16 else 5.0
    items = []
    for x in np.arange(math.ceil(xmin / step) * step, xmax + 1e-9, step):
        cx = px(float(x), ymin)[0]
        items.append(f"<text x='{cx:.1f}' y='{height + 14:.0f}' font-size='10' "
                     f"text-anchor='middle'>{x:g}</text>")
    for y in np.arange(math.ceil(ymin / step) * step, ymax + 1e-9, step):
        cy = px(xmin, float(y))[1]
        items.append(f"<text x='{_MARGIN_LEFT - 4}' y='{cy + 3:.1f}' font-size='10' "
                     f"text-anchor='end'>{y:g}</text>")
    items.append(f"<text x='{_MARGIN_LEFT + width}' y='{height + 14:.0f}' font-size='10' "
                 "text-anchor='end'>m</text>")
    return items


def _points_layer(r: dict[str, Any], px: Any) -> list[str]:
    """The numbered measurement points (``places.csv``)."""
    items = []
    for q in r.get("points") or []:
        cx, cy = px(q["x_m"], q["y_m"])
        colour = "#222" if q.get("cleared") is not False else "#c00"
        items.append(f"<text x='{cx + 3:.1f}' y='{cy - 3:.1f}' font-size='9' fill='{colour}'>"
                     f"{q['point']}</text>")
    return items


#: Most measurement points the report lists one by one (all are in ``places.csv``).
POINTS_LISTED = 40


def _points_table(r: dict[str, Any]) -> str:
    points = r.get("points") or []
    if not points:
        return ""
    shown = points if len(points) <= POINTS_LISTED else [
        q for q in points if q.get("cleared") is False][:POINTS_LISTED]
    note = ("" if shown is points else f" ({len(shown)} of {len(points)} listed: those not "
            "cleared)")
    rows = "".join(
        f"<tr><td>{q['point']}</td><td>{q['x_m']:.2f}, {q['y_m']:.2f}</td>"
        f"<td>{q['seconds']:.0f}</td><td>{_pm(q['cpm'], q['cpm_sd'])}</td>"
        f"<td>{_pm(q['usv_h'], q['usv_h_sd'])}</td>"
        f"<td>{_fmt(q['decision_threshold_usv_h_at_1m'])}</td>"
        f"<td>{_fmt(q['detection_limit_usv_h_at_1m'])}</td>"
        f"<td>{'yes' if q['cleared'] else 'no' if q['cleared'] is False else ''}</td></tr>"
        for q in shown)
    return ("<section><h2>Measurement points" + _e(note) + "</h2><p class='sub'>Numbered on "
            "Fig. 1; every point in places.csv. The reading is what was counted nearest the "
            "point; the decision threshold and detection limit (a source's dose rate at 1 m) are "
            "the largest of the verdict's places nearest it.</p><table class='points'><tr>"
            "<th>#</th><th>x, y (m)</th><th>s</th><th>cpm</th><th>uSv/h</th>"
            "<th>decision threshold</th><th>detection limit</th><th>cleared</th></tr>"
            f"{rows}</table></section>")


def _colour(u: float) -> str:
    u = min(max(u, 0.0), 1.0) * (len(_STOPS) - 1)
    i = min(int(u), len(_STOPS) - 2)
    c = _STOPS[i] + (u - i) * (_STOPS[i + 1] - _STOPS[i])
    return "#{:02x}{:02x}{:02x}".format(*tuple(int(round(v)) for v in c))


def _field_layer(r: dict[str, Any], kind: str, px: Any, scale: float) -> tuple[str, str, str]:
    """Cells of a scalar field coloured on a log scale, with their legend and caption."""
    if kind == "dose":
        field = r.get("dose_map")
        caption = ("Fig. 1: dose rate at detector height (uSv/h, log colour), planned route "
                   "(dashed), driven path (white), numbered measurement points, sources found "
                   "(red, 2-sigma ellipse); walls solid, the surveyed bounds dashed, metres.")
        if not field:
            return "", "", caption
        xs, ys, values = field["x"], field["y"], np.asarray(field["dose_usv_h"], dtype=float)
    else:
        places = r.get("places")
        caption = ("Fig. 2: detection limit per place (uSv/h at 1 m, log colour); hatched: above "
                   "the trigger; walls solid, the surveyed bounds dashed, metres.")
        if not places:
            return "", "", caption
        xs, ys = places["x"], places["y"]
        values = np.asarray(places["detection_limit"], dtype=float)
    xs, ys = np.asarray(xs, dtype=float), np.asarray(ys, dtype=float)
    step_x = _step(xs) * scale
    step_y = _step(ys) * scale
    positive = values[values > 0]
    lo = float(positive.min()) if positive.size else 1e-3
    hi = float(values.max()) if values.size else 1.0
    span = math.log(hi / lo) if hi > lo else 1.0
    cells = []
    trigger = float(r.get("trigger", math.inf))
    for x, y, v in zip(xs, ys, values, strict=True):
        cx, cy = px(float(x), float(y))
        u = math.log(max(v, lo) / lo) / span
        cells.append(f"<rect x='{cx - step_x / 2:.1f}' y='{cy - step_y / 2:.1f}' "
                     f"width='{step_x + 0.3:.1f}' height='{step_y + 0.3:.1f}' "
                     f"fill='{_colour(u)}'/>")
        if kind == "limit" and v > trigger:
            cells.append(f"<line x1='{cx - step_x / 2:.1f}' y1='{cy + step_y / 2:.1f}' "
                         f"x2='{cx + step_x / 2:.1f}' y2='{cy - step_y / 2:.1f}' stroke='#fff' "
                         "stroke-width='0.6'/>")
    stops = "".join(f"<span style='background:{_colour(k / 8)}'></span>" for k in range(9))
    legend = (f"<div class='legend'>{lo:.3g}<span class='bar'>{stops}</span>{hi:.3g} "
              f"{'uSv/h' if kind == 'dose' else 'uSv/h at 1 m'}</div>")
    return "".join(cells), legend, caption


def _step(values: np.ndarray) -> float:
    unique = np.unique(np.round(values, 9))
    return float(np.min(np.diff(unique))) if unique.size > 1 else 1.0


def _route_layer(r: dict[str, Any], px: Any) -> list[str]:
    items = []
    route = r.get("route", {})
    for leg, pass_no in zip(route.get("planned", []), route.get("passes", []), strict=False):
        if len(leg) > 1:
            pts = " ".join("{:.1f},{:.1f}".format(*px(x, y)) for x, y in leg)
            colour = "#ff9f1c" if pass_no == 2 else "#222"
            items.append(f"<polyline points='{pts}' fill='none' stroke='{colour}' "
                         "stroke-width='1.5' stroke-dasharray='5 3'/>")
            items += [f"<circle cx='{px(x, y)[0]:.1f}' cy='{px(x, y)[1]:.1f}' r='2' "
                      f"fill='{colour}'/>" for x, y in leg]
    driven = route.get("driven", [])
    if len(driven) > 1:
        pts = " ".join("{:.1f},{:.1f}".format(*px(x, y)) for x, y in driven)
        items.append(f"<polyline points='{pts}' fill='none' stroke='#fff' stroke-width='1.2'/>")
    return items


def _source_layer(r: dict[str, Any], px: Any, scale: float) -> list[str]:
    items = []
    for s in r.get("sources", []):
        cx, cy = px(s["x"], s["y"])
        cov = np.asarray(s.get("cov", np.zeros((3, 3))), dtype=float)[:2, :2]
        vals, vecs = np.linalg.eigh(cov)
        rx, ry = (2.0 * math.sqrt(max(v, 0.0)) * scale for v in vals)
        angle = -math.degrees(math.atan2(vecs[1, 1], vecs[0, 1]))
        items.append(f"<ellipse cx='{cx:.1f}' cy='{cy:.1f}' rx='{max(ry, 1.5):.1f}' "
                     f"ry='{max(rx, 1.5):.1f}' transform='rotate({angle:.1f} {cx:.1f} {cy:.1f})' "
                     "fill='none' stroke='#e00' stroke-width='1.5'/>")
        items.append(f"<path d='M{cx - 6:.1f},{cy:.1f}h12M{cx:.1f},{cy - 6:.1f}v12' "
                     "stroke='#e00' stroke-width='2'/>")
    return items


def _external_layer(r: dict[str, Any], px: Any, walls: tuple[float, float, float, float]
                    ) -> list[str]:
    """Each external source (:func:`_external_table`) as an orange arrow at the wall nearest
    it, pointing into the room along the line from the source, with the dose rate it adds at
    the surveyed area's edge: where the field comes in, not contamination."""
    xmin, xmax, ymin, ymax = walls
    items = []
    for e in r.get("external_field", []):
        wx, wy = min(max(e["x"], xmin), xmax), min(max(e["y"], ymin), ymax)
        dx, dy = wx - e["x"], wy - e["y"]
        norm = math.hypot(dx, dy) or 1.0
        dx, dy = dx / norm, dy / norm
        length, half = 0.12 * min(xmax - xmin, ymax - ymin), 0.04 * min(xmax - xmin, ymax - ymin)
        tip = px(wx + dx * length, wy + dy * length)
        base = [px(wx - dy * half, wy + dx * half), px(wx + dy * half, wy - dx * half)]
        points = " ".join(f"{x:.1f},{y:.1f}" for x, y in (tip, *base))
        label_x, label_y = px(wx + dx * length * 1.15, wy + dy * length * 1.15)
        # the label runs into the room from the arrow's tip
        anchor = "end" if dx < -0.5 else "start" if dx > 0.5 else "middle"
        items.append(f"<polygon points='{points}' fill='#e69500' stroke='#333' "
                     "stroke-width='0.8'/>")
        items.append(f"<text x='{label_x:.1f}' y='{label_y + 4:.1f}' font-size='11' "
                     f"text-anchor='{anchor}' fill='#7a4f00' stroke='#fff' stroke-width='3' "
                     f"paint-order='stroke'>external field ({_e(e['wall'])}): "
                     f"{e['dose_at_wall_usv_h']:.2g} uSv/h at the edge</text>")
    return items


_CSS = """
body{font:14px/1.4 system-ui,sans-serif;margin:24px auto;max-width:1000px;color:#111}
h1{margin:0;font-size:24px}h2{font-size:16px;margin:18px 0 6px}
.sub{color:#555;margin:2px 0 14px}
.verdict{border:3px solid;border-radius:6px;padding:10px 14px;display:flex;gap:16px;
align-items:center}
.verdict span{color:#fff;font-weight:700;font-size:20px;padding:6px 14px;border-radius:4px}
.verdict p{margin:0;font-size:15px}
.cols,.figs{display:flex;gap:24px;flex-wrap:wrap}.cols section{flex:1;min-width:300px}
.points{width:auto}.points th,.points td{font-size:12px;padding:1px 8px;white-space:nowrap}
table{border-collapse:collapse;width:100%}th,td{text-align:left;padding:3px 8px;
border-bottom:1px solid #ddd;vertical-align:top}th{font-weight:600;color:#333;width:48%}
table.wide th{width:auto}
figure{margin:0}figcaption{font-size:12px;color:#444;max-width:460px}
.legend{font-size:12px;display:flex;align-items:center;gap:6px;margin:4px 0}
.bar{display:inline-flex}.bar span{width:14px;height:10px;display:inline-block}
.note{font-size:12px;color:#555}
.sign .line{display:inline-block;min-width:260px;border-bottom:1px solid #111;margin:0 12px}
.sign .short{min-width:120px}
.simulated{background:#5c2d91;color:#fff;font-weight:700;font-size:18px;padding:10px 14px;
border-radius:6px;margin-bottom:12px;letter-spacing:.5px}
tr.warn th,tr.warn td{color:#b3261e;font-weight:700}
"""

# the printed page (report.pdf): A4 is 186 mm wide inside its margins, so the two figures go
# side by side, smaller; no table, figure or the sign-off is split between two pages
_PRINT_CSS = """
@media print{body{font-size:11px;margin:0;max-width:none}h1{font-size:19px}
h2{font-size:13px;margin:10px 0 4px;break-after:avoid}
.verdict span{font-size:16px}.verdict p{font-size:12px}
.cols,.figs{gap:14px}.cols section{min-width:0}
figure svg{width:330px;height:auto}figcaption{max-width:330px;font-size:10px}
section,figure,.verdict,.sign,tr{break-inside:avoid}
th,td{padding:2px 6px}}
"""
