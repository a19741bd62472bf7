"""The HTML report opened in a real headless Chromium: every figure loads, no console errors,
no network request leaves the page, and a screenshot is saved for a person to look at."""

import os
import shutil
from pathlib import Path

import pytest

from pipeline.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
playwright = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium on this machine (.ci/run installs Debian's chromium)")

STUDY = "configs/study-tiny.yaml"


def test_report_in_headless_chromium(project):
    for stage in ("sample", "simulate", "analyze", "report"):
        assert main([stage, "--study", STUDY] + (["--no-progress"] if stage == "simulate" else [])) == 0
    report = Path("reports/tiny.html").resolve()
    console_errors, page_errors, foreign_requests = [], [], []
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM, headless=True,
            args=["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"])
        page = browser.new_page(viewport={"width": 1200, "height": 900})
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
        images = page.eval_on_selector_all(
            "img", "imgs => imgs.map(i => ({complete: i.complete, width: i.naturalWidth, src: i.src.slice(0, 22)}))")
        screenshot = Path(os.environ.get("BHA_SCREENSHOT_DIR", report.parent)) / "tiny-report.png"
        page.screenshot(path=str(screenshot), full_page=True)
        browser.close()
    assert len(images) >= 4
    assert all(image["complete"] and image["width"] > 0 for image in images), images
    assert all(image["src"].startswith("data:image/png") for image in images)
    assert console_errors == [] and page_errors == []
    assert foreign_requests == []
    assert screenshot.stat().st_size > 50_000
