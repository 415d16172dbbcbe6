"""A report opened as a person would: Debian's headless Chromium (driven by playwright, with
no browser of its own), its console, its images, its text, and its print to A4 (PDF pages
checked with poppler's pdfimages and pdftoppm)."""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from tests.conftest import skip_or_fail

CHROMIUM = "/usr/bin/chromium"
A4_PT = (595.92, 842.88)  # Chromium's A4 page in PDF points (210 x 297 mm)


def require_browser() -> None:
    """Skip where Chromium, poppler or playwright is missing, except in CI (``CI`` set),
    which installs them (.ci/run) and must run these tests."""
    missing = [t for t in (CHROMIUM, "pdftoppm", "pdfimages", "pdfinfo")
               if shutil.which(t) is None]
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        missing.append("playwright (pip)")
    if missing:
        skip_or_fail(f"the report rendering tests need {', '.join(missing)} (see .ci/run)")


@dataclass(frozen=True)
class Rendered:
    """What the browser made of a page."""

    console: list[tuple[str, str]]
    page_errors: list[str]
    images: list[dict]
    text: str
    screenshot: Path
    pdf: Path


def render(html: Path, out: Path) -> Rendered:
    """Open ``html`` from disk with the network blocked, take a screenshot of its first
    screen, print it to A4; every console message, script error and image state kept."""
    from playwright.sync_api import sync_playwright

    console: list[tuple[str, str]] = []
    errors: list[str] = []
    shot, pdf = out.with_suffix(".png"), out.with_suffix(".pdf")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        try:
            page = browser.new_page(viewport={"width": 1000, "height": 1400})
            page.on("console", lambda m: console.append((m.type, m.text)))
            page.on("pageerror", lambda e: errors.append(str(e)))
            # offline: any request that is not the file itself fails (and is logged)
            page.route(re.compile(r"^(?!file:|data:).*"), lambda route: route.abort())
            page.goto(html.resolve().as_uri(), wait_until="load")
            images = page.evaluate(
                "Array.from(document.images).map(i => ({complete: i.complete, "
                "w: i.naturalWidth, h: i.naturalHeight, alt: i.alt}))")
            text = page.inner_text("body")
            page.screenshot(path=str(shot))
            page.pdf(path=str(pdf), format="A4", print_background=True)
        finally:
            browser.close()
    return Rendered(console, errors, images, text, shot, pdf)


def pdf_pages(pdf: Path) -> tuple[int, tuple[float, float]]:
    """The number of pages and the page size (pt) that pdfinfo reads."""
    info = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True,
                          check=True).stdout
    pages = int(re.search(r"^Pages:\s+(\d+)", info, re.M).group(1))  # type: ignore[union-attr]
    m = re.search(r"^Page size:\s+([\d.]+) x ([\d.]+) pts", info, re.M)
    assert m is not None, info
    return pages, (float(m.group(1)), float(m.group(2)))


def pdf_image_placements(pdf: Path) -> list[tuple[int, int]]:
    """(page, object id) of every image drawn in the PDF (``pdfimages -list``): a figure cut
    across a page break is drawn on two pages."""
    out = subprocess.run(["pdfimages", "-list", str(pdf)], capture_output=True, text=True,
                         check=True).stdout.splitlines()[2:]
    return [(int(c[0]), int(c[10])) for c in (line.split() for line in out) if len(c) > 10]


def first_pages_png(pdf: Path, out: Path, last: int = 2) -> list[Path]:
    """The first ``last`` pages as PNG at 50 dpi (pdftoppm)."""
    subprocess.run(["pdftoppm", "-r", "50", "-png", "-f", "1", "-l", str(last), str(pdf),
                    str(out)], check=True)
    return sorted(out.parent.glob(out.name + "-*.png"))
