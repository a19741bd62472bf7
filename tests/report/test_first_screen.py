"""The first screen of a report decides: the verdict table and what was studied are on screen at
1280 px, no table is wider than its box, tick labels do not run into each other, the verdict
copies the rate tables' numbers, the studied BHA reads in field units, and the worst member of
each design is one command away, replayed bit for bit.

The tests that open the page in a headless Chromium are slow; a test that replays a member or
runs a stage does it in a copy of the finished review (``report_copy``)."""

from __future__ import annotations

import base64
import html
import re
import shutil

import numpy as np
import pandas as pd
import pytest

from pipeline.cli.commands import main
from pipeline.report.decision_sections import KG_M3_PER_PPG, NEWTON_PER_KLBF
from tests.helpers import REPO, run_stage

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")

#: A laptop's screen: the verdict and the studied BHA must start on it.
FIRST_SCREEN = {"width": 1280, "height": 800}

LAYOUT = """() => {
  const box = e => e ? e.getBoundingClientRect() : null;
  const verdict = box(document.querySelector('table.verdict'));
  const reviewed = box(document.querySelector('table.reviewed'));
  const wraps = [...document.querySelectorAll('.table-wrap')].filter(w => w.offsetParent !== null)
    .map(w => ({over: w.scrollWidth - w.clientWidth, head: w.querySelector('th') ? w.querySelector('th').textContent : ''}));
  return {verdictTop: verdict && verdict.top, verdictBottom: verdict && verdict.bottom,
          reviewedTop: reviewed && reviewed.top, overflowing: wraps.filter(w => w.over > 1)};
}"""

#: The tick labels of every axis of an SVG figure, as the browser lays them out.
TICKS = """() => {
  const out = [];
  for (const axis of document.querySelectorAll('g[id^="matplotlib.axis"]')) {
    const boxes = [...axis.querySelectorAll('g[id^="xtick"] text, g[id^="ytick"] text')]
      .map(t => t.getBoundingClientRect()).filter(b => b.width > 0)
      .map(b => [b.left, b.right, b.top, b.bottom]);
    out.push({id: axis.id, boxes});
  }
  return out;
}"""


def _pages(report_path, measure, svgs: bool = False):
    playwright = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    if CHROMIUM is None:
        pytest.skip("no Chromium on this machine (.ci/run installs Debian's chromium)")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_page(viewport=FIRST_SCREEN)
        page.goto(report_path.as_uri(), wait_until="load")
        layout = page.evaluate(measure)
        ticks = []
        if svgs:
            text = report_path.read_text(encoding="utf-8")
            for uri in re.findall(r'src="data:image/svg\+xml;base64,([^"]+)"', text):
                page.set_content(base64.b64decode(uri).decode("utf-8"))
                ticks.append(page.evaluate(TICKS))
        browser.close()
    return layout, ticks


def _overlaps(boxes: list[list[float]]) -> list[tuple]:
    """Pairs of boxes that intersect by more than half a pixel both ways."""
    hits = []
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            if min(a[1], b[1]) - max(a[0], b[0]) > 0.5 and min(a[3], b[3]) - max(a[2], b[2]) > 0.5:
                hits.append((a, b))
    return hits


@pytest.mark.slow  # a headless Chromium
@pytest.mark.parametrize("variant", ["review_report", "tiny_report", "rare_report"])
def test_the_first_screen_holds_the_verdict_and_the_studied_bha(variant, request):
    rendered = request.getfixturevalue(variant)
    layout, ticks = _pages(rendered.report_path, LAYOUT, svgs=True)
    assert layout["reviewedTop"] is not None, "every report says what was studied"
    if variant == "review_report":
        assert layout["reviewedTop"] < FIRST_SCREEN["height"]
        assert layout["verdictTop"] is not None, "a design review opens with its verdict table"
        assert layout["verdictBottom"] <= FIRST_SCREEN["height"], layout
        assert layout["verdictBottom"] <= layout["reviewedTop"]
    assert layout["overflowing"] == [], "a table is wider than its box at 1280 px"
    for figure in ticks:
        for axis in figure:
            assert _overlaps(axis["boxes"]) == [], f"tick labels overlap on {axis['id']}"


# the reports this checkout holds: none in a fresh clone (reports/ is git-ignored), where the
# test below is one skip
PROJECT_REPORTS = sorted(p for p in (REPO / "reports").glob("*.html") if p.stem != "compare")


@pytest.mark.slow  # a headless Chromium
@pytest.mark.skipif(not PROJECT_REPORTS, reason="no report under reports/ (dvc repro makes them)")
@pytest.mark.parametrize("report", PROJECT_REPORTS, ids=lambda p: p.stem)
def test_the_shipped_reports_first_screens(report):
    """The same checks on the reports ``dvc repro`` made in this checkout (a review's verdict on the
    first screen; no table wider than its box; no overlapping tick labels)."""
    layout, ticks = _pages(report, LAYOUT, svgs=True)
    assert layout["reviewedTop"] is not None
    if layout["verdictTop"] is not None:
        assert layout["verdictBottom"] <= FIRST_SCREEN["height"] and layout["reviewedTop"] < FIRST_SCREEN["height"]
    assert layout["overflowing"] == [], layout["overflowing"]
    for figure in ticks:
        for axis in figure:
            assert _overlaps(axis["boxes"]) == [], f"{report.name}: tick labels overlap on {axis['id']}"


def _verdict_rows(text: str) -> list[str]:
    table = re.search(r'<table class="verdict">(.*?)</table>', text, re.S).group(1)
    return [html.unescape(re.sub(r"<[^>]+>", " ", row)) for row in re.findall(r"<tr[^>]*>(.*?)</tr>", table, re.S)][1:]


def test_the_verdict_copies_the_rates_and_the_ratios(review_report):
    """One number per quantity: each verdict cell shows the rate of the rates table and the ratio of
    the rate comparison, formatted alike, and the baseline's row says it is the baseline."""
    tables = review_report.tables
    rates, comparison = tables["rates"], tables.get("rate_comparison")
    rows = _verdict_rows(review_report.text)
    contact = rates[(rates["event"] == "contact") & (rates["case"] != "envelope")]
    assert len(rows) == contact["candidate"].nunique()
    for row in contact.itertuples():
        line = next(r for r in rows if r.split()[0] == row.candidate)
        if np.isfinite(row.rate_per_hour):
            assert f"{row.rate_per_hour:.3g} /h [{row.ci_low:.3g}, {row.ci_high:.3g}]" in line
        if row.candidate == review_report.config["candidates"]["baseline"]:
            assert "baseline" in line
    for row in comparison[comparison["event"] == "contact"].itertuples():
        if np.isfinite(row.ratio):
            line = next(r for r in rows if r.split()[0] == row.candidate)
            assert f"\u00d7{row.ratio:.3g} [{row.ci_low:.3g}, {row.ci_high:.3g}]: {row.verdict}" in line


def test_the_studied_bha_reads_in_si_and_field_units(review_report):
    """The paper's BHA (Table 1: a 9 in by 3 in collar in a 12 1/4 in hole, 20 kN) in both units; the
    candidate differs in its stabilizer only; mud is 1500 kg/m^3, 12.5 ppg."""
    text = html.unescape(review_report.text)
    table = re.search(r'<table class="reviewed">(.*?)</table>', text, re.S).group(1)
    cells = [re.sub(r"<[^>]+>", " ", c) for c in re.findall(r"<td[^>]*>(.*?)</td>", table, re.S)]
    joined = " | ".join(" ".join(c.split()) for c in cells)
    assert "228.6 / 76.2 mm (9 in / 3 in)" in joined
    assert "311.2 mm (12.25 in)" in joined and "308 mm (12.13 in)" in joined
    assert "20 kN (4.5 klbf)" in joined
    assert "310 mm (12.2 in)" in joined  # the candidate's 310 mm stabilizer
    assert joined.count("same") >= 6  # everything else of the candidate is the baseline's
    # the conversions against independent figures: 1 klbf = 4.448 kN, 1 ppg = 119.83 kg/m^3
    assert NEWTON_PER_KLBF == pytest.approx(4448.22, abs=0.01)
    assert KG_M3_PER_PPG == pytest.approx(119.826, abs=1e-3)


def test_the_worst_member_replays_bit_for_bit(review_report, report_copy, capsys):
    """``bha trajectory --study FILE --realization N`` on the report's worst member gives every stored
    column of that member again, to the bit, and its trajectory file."""
    worst = review_report.tables["worst_members"]
    assert len(worst) > 0 and worst["command"].str.startswith("bha trajectory --study ").all()
    row = worst.iloc[0]
    stored = review_report.results.set_index("realization").loc[int(row.realization)]
    assert stored[row.criterion] == row.value
    # the worst is the largest of its design's ok members
    members = review_report.results[(review_report.results["candidate"] == row.candidate)
                                    & (review_report.results["status"] == "ok")
                                    & (review_report.results["kind"] == "scenario")]
    assert row.value == members[row.criterion].max()
    root = report_copy(review_report)  # the replay writes its trajectory file into the project
    argv = row.command.split()[1:]
    code = main(argv)
    printed = capsys.readouterr().out
    assert "identical to the stored result in every column" in printed, printed
    assert code == 0
    out = root / "data" / review_report.name / "replays" / f"realization-{row.realization}.parquet"
    trajectory = pd.read_parquet(out)
    assert np.hypot(trajectory.x, trajectory.y).max() <= stored["r_max"] + 1e-12


@pytest.mark.parametrize("extra, needle", [
    (["--realization", "99999999"], "is not a row of the design"),
    ([], "--realization N"),
    (["--realization", "0", "--set", "operation.rpm=50"], "cannot change a replayed member"),
    (["--realization", "0", "--seed", "3"], "cannot change a replayed member"),
    (["--realization", "0", "--medium", "mud"], "cannot change a replayed member"),
    # the flags whose value is 0 or their default were let through, and the stepping flags ignored
    (["--realization", "0", "--seed", "0"], "--seed cannot change a replayed member"),
    (["--realization", "0", "--stepping", "fixed"], "--stepping cannot change a replayed member"),
    (["--realization", "0", "--stepping", "adaptive"], "--stepping cannot change a replayed member"),
    (["--realization", "0", "--max-step", "1e-3"], "--max-step cannot change a replayed member"),
])
def test_a_bad_replay_is_refused_by_name(review_report, report_copy, capsys, extra, needle):
    report_copy(review_report)
    study_file = review_report.tables["worst_members"]["command"].iloc[0].split()[3]
    code = main(["trajectory", "--study", study_file, *extra])
    assert code == 2 and needle in capsys.readouterr().err


def test_a_replay_needs_a_study_and_a_study_file_that_exists(review_report, report_copy, capsys):
    report_copy(review_report)
    assert main(["trajectory", "--realization", "3"]) == 2
    assert "give --study FILE too" in capsys.readouterr().err
    assert main(["trajectory", "--study", "configs/nope.yaml", "--realization", "3"]) == 2
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.slow  # a headless Chromium
def test_printing_gives_a_summary_page_first(review_report, tmp_path):
    """Printed to PDF, the navigation is gone, the conclusions (verdict, what was studied, findings)
    end their page and no table is cut at the page's edge."""
    playwright = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    if CHROMIUM is None:
        pytest.skip("no Chromium on this machine (.ci/run installs Debian's chromium)")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_page()
        page.goto(review_report.report_path.as_uri(), wait_until="load")
        page.emulate_media(media="print")
        styles = page.evaluate("""() => ({
          nav: getComputedStyle(document.querySelector('nav')).display,
          breakAfter: getComputedStyle(document.querySelector('#conclusions')).breakAfter,
          wraps: [...document.querySelectorAll('.table-wrap')].map(w => getComputedStyle(w).overflowX)})""")
        pdf = page.pdf(format="A4")
        browser.close()
    assert styles["nav"] == "none" and styles["breakAfter"] == "page"
    assert set(styles["wraps"]) == {"visible"}
    assert pdf[:5] == b"%PDF-" and pdf.count(b"/Type /Page\n") + pdf.count(b"/Type /Page ") + pdf.count(b"/Type/Page") >= 2


def test_a_replay_while_another_command_holds_the_study_still_replays_exactly(review_report, report_copy, capsys):
    """The replay writes nothing of the study's and reads parts that are only ever replaced whole: it
    runs while a stage holds the study's lock, and still matches the stored result."""
    from pipeline.store import StudyStore
    from pipeline.study.load import load_study

    report_copy(review_report)  # the lock and the replay's trajectory file are written into the project
    command = review_report.tables["worst_members"]["command"].iloc[-1]
    study_file = command.split()[3]
    store = StudyStore(load_study(study_file), study_file)
    with store.lock("bha simulate (held by the test)", log=lambda *_: None):
        assert main(command.split()[1:]) == 0
    assert "identical to the stored result in every column" in capsys.readouterr().out


def test_an_analyze_interrupted_while_it_replays_the_worst_is_refused_then_redone_exactly(review_report, report_copy,
                                                                                      capsys, monkeypatch):
    """Ctrl-C while the analyze stage replays a worst member leaves no manifest: the report refuses
    and names the command; the rerun writes the tables of an uninterrupted analysis, digest for
    digest."""
    import json

    import pipeline.stages.analyze as analyze

    root = report_copy(review_report)
    study_file = review_report.tables["worst_members"]["command"].iloc[0].split()[3]
    manifest = root / "data" / review_report.name / "analysis" / "manifest.json"
    before = json.loads(manifest.read_text())["tables"]

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(analyze, "replay_members", interrupted)
        assert run_stage("analyze", study_file) == 130
    assert not manifest.exists()
    assert run_stage("report", study_file) == 2
    assert "bha analyze" in capsys.readouterr().err
    assert run_stage("analyze", study_file) == 0
    assert json.loads(manifest.read_text())["tables"] == before


def test_the_summary_names_the_audit_that_checks_adaptive_steps(review_report):
    """A study without a numerics audit of its own does not speak of one: the summary names the
    reproduction study's audit instead."""
    from pipeline.report import study_sections

    tables = dict(review_report.tables)
    tables["settings"] = tables["settings"].assign(stepping="adaptive")
    scenarios = study_sections.shown_scenarios(tables)
    text = study_sections.summary_section(review_report.study, tables, scenarios)["paragraph"]
    assert "audit" not in review_report.tables
    assert "the reproduction study's time-step audit, configs/reproduction.yaml" in text
    assert "this study's numerics audit" not in text
