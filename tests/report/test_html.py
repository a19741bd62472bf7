"""The HTML report of a tiny study, run for real: self-contained, every figure a PNG data: URI,
every number the one its analysis table holds, the contract's cases in words.

The studies are tests/data/study-tiny.yaml and edited copies of it (see conftest.py): a mud
design with a constant Sobol quantity, one whose only quantity is constant, one whose members
fail by penetration, one without a sensitivity design, one with a hostile scenario name.
"""

from __future__ import annotations

import base64
import re
from html.parser import HTMLParser

import matplotlib.artist
import matplotlib.pyplot as plt
import pandas as pd
import pytest

from pipeline.reference.vocabulary import format_probability
from pipeline.report.cells import num
from pipeline.report.render import render_report
from pipeline.report.reproduction_sections import REPRODUCTION_TABLES
from pipeline.report.study_sections import (
    MAX_FAILED_LISTED,
    MAX_REPRODUCTION_TRAJECTORIES,
    MAX_TRAJECTORIES,
    select_trajectories,
)
from pipeline.reference.vocabulary import EVENTS, quantity

from .conftest import HOSTILE_NAME

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
STUDY_SECTIONS = ("conclusions", "summary", "configuration", "rates", "probabilities", "distributions", "sensitivity", "convergence",
                  "failures", "trajectories")
TINY_VARIANTS = ("tiny_report", "constant_report", "all_constant_report", "penetration_report",
                 "no_sensitivity_report", "escaped_report")


# ------------------------------------------------------------------------------------------
# reading the page
class _Tags(HTMLParser):
    """Every start tag with its attributes."""

    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    handle_startendtag = handle_starttag


def _parse(text: str) -> list[tuple[str, dict]]:
    parser = _Tags()
    parser.feed(text)
    return parser.tags


def _images(text: str) -> list[dict]:
    return [attrs for tag, attrs in _parse(text) if tag == "img"]


def _section(text: str, name: str) -> str:
    found = re.search(f'<section id="{name}"[ >]', text)
    if found is None:  # a section the study has nothing for (the rates of a table set without them)
        return ""
    start = found.start()
    return text[start:text.index("</section>", start)]


class _Tables(HTMLParser):
    """The tables of a fragment: class, header cells and body rows, every cell with its class,
    its text (entities decoded) and the text of the <span> inside it."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.tables: list[dict] = []
        self._row = self._cell = None
        self._head = self._span = False

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table":
            self.tables.append({"class": attrs.get("class") or "", "head": [], "rows": []})
        elif tag == "thead":
            self._head = True
        elif tag == "tbody":
            self._head = False
        elif tag == "tr" and self.tables:
            self._row = {"class": attrs.get("class") or "", "cells": []}
            if not self._head:
                self.tables[-1]["rows"].append(self._row)
        elif tag in ("td", "th") and self._row is not None:
            self._cell = {"class": attrs.get("class") or "", "text": "", "span": ""}
            (self.tables[-1]["head"] if self._head else self._row["cells"]).append(self._cell)
        elif tag == "span" and self._cell is not None:
            self._span = True

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self._cell = None
        elif tag == "span":
            self._span = False
        elif tag == "tr":
            self._row = None
        elif tag == "thead":
            self._head = False

    def handle_data(self, data):
        if self._cell is not None:
            self._cell["text"] += data
            if self._span:
                self._cell["span"] += data


def _table(fragment: str, css: str) -> dict:
    """The one table of class ``css`` in ``fragment``."""
    parser = _Tables()
    parser.feed(fragment)
    found = [t for t in parser.tables if t["class"] == css]
    assert len(found) == 1, (css, [t["class"] for t in parser.tables])
    return found[0]


def _records(table: dict) -> list[dict]:
    """The body rows of a table as {header: cell text}."""
    names = [cell["text"] for cell in table["head"]]
    return [dict(zip(names, (cell["text"] for cell in row["cells"]))) for row in table["rows"]]


def _assert_embedded_figures(text: str) -> list[dict]:
    """Every image is embedded: an SVG document or a PNG, with alt text and a display width."""
    images = _images(text)
    for attrs in images:
        src = attrs["src"]
        kind, payload = src.split(",", 1)
        data = base64.b64decode(payload, validate=True)
        if kind == "data:image/png;base64":
            assert data[:8] == PNG_MAGIC
        else:
            assert kind == "data:image/svg+xml;base64", kind
            assert b"<svg" in data[:2000] and data.rstrip().endswith(b"</svg>")
        assert attrs.get("alt")
        assert 100 <= int(attrs["width"]) <= 1080, attrs["width"]
    return images


def _assert_self_contained(text: str) -> None:
    for tag, attrs in _parse(text):
        for key in ("src", "href", "srcset", "data", "action", "poster"):
            value = (attrs.get(key) or "").strip().lower()
            assert not value.startswith(("http://", "https://", "//")), (tag, key, value)
        if attrs.get("href"):
            assert attrs["href"].startswith("#"), attrs["href"]  # in-page anchors only
        if tag == "script":
            assert "src" not in attrs
        if tag == "link":
            assert attrs.get("rel") != "stylesheet"
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", text, re.IGNORECASE)
    assert "@import" not in text and "url(" not in text


# ------------------------------------------------------------------------------------------
# what the tables say the page holds
def _shown(rendered) -> list[str]:
    scenarios = rendered.tables["scenarios"]
    return [str(s) for s in scenarios.loc[scenarios["shown"].astype(bool), "scenario"]]


def _study_images(rendered) -> dict[str, int]:
    """How many figures each study section draws, from the tables: one per figure."""
    shown = _shown(rendered)
    tables, results = rendered.tables, rendered.results
    members = results[(results["kind"] == "scenario") & results["scenario"].isin(shown)]
    sobol = tables.get("sobol")
    convergence = tables.get("convergence_probability")
    return {
        # the schematic of the studied BHA in its hole, drawn from the designs table
        "conclusions": 0, "summary": 0, "configuration": int(tables.get("designs") is not None),
        # the log-survival of first contacts (and the rpm curve of an envelope)
        "rates": int(tables.get("rate_survival") is not None and (tables["rate_survival"]["event"] == "contact").any())
        + int(tables.get("envelope_curve") is not None and len(tables["envelope_curve"]) > 0),
        "probabilities": int(tables["probabilities"]["scenario"].isin(shown).any()),
        "distributions": int(len(members) > 0),
        # bars for every quantity that varied and has an estimate (constant or undefined: words)
        "sensitivity": int(sobol is not None and (
            (sobol["status"] != "constant") & (sobol["S1"].notna() | sobol["ST"].notna())).any()),
        "convergence": int(convergence is not None and convergence["scenario"].isin(shown).any()),
        "failures": 0,
        # a reproduction report draws fewer, to stay under 3 MB
        "trajectories": min(MAX_REPRODUCTION_TRAJECTORIES if any(name in tables for name in REPRODUCTION_TABLES)
                            else MAX_TRAJECTORIES, rendered.trajectories["realization"].nunique()),
    }


def _n_realizations(rendered) -> tuple[int, int]:
    """(failed, total) from the failures table."""
    failures = rendered.tables["failures"]
    total = int(failures["n"].sum())
    return total - int(failures["ok"].sum()), total


# ------------------------------------------------------------------------------------------
def test_report_is_written_atomically(tiny_report):
    path = tiny_report.report_path
    assert path.is_file()
    assert tiny_report.text.startswith("<!DOCTYPE html>")
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary file left behind


@pytest.mark.parametrize("variant", TINY_VARIANTS)
def test_every_image_is_an_embedded_figure_and_one_per_figure(variant, request):
    rendered = request.getfixturevalue(variant)
    images = _assert_embedded_figures(rendered.text)
    assert len(images) == rendered.drawn > 0
    expected = _study_images(rendered)
    assert {name: _section(rendered.text, name).count("<img") for name in STUDY_SECTIONS} == expected
    assert sum(expected.values()) == rendered.drawn
    assert rendered.open_figures == []  # every figure closed after embedding
    assert plt.get_fignums() == []


def test_tiny_report_draws_every_kind_of_figure(tiny_report):
    # rates (log-survival), probabilities, distributions, Sobol, convergence, and each recorded
    # trajectory, and the schematic of the studied BHA
    n_recorded = tiny_report.trajectories["realization"].nunique()
    assert n_recorded == len(tiny_report.config["scenarios"]["cases"]) * tiny_report.config["simulation"]["record_per_scenario"]
    assert tiny_report.drawn == 6 + n_recorded


def test_nothing_is_fetched_from_outside_the_file(tiny_report):
    _assert_self_contained(tiny_report.text)


def test_probabilities_are_shown_with_their_wilson_intervals(tiny_report):
    shown = _shown(tiny_report)
    assert shown == list(tiny_report.config["scenarios"]["cases"])
    probabilities = tiny_report.tables["probabilities"]
    rows = probabilities[probabilities["scenario"].isin(shown)]
    expected = {(row.scenario, EVENTS[row.event].label): (format_probability(row.estimate, row.ci_low, row.ci_high),
                                                          str(int(row.successes)), str(int(row.trials)))
                for row in rows.itertuples()}
    shown_rows = _records(_table(_section(tiny_report.text, "probabilities"), "probabilities"))
    assert len(shown_rows) == len(rows) == len(expected)
    estimate = "estimate [95 % Wilson interval]"
    assert {(r["scenario"], r["event"]): (r[estimate], r["successes"], r["n"]) for r in shown_rows} == expected
    # the summary names the after-burn-in variant for steady behaviour, the sample and the scenarios
    summary = _section(tiny_report.text, "summary")
    assert "after-burn-in variant" in summary and "steady" in summary
    _, total = _n_realizations(tiny_report)
    assert f"{total} realizations" in summary
    assert f"({', '.join(shown)})" in summary


def test_format_probability():
    assert format_probability(0.14, 0.09, 0.21) == "0.14 [0.09, 0.21]"
    assert format_probability(0.0031, 0.0012, 0.0079) == "0.0031 [0.0012, 0.0079]"
    assert format_probability(0.0, 0.0, 0.11) == "0.00 [0.00, 0.11]"
    assert format_probability(float("nan"), 0.0, 1.0) == "\u2013"


def test_constant_quantity_is_reported_in_words(constant_report):
    sobol = constant_report.tables["sobol"]
    constant = sobol[sobol["quantity"] == "contacted_after_burn_in"]
    assert len(constant) and (constant["status"] == "constant").all()  # the mud design never reaches the wall
    drawn = sobol[sobol["status"] != "constant"]
    assert set(drawn["quantity"]) == {"r_max"}
    section = _section(constant_report.text, "sensitivity")
    assert "contacted_after_burn_in did not vary over the design" in section
    assert section.count("<img") == 1  # the bars of r_max
    assert "aleatory share" in section.lower()
    shares = {r["quantity"]: r["aleatory share E[Var(Y|X)]/Var(Y)"]
              for r in _records(_table(section, "aleatory"))}
    assert shares == {quantity(q).label: num(rows["aleatory_share"].iloc[0], 3) for q, rows in drawn.groupby("quantity")}


def test_failed_members_appear_in_the_failures_section(penetration_report):
    failures = penetration_report.tables["failures"]
    assert failures["penetration"].sum() > 0
    n_failed, total = _n_realizations(penetration_report)
    section = _section(penetration_report.text, "failures")
    assert f"{n_failed} of {total} realizations" in section
    per_scenario = _table(section, "failures")
    assert [(r["scenario"], r["n"], r["ok"], r["penetration"]) for r in _records(per_scenario)] == [
        (row.scenario, str(row.n), str(row.ok), str(row.penetration)) for row in failures.itertuples()]
    assert [row["class"] == "miss" for row in per_scenario["rows"]] == list(failures["failed_fraction"] > 0)
    # the failed members, in the order of the results, each with its status
    failed = penetration_report.results[penetration_report.results["status"] != "ok"]
    listed = _records(_table(section[section.index("The failed members"):], "failed-members"))
    assert len(listed) == min(len(failed), MAX_FAILED_LISTED)
    for member, row in zip(listed, failed.itertuples()):
        assert (member["scenario"], member["replicate"], member["status"]) == (
            row.scenario, str(row.replicate), row.status)
    assert any(member["status"] == "penetration" for member in listed)
    # each penetration is listed with the state it failed at, which lies beyond the bound (1e-9 m
    # here) by construction of the status, and the list says that state is not a collar's state
    clearance = penetration_report.tables["settings"]["collar_clearance"].iloc[0]
    for member, row in zip(listed, failed.itertuples()):
        assert member["r at failure (mm)"] == num(row.r_max * 1e3, 4)
        assert member["largest speed (m/s)"] == num(row.v_max, 4)
        assert member["force at failure (MN)"] == num(row.peak_contact_force * 1e-6, 4)
        assert row.r_max > clearance + 1e-9 and row.peak_contact_force > 0
    assert "not those of a collar" in section and "the rows whose status is ok" in section
    # the failed members leave every Sobol quantity without an estimate here: said in words
    sobol = penetration_report.tables["sobol"]
    undefined = [q for q, rows in sobol.groupby("quantity", sort=False) if rows[["S1", "ST"]].isna().all(axis=None)]
    sensitivity = _section(penetration_report.text, "sensitivity")
    for name in undefined:
        assert f"No Sobol indices could be estimated for {name}" in sensitivity


def test_zero_failures_read_as_a_sentence_not_a_table(tiny_report):
    n_failed, total = _n_realizations(tiny_report)
    assert n_failed == 0
    section = _section(tiny_report.text, "failures")
    assert f"All {total} realizations finished with status ok" in section
    assert "<table" not in section


def test_study_without_sensitivity_design_renders(no_sensitivity_report, tiny_report):
    assert "sensitivity" not in no_sensitivity_report.config and "sobol" not in no_sensitivity_report.tables
    text = no_sensitivity_report.text
    assert "no sensitivity design" in _section(text, "sensitivity")
    # rates (log-survival), probabilities, distributions, convergence (one panel) and the recorded
    # trajectories: no Sobol figure
    n_recorded = no_sensitivity_report.trajectories["realization"].nunique()
    # + 1: the schematic of the studied BHA
    assert no_sensitivity_report.drawn == len(_images(text)) == 5 + min(MAX_TRAJECTORIES, n_recorded)
    # an empty sobol table means the same as none
    tables = dict(tiny_report.tables, sobol=tiny_report.tables["sobol"].iloc[0:0])
    text = render_report(tiny_report.study, tables, tiny_report.results, tiny_report.trajectories.iloc[0:0])
    assert "no sensitivity design" in _section(text, "sensitivity")
    assert plt.get_fignums() == []


def test_all_constant_sobol_draws_no_bars(all_constant_report):
    sobol = all_constant_report.tables["sobol"]
    assert len(sobol) and (sobol["status"] == "constant").all()
    section = _section(all_constant_report.text, "sensitivity")
    assert "contacted_after_burn_in did not vary over the design" in section
    assert "<img" not in section and "<table" not in section
    n_recorded = all_constant_report.trajectories["realization"].nunique()
    assert all_constant_report.drawn == 5 + min(MAX_TRAJECTORIES, n_recorded)  # the rates' figure, the schematic


def test_trajectories_one_per_scenario_first_and_at_most_six(tiny_report):
    recorded = tiny_report.trajectories
    firsts = recorded.drop_duplicates("scenario")["realization"].tolist()
    assert len(firsts) == len(tiny_report.config["scenarios"]["cases"])
    copies = 4
    many = pd.concat([recorded.assign(realization=recorded["realization"] + 1000 * k) for k in range(copies)],
                     ignore_index=True)
    assert many["realization"].nunique() > MAX_TRAJECTORIES == 6
    chosen = select_trajectories(many)
    assert len(chosen) == len(set(chosen)) == MAX_TRAJECTORIES
    assert chosen[:len(firsts)] == firsts  # one per scenario first, in order of appearance
    assert set(chosen) <= set(many["realization"])
    # the report draws each recorded realization once
    section = _section(tiny_report.text, "trajectories")
    for realization in recorded["realization"].unique():
        assert f"trajectory panels of realization {realization}" in section


def test_study_text_is_escaped(escaped_report):
    assert HOSTILE_NAME in _shown(escaped_report)
    text = escaped_report.text
    assert not any(tag == "script" for tag, _ in _parse(text))
    assert "<script" not in text and HOSTILE_NAME not in text
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in _section(text, "summary")
    probabilities = _records(_table(_section(text, "probabilities"), "probabilities"))
    assert HOSTILE_NAME in {r["scenario"] for r in probabilities}  # shown as text, decoded back


def test_footer_names_the_module_that_renders_the_page(tiny_report):
    footer = tiny_report.text[tiny_report.text.index("<footer>"):]
    assert "pipeline.report.html" not in footer
    assert "pipeline.report.render" in footer


def _items(fragment: str) -> list[tuple[str, str]]:
    """The (class, text) of every <li> of a fragment, entities decoded."""
    import html

    return [(cls, html.unescape(re.sub(r"<[^>]+>", "", text)).strip())
            for cls, text in re.findall(r'<li class="([^"]*)">(.*?)</li>', fragment, flags=re.S)]


@pytest.mark.parametrize("variant", ["tiny_report", "penetration_report", "constant_report"])
def test_conclusions_come_first_and_say_what_the_conclusions_table_says(variant, request):
    rendered = request.getfixturevalue(variant)
    sections = [attrs["id"] for tag, attrs in _parse(rendered.text) if tag == "section"]
    assert sections[0] == "conclusions"
    first_table = rendered.text.index("<table")
    assert rendered.text.index('<section id="conclusions"') < first_table
    conclusions = rendered.tables["conclusions"]
    assert _items(_section(rendered.text, "conclusions")) == list(zip(conclusions.level, conclusions.text))
    # a failed member or a missed precision target is always said as a warning
    failures = rendered.tables["failures"]
    warned = {kind for kind, level in zip(conclusions.kind, conclusions.level) if level == "warning"}
    assert (failures.ok < failures.n).any() == ("failures" in warned)
    targets = rendered.tables["targets"]
    assert (~targets.meets_target.astype(bool)).any() == ("precision" in warned)


def test_header_says_when_by_what_and_how_to_regenerate(tiny_report):
    header = tiny_report.text[tiny_report.text.index("<header>"):tiny_report.text.index("</header>")]
    provenance = re.search(r'<p class="provenance">(.*?)</p>', header, flags=re.S).group(1)
    meta = dict(re.findall(r'<meta name="bha:([a-z_]+)" content="([^"]*)">', tiny_report.text))
    assert re.search(r"generated \d{4}-\d\d-\d\d \d\d:\d\d", provenance)
    from importlib import metadata

    assert f"bha {metadata.version('bha-vibration')}" in provenance and meta["version"] == metadata.version("bha-vibration")
    for key, word in (("design_hash", "design"), ("study_hash", "study"), ("analysis_digest", "analysis")):
        assert meta[key] and f"{word} {meta[key]}" in provenance
    assert "regenerate with <code>bha report --study configs/study-tiny.yaml</code>" in provenance


@pytest.mark.parametrize("variant", ["tiny_report", "repro_report", "no_sensitivity_report"])
def test_summary_counts_are_those_of_the_study(variant, request):
    """Every count the summary says is a count of the results: all realizations, the scenario
    members of all scenarios, those the per-scenario sections show, the sensitivity members."""
    import html

    rendered = request.getfixturevalue(variant)
    text = html.unescape(re.sub(r"<[^>]+>", "", _section(rendered.text, "summary")))
    results = rendered.results
    scenario_members = results[results["kind"] == "scenario"]
    n_scenarios = scenario_members["scenario"].nunique()
    assert f"{len(results)} realizations of the lateral vibration" in text
    assert f"{len(scenario_members)} members of {n_scenarios} scenario" in text
    shown = _shown(rendered)
    if len(shown) < n_scenarios:
        n_shown = int(scenario_members["scenario"].isin(shown).sum())
        assert f"show {len(shown)} of them, {n_shown} members" in text
    n_sensitivity = int((results["kind"] == "sensitivity").sum())
    assert (f"{n_sensitivity} members of the sensitivity design" in text) == (n_sensitivity > 0)


def test_the_design_review_section(review_report):
    """The review section says, per candidate and scenario, what the comparison table says, and
    draws the forest plot and the envelope's rpm curve (of P, the tiny review's probability
    target); the curve holds every candidate, weight on bit and lattice speed, and its bands are
    tabled; the reproduction section stays off (its envelope is the grid's, not this one)."""
    text, tables = review_report.text, review_report.tables
    assert 'id="review"' in text and 'id="repro-claims"' not in text
    comparison = tables["comparison"]
    for row in comparison[comparison.event == "contact_after_burn_in"].itertuples():
        assert f"{row.scenario}: {row.candidate}" in text
        assert f"[{row.ci_low:+.3f}, {row.ci_high:+.3f}]" in text
    # the alt texts state the figures' results: the verdict counts, each design's safe speeds
    counts = comparison["verdict"].value_counts()
    assert 'alt="forest plot of paired differences against the baseline: ' + ", ".join(
        f"{n} {v}" for v, n in counts.items()) + '"' in text
    bands = tables["envelope_bands"]
    first = bands.iloc[0]
    assert f'alt="severity against rotation speed: {first.candidate} at {first.weight_on_bit / 1e3:g} kN safe at' in text
    assert "Safe rpm intervals and unsafe bands" in text
    assert "not of an hour of drilling" in text  # the probability curve says which window it is of
    curve = tables["envelope_curve"]
    assert len(curve) == 2 * 2 * 9  # two candidates x two weights on bit x nine lattice speeds
    assert "Sampling to a precision" in text and len(tables["precision"]) == 2


def test_the_rare_event_section(rare_report):
    """The rare-event section shows the subset estimate and the plain one of the same scenario as
    the table says, its levels, and a note per scenario (an estimate that did not reach the event
    is marked as an upper bound)."""
    text, rare = rare_report.text, rare_report.tables["rare_events"]
    assert 'id="rare-events"' in text
    row = rare.iloc[0]
    assert f"{row.probability:.3g} [{row.ci_low:.2g}, {row.ci_high:.2g}]" in text
    assert f"[{row.plain_ci_low:.2g}, {row.plain_ci_high:.2g}]" in text
    # the alt text states the result: each scenario's estimate
    assert f'alt="rare-event probabilities by subset simulation: {row.scenario} {row.probability:.3g}' in text
    # the repeats: the estimate is their mean, each is listed, the interval is the wider
    repeats = rare_report.tables["rare_event_repeats"]
    assert len(repeats) == row.repeats == 3 and repeats["seed"].nunique() == 3
    assert row.probability == repeats["probability"].mean()
    assert row["cov"] == max(row.within_cov, row.repeat_cov)  # (row.cov is the Series method)
    for one in repeats.itertuples():
        assert f"{one.probability:.3g} [{one.ci_low:.2g}, {one.ci_high:.2g}]" in text
    assert "Repeats" in text and f"{'met' if row.meets_target else 'missed'} (&lt;= {row.target_cov:g})" in text
    levels = rare_report.tables["rare_event_levels"]
    assert levels.groupby("repeat").size().to_dict() == dict(zip(repeats["repeat"], repeats["levels"]))
    assert ("an upper bound" in text) == (not row.reached)
    # the headline gives this estimate, not the plain count, and judges it by its c.o.v.
    conclusions = _section(text, "conclusions")
    assert f"{row.probability:.2g} [{row.ci_low:.2g}, {row.ci_high:.2g}] (subset simulation, 3 repeats" in conclusions
    assert "relative precision target" in conclusions
    # every level against the plain sample: the figure, the table's verdicts, the note
    assert 'alt="subset levels against the plain sample"' in text
    assert levels["plain_trials"].eq(row.plain_trials).all()
    for level in levels.itertuples():
        verdict = ("not checkable (fewer than 10 plain members below)" if not level.checkable else
                   "agrees" if level.agrees else "disagrees")
        assert verdict in text
    assert row.check_note in text


def _without_run_stamp(text: str) -> str:
    """The page without what changes from run to run by design: when, and at which commit."""
    text = re.sub(r'content="\d{4}-\d\d-\d\d \d\d:\d\d [^"]*"', "", text)
    return re.sub(r"generated \d{4}-\d\d-\d\d \d\d:\d\d \S+|commit [0-9a-f]+(\+changes)?", "", text)


@pytest.mark.slow  # two more report stages (about 12 s)
def test_the_page_is_the_same_drawn_in_parallel_or_alone_and_run_after_run(tiny_report, report_copy, monkeypatch):
    """The report's figures are drawn together in forked processes (cells.drawing_in_parallel).
    Each figure must come out as drawn alone in this process, and a second run must give the
    same page (it did not: seaborn's stripplot jittered its dots from the global numpy random
    state), and no figure stays open."""
    from pipeline.execution import forking
    from tests.helpers import run_stage

    report_path = report_copy(tiny_report) / "reports" / f"{tiny_report.name}.html"
    study_file = "configs/study-tiny.yaml"
    monkeypatch.setattr(forking, "cores", lambda: 2)  # forked processes, even on one core
    assert run_stage("report", study_file) == 0
    again = report_path.read_text(encoding="utf-8")
    assert _without_run_stamp(again) == _without_run_stamp(tiny_report.text)
    assert plt.get_fignums() == []
    monkeypatch.setattr(forking, "cores", lambda: 1)
    assert run_stage("report", study_file) == 0
    alone = report_path.read_text(encoding="utf-8")
    assert [i["src"] for i in _images(alone)] == [i["src"] for i in _images(tiny_report.text)]
    assert _without_run_stamp(alone) == _without_run_stamp(tiny_report.text)


@pytest.mark.slow  # a report stage in a process of its own (about 15 s)
def test_a_matplotlibrc_in_the_project_changes_no_figure(tiny_report, report_copy):
    """matplotlib reads a ``matplotlibrc`` in the current folder when it is imported; one that sets
    another font, thick lines and SVG text as paths leaves the page as it was (it changed every
    figure before figures were made and drawn under matplotlib's own defaults)."""
    import subprocess
    import sys

    project = report_copy(tiny_report)
    (project / "matplotlibrc").write_text("font.sans-serif: Liberation Sans, DejaVu Sans\nlines.linewidth: 4\n"
                                          "svg.fonttype: path\naxes.facecolor: black\n")
    done = subprocess.run([sys.executable, "-m", "pipeline", "report", "--study", "configs/study-tiny.yaml"],
                          cwd=project, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    page = (project / "reports" / f"{tiny_report.name}.html").read_text(encoding="utf-8")
    assert _without_run_stamp(page) == _without_run_stamp(tiny_report.text)


@pytest.mark.slow  # a forked figure process interrupted or killed, then a report stage again
@pytest.mark.parametrize("how", ["interrupted", "killed"])
def test_a_report_stopped_while_its_figures_draw_keeps_the_last_page(tiny_report, report_copy, monkeypatch, capsys,
                                                                     how):
    """A Ctrl-C in a forked figure process (an interrupt, exit 130), or a figure process that
    dies (killed, out of memory: BrokenProcessPool, exit 1 with one line): the report stage
    stops, the page of the last finished report stays as it was, no figure stays open here,
    and the next run draws the same page as before."""
    import os

    from pipeline.execution import forking
    from pipeline.report import study_figures
    from tests.helpers import run_stage

    report_path = report_copy(tiny_report) / "reports" / f"{tiny_report.name}.html"
    study_file = "configs/study-tiny.yaml"
    monkeypatch.setattr(forking, "cores", lambda: 2)  # forked processes, even on one core
    before = report_path.read_bytes()
    drawn = study_figures.probability_intervals

    def stopped(*args, **kwargs):
        if os.getpid() == parent:
            raise AssertionError("the figure was made in the report's own process, not a forked one")
        if how == "interrupted":
            raise KeyboardInterrupt
        os._exit(9)  # as a process killed by the kernel: no exception, no result

    parent = os.getpid()
    monkeypatch.setattr(study_figures, "probability_intervals", stopped)
    status = run_stage("report", study_file)
    err = capsys.readouterr().err
    if how == "interrupted":
        assert status == 130 and "interrupted" in err
    else:
        assert status == 1 and "BrokenProcessPool" in err and len(err.strip().splitlines()) == 1
    assert report_path.read_bytes() == before
    assert plt.get_fignums() == []
    monkeypatch.setattr(study_figures, "probability_intervals", drawn)
    assert run_stage("report", study_file) == 0
    again = report_path.read_text(encoding="utf-8")
    assert _without_run_stamp(again) == _without_run_stamp(tiny_report.text)


def _schematic():
    """The BHA schematic of the design review (an annotated, constrained layout in seaborn's
    style): its arrows start at its texts' edges, so it moves with the font its text is set in."""
    from pipeline.report.decision_sections import bha_schematic

    return bha_schematic(pd.DataFrame([{"borehole.diameter": 0.2159, "stabilizer.diameter": 0.2127,
                                        "collar.outer_diameter": 0.1334, "collar.inner_diameter": 0.0714,
                                        "collar.length": 12.0}]))


def _titled_line():
    """A figure made outside any style of the report (as the trajectory figure is)."""
    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([0, 1, 2], [0, 1, 0], label="r(t)")
    ax.set_title("c\u2080 = 41.3 mm")
    ax.legend()
    return fig


@pytest.mark.parametrize("cores", [1, 2], ids=["alone", "forked"])
def test_a_figure_is_the_same_whatever_the_global_rcparams_hold(monkeypatch, cores):
    """A report's figure is made and drawn under matplotlib's own defaults: a theme a caller set,
    another font list, thicker lines, coarser path simplification, or the state two threads'
    styles left behind (which once turned every later report of a test process to seaborn's
    fonts) change no byte of it, drawn in this process or in forked ones."""
    import seaborn as sns

    from pipeline.execution import forking
    from pipeline.report import cells

    def draw_all() -> list[str]:
        with cells.drawing_in_parallel():
            figures = [cells.embed_figure(_schematic, "s", "s"), cells.embed_figure(_titled_line, "l", "l"),
                       cells.embed_figure(_titled_line, "l", "l", fmt="png")]
        return [f["uri"] for f in figures]

    monkeypatch.setattr(forking, "cores", lambda: cores)
    with matplotlib.rc_context():
        matplotlib.rcdefaults()
        reference = draw_all()
    with matplotlib.rc_context():
        sns.set_theme(style="darkgrid", font_scale=1.4)
        matplotlib.rcParams.update({"font.sans-serif": ["Liberation Sans", "DejaVu Sans"], "lines.linewidth": 4.0,
                                    "path.simplify_threshold": 1.0, "figure.dpi": 50, "savefig.facecolor": "red"})
        changed = draw_all()
    assert changed == reference
    assert plt.get_fignums() == []


class _RefusesToDraw(matplotlib.artist.Artist):
    """An artist whose drawing raises (made fine, fails only when drawn)."""

    def draw(self, renderer):
        raise ValueError("refused while drawing")


def _line(refuse: bool = False):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    if refuse:
        fig.add_artist(_RefusesToDraw())
    return fig


def test_a_figure_that_fails_among_figures_drawn_in_parallel_raises_and_leaves_nothing_open(monkeypatch):
    """A figure that fails to make, or to draw, raises from its forked process as it would
    alone, at the end of the block. Either way no figure stays open and no entry is half
    filled."""
    from pipeline.execution import forking
    from pipeline.report import cells

    monkeypatch.setattr(forking, "cores", lambda: 2)  # forked processes, even on one core

    def no_data():
        raise RuntimeError("no data")

    with pytest.raises(RuntimeError, match="no data"):
        with cells.drawing_in_parallel():
            queued = cells.embed_figure(_line, "a line", "a line")
            cells.embed_figure(no_data, "bad", "bad")
    assert queued["uri"] is None and plt.get_fignums() == []
    with pytest.raises(ValueError, match="refused while drawing"):
        with cells.drawing_in_parallel():
            cells.embed_figure(_line, "a line", "a line")
            cells.embed_figure(lambda: _line(refuse=True), "bad", "bad")
    assert plt.get_fignums() == []
    with cells.drawing_in_parallel():  # and the next report draws as before
        figures = [cells.embed_figure(_line, "a line", "a line") for _ in range(3)]
    assert all(f["uri"].startswith("data:image/svg+xml;base64,") for f in figures)
    assert len({f["uri"] for f in figures}) == 1 and plt.get_fignums() == []
