"""report.pdf: printed by Chromium beside report.html, A4, numbered pages, read back by poppler."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from radscan import run_scan
from radscan.files import write_atomic
from radscan.pdf import chromium
from radscan.report import render_html, write_pdf

Image = pytest.importorskip("PIL.Image", reason="needs pillow (the maps extra)")
pytest.importorskip("playwright.sync_api", reason="needs playwright (the pdf extra)")
pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium() is None, reason="Debian's chromium is not installed "
                       "(make browser-deps)"),
    pytest.mark.skipif(shutil.which("pdftotext") is None or shutil.which("pdftoppm") is None,
                       reason="poppler-utils is not installed (make browser-deps)"),
]
A4_PT = (595.92, 842.88)  # 210 x 297 mm in points, as Chromium writes it
PURPLE = (0x5C, 0x2D, 0x91)  # the SIMULATED banner


@pytest.fixture(autouse=True)
def _pdf_on(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("RADSCAN_PDF", raising=False)


def pdf_pages(pdf: Path) -> list[str]:
    """The text of each page (pdftotext's form feeds split them)."""
    text = subprocess.run(["pdftotext", "-layout", str(pdf), "-"], capture_output=True,
                          text=True, check=True, timeout=60).stdout
    return [" ".join(page.split()) for page in text.split("\f") if page.strip()]


def page_size_pt(pdf: Path) -> tuple[float, float]:
    info = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, check=True,
                          timeout=60).stdout
    (line,) = [ln for ln in info.splitlines() if ln.startswith("Page size:")]
    w, _, h = line.split()[2:5]
    return float(w), float(h)


def render_page(pdf: Path, png_stem: Path, page: int = 1) -> Any:
    """Page ``page`` rendered at 60 dpi (pdftoppm) as an RGB array."""
    subprocess.run(["pdftoppm", "-r", "60", "-png", "-f", str(page), "-l", str(page),
                    "-singlefile", str(pdf), str(png_stem)], check=True, timeout=60)
    return np.asarray(Image.open(png_stem.with_suffix(".png")).convert("RGB")).astype(int)


@pytest.fixture(scope="module")
def scanned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A simulated scan of the tiny room with a source, PDF on."""
    from tests.radscan.conftest import TINY

    out = tmp_path_factory.mktemp("scan")
    scenario = {**TINY, "sources": [{"x": 1.2, "y": 0.8, "strength": 0.3}],
                "surveyor": "A. Physicist"}
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv("RADSCAN_PDF", raising=False)
        run_scan(scenario, out, seed=0)
    return out


def test_a_scan_writes_its_pdf_beside_the_html(scanned: Path, tmp_path: Path) -> None:
    report = json.loads((scanned / "report.json").read_text())
    pages = pdf_pages(scanned / "report.pdf")
    assert report["pdf"] == {"file": "report.pdf", "pages": len(pages)}
    assert 1 <= len(pages) <= 3  # the goal for one room
    assert page_size_pt(scanned / "report.pdf") == pytest.approx(A4_PT, abs=1.0)
    for k, text in enumerate(pages, 1):
        assert f"page {k} of {len(pages)}" in text
        assert text.startswith("SIMULATED SURVEY")  # the header of every page
    everything = " ".join(pages)
    assert "CONTAMINATED" in everything and "tiny room" in everything
    assert "None: a simulated survey is not signed" in pages[-1]
    assert "Signature:" not in everything
    # page 1 drawn: the purple banner near the top, and the dose map's many viridis colours
    image = render_page(scanned / "report.pdf", tmp_path / "page1")
    purple = np.all(np.abs(image - PURPLE) < 16, axis=2)
    assert purple.sum() > 2000 and np.flatnonzero(purple.any(axis=1)).min() < image.shape[0] / 6
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 200


def test_a_real_surveys_pdf_has_the_sign_off_on_its_last_page(scanned: Path,
                                                               tmp_path: Path) -> None:
    report = json.loads((scanned / "report.json").read_text())
    # the same report as a real robot's would read (no simulation, a real instrument)
    report.update(simulated=False, title="Radiological clearance survey")
    report.pop("simulation", None)
    write_atomic(tmp_path / "report.html", render_html(report).encode())
    assert write_pdf(tmp_path, report)["file"] == "report.pdf"
    pages = pdf_pages(tmp_path / "report.pdf")
    assert len(pages) <= 3
    assert not any("SIMULATED" in text for text in pages)
    assert "Surveyor: A. Physicist" in pages[-1] and "Signature:" in pages[-1]
    assert all("Signature:" not in text for text in pages[:-1])


def test_no_browser_no_pdf_and_the_scan_goes_on(monkeypatch: pytest.MonkeyPatch,
                                                tmp_path: Path, tiny: dict[str, Any]) -> None:
    monkeypatch.setattr("radscan.pdf.chromium", lambda: None)
    report = run_scan(tiny, tmp_path, seed=0)
    assert report.outcome == "done" and report.status == "clean"
    assert report.data["pdf"] == {"file": None,
                                  "reason": "no Chromium installed (Debian's chromium package)"}
    assert json.loads((tmp_path / "report.json").read_text())["pdf"]["file"] is None
    assert not (tmp_path / "report.pdf").exists()
    assert "no report.pdf: no Chromium installed" in (tmp_path / "run.log").read_text()


def test_turned_off_says_so(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                            tiny: dict[str, Any]) -> None:
    monkeypatch.setenv("RADSCAN_PDF", "off")
    report = run_scan(tiny, tmp_path, seed=0)
    assert report.data["pdf"] == {"file": None, "reason": "turned off (RADSCAN_PDF=off)"}
