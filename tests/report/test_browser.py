"""The HTML reports opened in a real headless Chromium at a laptop's width (1280 px): every figure
loads and is drawn at no less than its own resolution and no more than twice it, nothing is wider
than the window, the conclusions are on screen above the first table, there are no console
errors, no network request leaves the page, and a full-page screenshot is saved for a person to
look at (``BHA_SCREENSHOT_DIR``, default: the test's own temporary folder, never the shared
finished project).

Slow: every test starts a headless Chromium."""

import os
import shutil
from pathlib import Path

import pytest

from tests.helpers import REPO

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
playwright = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(CHROMIUM is None, reason="no Chromium on this machine (.ci/run installs Debian's chromium)")]

#: A laptop's window: the width a design review reads the report at.
VIEWPORT = {"width": 1280, "height": 800}

#: What the page tells about its layout, measured by the browser itself.
MEASURE = """() => {
  const box = e => e.getBoundingClientRect();
  const conclusions = document.querySelector('#conclusions');
  // the first table after the conclusions (which hold the verdict and what was studied)
  const table = [...document.querySelectorAll('table')].find(t => !(conclusions && conclusions.contains(t)));
  return {
    scrollWidth: document.documentElement.scrollWidth,
    innerWidth: window.innerWidth,
    conclusionsBottom: box(conclusions).bottom,
    conclusionsItems: conclusions.querySelectorAll('li').length,
    conclusionsTop: box(conclusions).top,
    firstTableTop: table ? box(table).top : null,
    images: [...document.images].map(i => ({
      complete: i.complete, natural: i.naturalWidth, shown: box(i).width, right: box(i).right,
      kind: i.src.slice(5, 18), alt: i.alt})),
    smallestText: Math.min(...[...document.querySelectorAll('p, li, td, th, dd, figcaption')]
      .filter(e => e.offsetParent !== null).map(e => parseFloat(getComputedStyle(e).fontSize))),
  };
}"""


def _open(report: Path, screenshot: Path) -> tuple[dict, list, list, list]:
    console_errors, page_errors, foreign_requests = [], [], []
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM, headless=True,
            args=["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"])
        page = browser.new_page(viewport=VIEWPORT)
        page.on("console", lambda message: console_errors.append(message.text) if message.type == "error" else None)
        page.on("pageerror", lambda error: page_errors.append(str(error)))

        def route(request_route):
            url = request_route.request.url
            if url.startswith(("file:", "data:", "about:")):
                request_route.continue_()
            else:
                foreign_requests.append(url)
                request_route.abort()

        page.route("**/*", route)
        page.goto(report.as_uri(), wait_until="load")
        layout = page.evaluate(MEASURE)
        page.screenshot(path=str(screenshot), full_page=True)
        browser.close()
    return layout, console_errors, page_errors, foreign_requests


def _screenshot_path(default: Path, name: str) -> Path:
    folder = Path(os.environ.get("BHA_SCREENSHOT_DIR", default))
    folder.mkdir(parents=True, exist_ok=True)
    return folder / f"{name}-report.png"


def _assert_readable(layout: dict) -> None:
    """What a reader sees at 1280 px: nothing wider than the window, the conclusions on the first
    screens above the first table, every figure loaded, within the window and drawn within a
    factor 2 of its own resolution, no text under 12 px."""
    assert layout["scrollWidth"] <= layout["innerWidth"], "the page is wider than the window"
    assert layout["firstTableTop"] is not None and layout["conclusionsBottom"] <= layout["firstTableTop"]
    assert layout["conclusionsTop"] <= VIEWPORT["height"] / 2  # the conclusions start on the first screen
    for image in layout["images"]:
        assert image["complete"] and image["natural"] > 0 and image["alt"], image
        assert image["kind"] in ("image/png;bas", "image/svg+xml"), image
        assert image["right"] <= layout["innerWidth"], image
        # a raster is not blown up past its pixels, nor shipped at more than twice them
        assert 0.95 * image["shown"] <= image["natural"] <= 2.05 * image["shown"], image
    assert layout["smallestText"] >= 12, "text smaller than 12 px is hard to read"


@pytest.mark.parametrize("variant", ["tiny_report", "penetration_report", "repro_report", "long_name_report",
                                     "review_report", "rare_report"])
def test_report_in_headless_chromium(variant, request, tmp_path):
    rendered = request.getfixturevalue(variant)
    screenshot = _screenshot_path(tmp_path, rendered.name)
    layout, console_errors, page_errors, foreign_requests = _open(rendered.report_path, screenshot)

    assert console_errors == [] and page_errors == [] and foreign_requests == []
    conclusions = rendered.tables["conclusions"]
    if "verdicts" in rendered.tables:  # the verdict table says what the rate and envelope findings said
        conclusions = conclusions[~(conclusions["kind"].isin(["rates", "envelope"]) & (conclusions["level"] == "finding"))]
    assert layout["conclusionsItems"] == len(conclusions) > 0
    assert len(layout["images"]) == rendered.drawn
    _assert_readable(layout)
    assert screenshot.stat().st_size > 50_000


# every study's report (not the page of bha compare, which has no conclusions) that this checkout
# holds: none in a fresh clone (reports/ is git-ignored), where the test below is one skip
PROJECT_REPORTS = sorted(p for p in (REPO / "reports").glob("*.html") if p.stem != "compare")


@pytest.mark.skipif(not PROJECT_REPORTS, reason="no report under reports/ (dvc repro makes them)")
@pytest.mark.parametrize("report", PROJECT_REPORTS, ids=lambda p: p.stem)
def test_project_reports_read_well_at_a_laptops_width(report, tmp_path):
    """The reports ``dvc repro`` made in this checkout (quick, full, reproduction), the same checks."""
    screenshot = _screenshot_path(tmp_path, report.stem)
    layout, console_errors, page_errors, foreign_requests = _open(report, screenshot)
    assert console_errors == [] and page_errors == [] and foreign_requests == []
    assert layout["conclusionsItems"] > 0
    _assert_readable(layout)
    # a report travels by mail to a design review: under 3 MB
    assert report.stat().st_size < 3_000_000, f"{report.name}: {report.stat().st_size / 1e6:.2f} MB"
