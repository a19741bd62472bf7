"""``bha compare``: the metrics and curves of commits, DVC experiments and the workspace side by side
in one offline page, opened in a real headless Chromium; bad revisions are refused by name."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from pipeline.cli.commands import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


def _compare_page(history) -> Path:
    """``bha compare`` of a commit, an experiment and the workspace, into reports/compare.html."""
    assert main(["compare", "HEAD~1", "tame-kite", "workspace", "--out", "reports/compare.html"]) == 0
    return history / "reports" / "compare.html"


def test_revisions_side_by_side_offline(history, capsys):
    page = _compare_page(history).read_text()
    # the changed metrics are highlighted, the unchanged one is not
    assert "<tr class='changed'><td>rate_ratio_contact.c_op</td><td class='num'>0.12</td><td class='num'>0.3</td>" in page
    assert "<tr class='changed'><td>realizations</td><td class='num'>100</td><td class='num'>100</td>" \
           "<td class='num'>200</td>" in page
    assert "2 of 2 metrics differ" in page
    assert page.count("<img ") == 2  # the rate curve and the ratio intervals


@pytest.mark.slow  # a headless Chromium
def test_the_compare_page_loads_offline_in_headless_chromium(history, capsys):
    """The page of :func:`test_revisions_side_by_side_offline` opened at 1280 px: every image
    loads, nothing is wider than the window, no request leaves the file."""
    page = _compare_page(history)
    if CHROMIUM is None:
        pytest.skip("no Chromium on this machine (.ci/run installs Debian's chromium)")
    playwright = pytest.importorskip("playwright.sync_api")
    requests = []
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        view = browser.new_page(viewport={"width": 1280, "height": 800})
        view.on("request", lambda r: requests.append(r.url))
        view.goto(page.as_uri(), wait_until="load")
        images = view.evaluate("() => [...document.images].map(i => [i.complete, i.naturalWidth])")
        wide = view.evaluate("() => document.documentElement.scrollWidth <= window.innerWidth")
        browser.close()
    assert images and all(done and width > 0 for done, width in images)
    assert wide
    assert [u for u in requests if not u.startswith(("file:", "data:"))] == []


@pytest.mark.parametrize("argv, needle", [
    (["no-such-rev"], "neither a git revision nor a DVC experiment"),
    (["HEAD~2"], "keeps no data/<study>/metrics.json"),
    (["HEAD", "--study", "other"], "keeps no data/<study>/metrics.json for other"),
    (["HEAD", "--out", "data/compare.html"], "inside reports/"),
    (["HEAD", "--out", "reports/compare.txt"], "must end in .html"),
])
def test_a_bad_revision_or_output_is_refused_by_name(history, capsys, argv, needle):
    assert main(["compare", *argv]) == 2
    assert needle in capsys.readouterr().err


def test_a_corrupt_metrics_file_is_named(history, capsys):
    Path("data/review/metrics.json").write_text("{not json")
    assert main(["compare", "workspace"]) == 2
    assert "data/review/metrics.json at workspace is not JSON" in capsys.readouterr().err
