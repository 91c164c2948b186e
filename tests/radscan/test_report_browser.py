"""report.html opens in headless Chromium (Debian's ``chromium``) and renders its figures."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from radscan import run_scan

Image = pytest.importorskip("PIL.Image", reason="needs pillow (the maps extra)")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def screenshot(page: Path, png: Path, size: tuple[int, int] = (1100, 1700)) -> None:
    """Render ``page`` in headless Chromium into ``png`` (no network: the page needs none)."""
    assert CHROMIUM is not None
    subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                    "--disable-background-networking", "--hide-scrollbars",
                    f"--window-size={size[0]},{size[1]}", f"--screenshot={png}", page.as_uri()],
                   check=True, capture_output=True, timeout=120)


@pytest.mark.browser
@pytest.mark.skipif(CHROMIUM is None,
                    reason="Debian's chromium is not installed (make browser-deps)")
def test_report_renders_in_headless_chromium(tmp_path: Path, tiny: dict[str, Any]) -> None:
    tiny["sources"] = [{"x": 1.2, "y": 0.8, "strength": 0.3}]
    tiny["surveyor"] = "A. Physicist"
    run_scan(tiny, tmp_path, seed=0)
    png = tmp_path / "report.png"
    screenshot(tmp_path / "report.html", png)
    image = np.asarray(Image.open(png).convert("RGB")).astype(int)
    assert image.shape[:2] == (1700, 1100)
    # the verdict badge: a block of the "contaminated" red (#b3261e) near the top
    red = np.all(np.abs(image - [0xB3, 0x26, 0x1E]) < 12, axis=2)
    rows = np.flatnonzero(red.any(axis=1))
    assert red.sum() > 500 and rows.min() < 300
    # the figures: many distinct viridis colours (the dose map), not a blank page
    colours = np.unique(image.reshape(-1, 3), axis=0)
    assert len(colours) > 200
