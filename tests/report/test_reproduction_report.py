"""The paper-reproduction sections of the HTML report, on the real output of a tiny
reproduction study (tests/data/study-tiny-repro.yaml: a collision-frequency sweep in air and
mud, an rpm sweep, an rpm x weight-on-bit grid and a time-step audit) and of a variant without
its grid and audit (see conftest.py). Every number is checked against the analysis table it
comes from: ``claims``, ``crossings``, ``envelope``, ``audit``, ``scenarios``.
"""

from __future__ import annotations

import math

import markupsafe
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from pipeline.reference.paper import Role
from pipeline.report import cells
from pipeline.report import reproduction_figures as rf
from pipeline.report.cells import num
from pipeline.report.render import render_report
from pipeline.report.reproduction_sections import VERDICT_CLASSES, reproduction_section
from pipeline.reference.vocabulary import DASH, column_display, law_label, parameter

from .test_html import (
    STUDY_SECTIONS,
    _assert_embedded_figures,
    _assert_self_contained,
    _images,
    _parse,
    _records,
    _section,
    _study_images,
    _table,
)

LAWS = ("bending", "paper")
VERDICT_WORDS = ("agrees", "disagrees", "inconclusive", "not testable")
#: The discrete studies of the paper (sections 3.1-3.5, Figs. 4-9) in the order of the page.
STUDY_IDS = ("repro-collision-frequency", "repro-stabilizer-diameter", "repro-rotation-speed", "repro-weight-on-bit",
             "repro-collar-length")
SECTION_IDS = ("repro-claims",) + STUDY_IDS + ("repro-sweeps", "repro-regime", "repro-audit")
SWEEP_NAMES = {"rpm_critical": "rotation speed", "length_critical": "collar length"}
MONTE_CARLO_WORDS = ("not the paper", "not the outcome of one")
REPRODUCTIONS = ("repro_report", "bare_repro_report")


def _roles(rendered) -> set[str]:
    return set(rendered.tables["scenarios"]["role"].astype(str))


def _study_role(section_id: str) -> str:
    return section_id[len("repro-"):].replace("-", "_")


def _reproduction_images(rendered) -> dict[str, int]:
    """How many figures each reproduction section draws, from the tables."""
    roles, tables = _roles(rendered), rendered.tables
    return {
        "repro-claims": 0,
        **{name: int(_study_role(name) in roles) for name in STUDY_IDS},
        "repro-sweeps": len(roles & set(SWEEP_NAMES)),
        "repro-regime": int(Role.REGIME_MAP.value in roles) + int("envelope" in tables),
        "repro-audit": int("audit" in tables) + int("first_contact" in tables),
    }


# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("variant", REPRODUCTIONS)
def test_every_image_is_an_embedded_figure_and_every_figure_closed(variant, request):
    rendered = request.getfixturevalue(variant)
    images = _assert_embedded_figures(rendered.text)
    assert len(images) == rendered.drawn
    expected = {**_study_images(rendered), **_reproduction_images(rendered)}
    assert {name: _section(rendered.text, name).count("<img") for name in expected} == expected
    assert sum(expected.values()) == rendered.drawn
    assert rendered.open_figures == [] and plt.get_fignums() == []
    _assert_self_contained(rendered.text)


def test_the_study_draws_every_reproduction_figure(repro_report):
    # a collision-frequency study, the rpm sweep, the regime map, the envelope, the audit, the horizon
    assert _reproduction_images(repro_report) == {
        "repro-claims": 0, "repro-collision-frequency": 1, "repro-stabilizer-diameter": 0,
        "repro-rotation-speed": 0, "repro-weight-on-bit": 0, "repro-collar-length": 0,
        "repro-sweeps": 1, "repro-regime": 2, "repro-audit": 2}


def test_sections_follow_the_existing_ones_in_order(repro_report):
    text = repro_report.text
    # the claims come right after the configuration: a reviewer reads the verdicts first
    head = STUDY_SECTIONS[:STUDY_SECTIONS.index("configuration") + 1]
    expected = head + ("repro-claims",) + STUDY_SECTIONS[len(head):] + SECTION_IDS[1:]
    assert [attrs["id"] for tag, attrs in _parse(text) if tag == "section"] == list(expected)
    nav = text[text.index("<nav>"):text.index("</nav>")]
    roles = _roles(repro_report)
    for name in SECTION_IDS:
        assert f'href="#{name}"' in nav, name
        section = _section(text, name)
        drawn = name not in STUDY_IDS or _study_role(name) in roles
        if name != "repro-claims":
            if drawn:
                assert "<img" in section, name
                assert any(words in section for words in MONTE_CARLO_WORDS), name
            else:  # a study the tiny study does not run: said in words
                assert "<img" not in section
                assert f"no sweep with the role &#8216;{_study_role(name)}&#8217;" in section, name


def test_claims_table_puts_the_two_laws_side_by_side_with_every_verdict(repro_report):
    claims = repro_report.tables["claims"]
    assert set(claims["law"]) == set(LAWS)
    section = _section(repro_report.text, "repro-claims")
    table = _table(section, "claims")
    header = [cell["text"] for cell in table["head"]]
    assert header == ["claim", "section", "paper statement"] + [f"{law_label(law)}: measured, verdict" for law in LAWS]
    ids = list(dict.fromkeys(claims["claim_id"]))
    assert [row["cells"][0]["text"] for row in table["rows"]] == ids  # one row per claim
    for row in table["rows"]:
        claim_id = row["cells"][0]["text"]
        mine = claims[claims["claim_id"] == claim_id].set_index("law")
        assert row["cells"][2]["text"] == mine["statement"].iloc[0]
        for law, cell in zip(LAWS, row["cells"][3:]):
            verdict = mine.loc[law, "verdict"]
            assert cell["span"] == verdict, (claim_id, law)
            assert cell["class"] == "verdict-cell v-" + verdict.replace(" ", "-"), (claim_id, law)
            assert cell["text"] == mine.loc[law, "measured"] + verdict, (claim_id, law)
    # the raw page carries the measured text escaped, verdict word in its span
    first = claims.iloc[0]
    assert f'{markupsafe.escape(first["measured"])}<br><span class="verdict">{first["verdict"]}</span>' in section
    counts = _table(section[section.index("Verdicts per law"):], "verdict-counts")
    words = [cell["text"] for cell in counts["head"]][1:-1]
    assert words == list(VERDICT_WORDS) and set(claims["verdict"]) <= set(words)
    shown = {record["law"]: record for record in _records(counts)}
    assert list(shown) == [law_label(law) for law in LAWS]
    for law in LAWS:
        verdicts = claims.loc[claims["law"] == law, "verdict"].value_counts()
        record = shown[law_label(law)]
        assert {word: record[word] for word in words} == {word: str(int(verdicts.get(word, 0))) for word in words}
        assert record["claims"] == str(int((claims["law"] == law).sum()))


def _crossing_text(row, unit: str) -> str:
    def shown(value) -> str:
        return DASH if pd.isna(value) else f"{float(value):.4g}"

    if row.status == "outside sweep":  # an extrapolation is not an estimate: no number
        return DASH
    if row.status == "never":
        return f"> {shown(row.low)} {unit} (P stays below 0.5)"
    if row.status == "always":
        return f"< {shown(row.high)} {unit} (P stays above 0.5)"
    return f"{shown(row.estimate)} [{shown(row.low)}, {shown(row.high)}] {unit}"


@pytest.mark.parametrize("variant", REPRODUCTIONS)
def test_crossings_table_shows_each_crossing_and_flags_the_misses(variant, request):
    rendered = request.getfixturevalue(variant)
    crossings = rendered.tables["crossings"]
    sweeps = _section(rendered.text, "repro-sweeps")
    table = _table(sweeps, "crossings")
    rows = {(cells[0]["text"], cells[1]["text"], cells[2]["text"]): (row["class"], [c["text"] for c in cells])
            for row in table["rows"] for cells in [row["cells"]]}
    assert len(rows) == len(table["rows"]) == len(crossings)
    flagged = 0
    for row in crossings.itertuples():
        unit = parameter(row.parameter).shown_unit
        css, cells = rows[(SWEEP_NAMES[row.role], row.medium, row.law)]
        assert cells[3] == _crossing_text(row, unit), row
        assert cells[4] == f"{row.paper_value:.4g} {unit}"
        if pd.isna(row.low) and pd.isna(row.high):  # nothing to hold the paper's value against
            assert cells[5] == DASH and css == "", row
            assert cells[6] == row.status
            continue
        low = -math.inf if pd.isna(row.low) else row.low
        high = math.inf if pd.isna(row.high) else row.high
        outside = not (low <= row.paper_value <= high)
        assert css == ("miss" if outside else ""), row
        assert cells[5] == ("no" if outside else "yes")
        assert cells[6] == row.status
        flagged += outside
        if row.status == "never":
            assert f"&gt; {row.low:.4g} {unit}" in sweeps
    assert len(table["rows"]) - sum(css == "" for css, _ in rows.values()) == flagged
    if variant == "bare_repro_report":  # the variant was made to hold both kinds of row
        assert flagged and (crossings["status"] == "never").any()


def test_envelope_table_shows_weight_on_bit_in_kn_and_the_rpm(repro_report):
    envelope = repro_report.tables["envelope"].sort_values("weight_on_bit", kind="stable")
    regime = _section(repro_report.text, "repro-regime")
    assert "Operating envelope" in regime
    shown = _records(_table(regime[regime.index("Operating envelope"):], "envelope"))
    assert [(r["weight on bit (kN)"], r["largest rpm, estimate"]) for r in shown] == [
        (f"{row.weight_on_bit / 1e3:.4g}", num(row.rpm_estimate, 3)) for row in envelope.itertuples()]


def test_audit_section_counts_the_converged_quantities_per_law(repro_report):
    audit = repro_report.tables["audit"]
    section = _section(repro_report.text, "repro-audit")
    assert "docs/model.md, section 4" in section
    converged = audit.groupby(["law", "case", "medium", "quantity"], sort=False)["converged"].all()
    for law in LAWS:
        per_quantity = converged.loc[law]
        c, t = int(per_quantity.sum()), len(per_quantity)
        css = "good" if c == t else "bad"
        assert f'<p class="note {css}">{law_label(law)}: {c} of {t} quantities converged' in section, law
    paper_settles = bool(converged.loc["paper"].all())
    assert ("contrary to that prediction" if paper_settles else "the audit confirms it") in section
    # the cells: the value at each step, its change from the finest step and the mark of a miss
    fixed_dts = sorted(audit.loc[audit["stepping"] == "fixed", "dt"].unique(), reverse=True)
    for dt in fixed_dts:
        assert f"dt = {dt:g} s" in section
    for dt in audit.loc[audit["stepping"] == "adaptive", "dt"].unique():
        assert f"adaptive, dt = {dt:g} s" in section  # adaptive stepping beside fixed, same sequences

    def header(row):
        return f"dt = {row.dt:g} s" if row.stepping == "fixed" else f"{row.stepping}, dt = {row.dt:g} s"

    start = section.index("<h3>Time step</h3>")
    tables = [_table(part, "audit") for part in section[start:].split("<h3>")[2:2 + len(LAWS)]]
    for law, table in zip(LAWS, tables):
        shown = {(r["case"], r["medium"], r["quantity"]): r for r in _records(table)}
        rows = audit[audit["law"] == law]
        assert len(shown) == len(converged.loc[law])
        for row in rows.itertuples():
            cell = shown[(row.case, row.medium, column_display(row.quantity)[0])][header(row)]
            assert cell.endswith("\u2717") == (not row.converged), (law, row)
            if row.quantity.startswith("p_"):  # probabilities to three decimals
                reference = row.stepping == "fixed" and row.dt == min(fixed_dts)  # the finest fixed step
                text = f"{row.value:.3f}" + ("" if reference else f" ({row.change:+.3f})")
                assert cell == text + ("" if row.converged else " \u2717"), (law, row)
    # the horizon check draws the collision-frequency scenarios in air, both laws
    horizon = section[section.index("<h3>Horizon</h3>"):]
    assert "<img" in horizon
    scenarios = repro_report.tables["scenarios"]
    frequency = scenarios[scenarios["role"] == Role.COLLISION_FREQUENCY.value]
    assert set(frequency["medium"]) == {"air", "mud"}
    air = frequency[frequency["medium"] == "air"]
    labels = {r["curve"] for r in _records(_table(horizon, "horizon"))}
    assert labels == {f"{row.law}, air, f = {row.value:g} Hz" for row in air.itertuples()}
    assert "mud, f" not in horizon  # the representative scenarios are the air ones


def test_plain_tiny_report_has_no_reproduction_section(tiny_report, repro_report):
    plain = tiny_report.text
    assert "repro-" not in plain and "verdict" not in plain
    # first_contact belongs to the base contract: alone it adds nothing; an empty points table neither
    assert "first_contact" in tiny_report.tables
    points = repro_report.tables["points"].iloc[0:0]
    assert reproduction_section(dict(tiny_report.tables, points=points)) == {"enabled": False}


def test_missing_regime_and_audit_are_said_in_a_sentence(bare_repro_report):
    assert "grids" not in bare_repro_report.config and "audit" not in bare_repro_report.config
    assert not {"audit", "envelope"} & set(bare_repro_report.tables)
    text = bare_repro_report.text
    regime = _section(text, "repro-regime")
    assert "no regime grid" in regime and "No envelope table" in regime
    assert "<img" not in regime
    audit = _section(text, "repro-audit")
    assert "no time-step audit" in audit
    assert "<table class=\"audit\"" not in audit
    # the horizon check still runs on the first-contact curves of the base contract
    assert "<img" in audit[audit.index("<h3>Horizon</h3>"):]
    assert len(_images(text)) == bare_repro_report.drawn


def test_claims_alone_render_every_other_part_in_words(repro_report):
    """The reproduction part is on as soon as one of its tables exists; what is missing is said."""
    tables = {name: repro_report.tables[name] for name in ("settings", "claims")}
    drawn = []
    original = cells.figure_to_data_uri

    def counting(fig, *args, **kwargs):
        drawn.append(fig)
        return original(fig, *args, **kwargs)

    with pytest.MonkeyPatch.context() as monkeypatch:
        monkeypatch.setattr(cells, "figure_to_data_uri", counting)
        text = render_report(repro_report.study, tables, repro_report.results.iloc[0:0],
                             repro_report.trajectories.iloc[0:0])
    assert drawn == [] and _images(text) == []
    assert len(_table(_section(text, "repro-claims"), "claims")["rows"]) == repro_report.tables["claims"]["claim_id"].nunique()
    for name in STUDY_IDS:
        assert f"no sweep with the role &#8216;{_study_role(name)}&#8217;" in _section(text, name)
    sweeps = _section(text, "repro-sweeps")
    assert "no rpm or length sweep" in sweeps and "No crossings table" in sweeps
    regime = _section(text, "repro-regime")
    assert "no regime grid" in regime and "No envelope table" in regime
    audit = _section(text, "repro-audit")
    assert "no time-step audit" in audit and "horizon check is skipped" in audit


def test_heatmap_positions():
    ascending = np.array([35.0, 40.0, 45.0, 50.0])
    assert rf._index_position(ascending, 45.0) == pytest.approx(2.5)
    assert rf._index_position(ascending, 42.5) == pytest.approx(1.5 + 0.5)
    assert math.isnan(rf._index_position(ascending, 60.0))
    assert rf._clipped_position(ascending, 60.0) == 4.0
    descending = np.array([25e3, 20e3, 15e3, 10e3])
    assert rf._index_position(descending, 20e3) == pytest.approx(1.5)
    assert rf._index_position(descending, 12.5e3) == pytest.approx(3.0)


def test_display_helpers():
    assert parameter("stabilizer.diameter").format(0.308) == "308 mm"
    assert parameter("operation.weight_on_bit").format(20000.0) == "20 kN"
    assert parameter("operation.rpm").axis_label() == "rotation speed (rpm)"
    assert column_display("r_max_q50") == ("median r_max", "mm", 1e3)
    assert column_display("p_contact_after_burn_in")[1] == ""
    assert VERDICT_CLASSES["not testable"] == "v-not-testable"
