"""``report.pdf``: ``report.html`` printed by headless Chromium through Playwright.

Why Chromium and not WeasyPrint: the PDF is the page the technician already sees, laid out by
the same engine as the browser tests check (its inline SVG figures, flex layout and colours
come out as on screen), Debian's ``chromium`` is already what those tests need, and Playwright
(the ``pdf`` extra, in ``dev``) drives it without downloading a browser of its own. WeasyPrint
would be a second layout engine with its own CSS subset and Pango underneath, to keep in step
with the HTML. The cost is a browser start per batch (about a second); :func:`print_pdfs`
prints any number of pages in one start.

A4, the page number and count in every page's footer, and a SIMULATED header on every page of
a simulated survey (its HTML has the banner and no sign-off). Nothing here ever fails a scan:
with no Chromium or no Playwright, or a browser that fails, the outcome says why and the caller
goes on. ``RADSCAN_PDF=off`` in the environment skips the PDF the same way (the test suites set
it outside the PDF's own tests, where a browser start per scan would cost minutes).
"""

from __future__ import annotations

import asyncio
import html
import logging
import os
import re
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

#: The environment variable that turns the PDF off (``off``, ``0`` or ``no``).
PDF_ENV = "RADSCAN_PDF"
#: Milliseconds a browser start or a page may take before it counts as failed.
TIMEOUT_MS = 60_000
_BAND = "font-size:8px;width:100%;margin:0 12mm;font-family:sans-serif;"


@dataclass(frozen=True)
class PdfJob:
    """One page to print: ``html`` (a file) to ``pdf``, with a footer label on each page and a
    header line on each page ("" for none)."""

    html: Path
    pdf: Path
    footer: str
    header: str = ""


@dataclass(frozen=True)
class PdfOutcome:
    """What became of one :class:`PdfJob`: ``pages`` printed, or ``reason`` it was not."""

    pdf: Path
    pages: int | None
    reason: str = ""

    @property
    def written(self) -> bool:
        return self.pages is not None

    def to_dict(self) -> dict[str, Any]:
        """What ``report.json`` says of the PDF: its file name and pages, or why none."""
        if self.written:
            return {"file": self.pdf.name, "pages": self.pages}
        return {"file": None, "reason": self.reason}


def chromium() -> str | None:
    """Debian's Chromium (None when not installed)."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def _unavailable() -> str:
    """Why no PDF can be printed here ("" when one can)."""
    if os.environ.get(PDF_ENV, "").strip().lower() in ("off", "0", "no", "false"):
        return f"turned off ({PDF_ENV}={os.environ[PDF_ENV]})"
    if chromium() is None:
        return "no Chromium installed (Debian's chromium package)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "Playwright is not installed (pip install 'radscan[pdf]')"
    return ""


def count_pages(data: bytes) -> int:
    """The pages of a PDF that Chromium wrote (its page objects; no parser needed).

    Examples
    --------
    >>> count_pages(b"<< /Type /Pages /Count 2 >> << /Type /Page >> << /Type /Page >>")
    2
    """
    return len(re.findall(rb"/Type\s*/Page(?![a-zA-Z])", data))


def print_pdfs(jobs: Sequence[PdfJob]) -> list[PdfOutcome]:
    """Print each job's HTML file to its PDF (A4, numbered pages), in one browser.

    Never raises for want of a browser or a failing one: each outcome says what became of its
    job, and the failures are logged as warnings.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> page = pathlib.Path(tempfile.mkdtemp()) / "r.html"
    >>> _ = page.write_text("<h1>Survey</h1>")
    >>> (out,) = print_pdfs([PdfJob(page, page.with_suffix(".pdf"), "survey r")])  # doctest: +SKIP
    >>> out.pages if out.written else out.reason  # doctest: +SKIP
    1
    """
    reason = _unavailable()
    if reason or not jobs:
        return [_failed(job, reason) for job in jobs]
    try:
        return _print(jobs)
    except Exception as exc:  # the browser did not start or died: no PDF, the caller goes on
        message = " ".join(f"{type(exc).__name__}: {exc}".split())[:300]
        return [_failed(job, f"the browser failed: {message}") for job in jobs]


def _failed(job: PdfJob, reason: str) -> PdfOutcome:
    # turned off on purpose is no warning; a missing or failing browser is
    level = logging.INFO if reason.startswith("turned off") else logging.WARNING
    log.log(level, "no %s: %s", job.pdf.name, reason)
    return PdfOutcome(job.pdf, None, reason)


def _print(jobs: Sequence[PdfJob]) -> list[PdfOutcome]:
    """Print the jobs in one browser, a page per core at a time (an export prints hundreds)."""
    return asyncio.run(_print_all(jobs, workers=min(len(jobs), max(2, os.cpu_count() or 1))))


async def _print_all(jobs: Sequence[PdfJob], workers: int) -> list[PdfOutcome]:
    from playwright.async_api import async_playwright

    async with async_playwright() as pw:
        browser = await pw.chromium.launch(executable_path=chromium(), args=["--no-sandbox"],
                                           timeout=TIMEOUT_MS)
        try:
            queue = list(reversed(jobs))
            done: dict[Path, PdfOutcome] = {}

            async def worker() -> None:
                page = await browser.new_page()
                page.set_default_timeout(TIMEOUT_MS)
                while queue:
                    job = queue.pop()
                    done[job.pdf] = await _print_one(page, job)
                await page.close()

            await asyncio.gather(*(worker() for _ in range(workers)))
        finally:
            await browser.close()
    return [done[job.pdf] for job in jobs]


async def _print_one(page: Any, job: PdfJob) -> PdfOutcome:
    from playwright.async_api import PdfMargins

    margin: PdfMargins = {"top": "16mm", "bottom": "16mm", "left": "12mm", "right": "12mm"}
    # the page is self-contained (nothing loaded from anywhere): set as content it prints the
    # same for about a third less CPU than a navigation to its file
    await page.set_content(job.html.read_text(encoding="utf-8"), wait_until="load")
    footer = (f"{html.escape(job.footer)} &middot; page <span class='pageNumber'></span> of "
              "<span class='totalPages'></span>")
    data = await page.pdf(format="A4", print_background=True, margin=margin,
                          display_header_footer=True,
                          header_template=_band(job.header, "color:#5c2d91;font-weight:700"),
                          footer_template=_band(footer, "color:#444", escape_text=False))
    tmp = job.pdf.with_name(job.pdf.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(job.pdf)
    return PdfOutcome(job.pdf, count_pages(data))


def _band(text: str, style: str, escape_text: bool = True) -> str:
    """A header or footer template (Chromium draws it in the page's margin)."""
    body = html.escape(text) if escape_text else text
    return f"<div style='{_BAND}{style}'>{body}</div>" if text else "<span></span>"
