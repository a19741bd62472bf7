"""The paper-reproduction sections of the HTML report.

The inputs are small synthetic tables that satisfy the reproduction contract (``points``,
``claims``, ``crossings``, ``envelope``, ``audit`` and the base report's ``first_contact``), not
simulation output: probabilities from logistic curves, Wilson intervals computed here.
"""

from __future__ import annotations

import base64
import math
import re

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from pipeline.report import html as report_html
from pipeline.report import reproduction_figures as rf
from pipeline.report.html import render_report

from .test_html import PNG_MAGIC, _counting, _inputs, _one_trajectory, _parse, _section

LAWS = ("bending", "paper")
EVENTS = ("contact_after_burn_in", "contact", "backward_whirl", "backward_whirl_in_contact")
N = 64
T_END = 60.0
VERDICT_WORDS = ("agrees", "disagrees", "inconclusive", "not testable")
SECTION_IDS = ("repro-claims", "repro-frequency", "repro-stabilizer", "repro-rpm", "repro-wob", "repro-length",
               "repro-sweeps", "repro-regime", "repro-audit")


# ------------------------------------------------------------------------------------------
# synthetic reproduction tables
def _wilson(p: float, n: int, z: float = 1.959964) -> tuple[float, float]:
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _logistic(x: float, centre: float, width: float) -> float:
    return 1.0 / (1.0 + math.exp(-(x - centre) / width))


def _point(scenario, group, medium, law, parameter, value, p_contact, parameter2=None, value2=np.nan,
           dt=1e-4) -> dict:
    """One row of the points table: the probabilities from ``p_contact``, the quantiles of a
    displacement that reaches c_0 as contact becomes likely."""
    successes = round(p_contact * N) / N
    row = {"scenario": scenario, "group": group, "medium": medium, "law": law, "parameter": parameter,
           "value": float(value), "parameter2": parameter2, "value2": float(value2), "dt": dt,
           "seed_name": f"{group}-{medium}", "replicates": N, "n": N, "n_failed": 0}
    probabilities = {"contact_after_burn_in": successes, "contact": min(1.0, successes + 0.1),
                     "backward_whirl": min(1.0, 0.8 * successes + 0.05), "backward_whirl_in_contact": 0.8 * successes}
    for event in EVENTS:
        p = round(probabilities[event] * N) / N
        low, high = _wilson(p, N)
        row.update({f"p_{event}": p, f"p_{event}_low": low, f"p_{event}_high": high})
    r = 0.012 + 0.030 * p_contact + (0.002 if law == "paper" else 0.0)
    for quantity, factor in (("x_max", 0.96), ("y_max", 0.99), ("r_max", 1.0)):
        row.update({f"{quantity}_q05": 0.8 * factor * r, f"{quantity}_q50": factor * r,
                    f"{quantity}_q95": min(0.0425, 1.15 * factor * r)})
    row.update({"v_max_q05": 0.05, "v_max_q50": 0.1 + 0.4 * p_contact, "v_max_q95": 0.6, "v_max_max": 0.8,
                "mean_whirl_speed_q50": 4.7 - 17.0 * p_contact, "backward_whirl_speed_q50": -13.0})
    return row


def _points() -> pd.DataFrame:
    rows = []
    shift = {"bending": 0.0, "paper": -0.1}
    for law in LAWS:
        for medium in ("air", "mud"):
            for f in (0.2, 1.0, 5.0):
                p = (0.3 + 0.1 * math.log(f) if medium == "air" else 0.0) + shift[law] * (medium == "air")
                rows.append(_point(f"freq-{medium}-{f:g}-{law}", "frequency", medium, law,
                                   "excitation.collision_frequency", f, max(0.0, p)))
        for d in (0.306, 0.307, 0.309, 0.310):
            rows.append(_point(f"stab-{d * 1e3:g}-{law}", "stabilizer", "air", law, "stabilizer.diameter", d,
                               _logistic(-d, -0.308, 0.0007)))
        for rpm in (35, 40, 45, 50):
            rows.append(_point(f"rpm-{rpm}-{law}", "rpm", "air", law, "operation.rpm", rpm, _logistic(rpm, 45, 3)))
        for wob in (10e3, 15e3, 20e3, 25e3):
            rows.append(_point(f"wob-{wob / 1e3:g}-{law}", "wob", "air", law, "operation.weight_on_bit", wob,
                               _logistic(wob, 18e3, 3e3)))
        for length in (12.0, 16.5, 21.0, 25.5):
            rows.append(_point(f"length-{length:g}-{law}", "length", "air", law, "collar.length", length,
                               _logistic(length, 20.0, 1.5)))
        for medium, centre in (("air", 50.0), ("mud", 68.0)):
            for rpm in np.linspace(30, 90, 25):
                rows.append(_point(f"rpms-{medium}-{rpm:g}-{law}", "rpm_sweep", medium, law, "operation.rpm", rpm,
                                   _logistic(rpm, centre - 2 * (law == "paper"), 3)))
        for medium, centre in (("air", 22.0), ("mud", 24.0)):
            for length in np.linspace(10, 30, 21):
                rows.append(_point(f"lens-{medium}-{length:g}-{law}", "length_sweep", medium, law, "collar.length",
                                   length, _logistic(length, centre, 1.0)))
        for rpm in range(35, 75, 5):
            for wob in (10e3, 15e3, 20e3, 25e3):
                rows.append(_point(f"regime-{rpm}-{wob / 1e3:g}-{law}", "regime", "air", law, "operation.rpm", rpm,
                                   _logistic(rpm + wob / 2e3, 58, 3), "operation.weight_on_bit", wob))
        for dt in (1e-4, 5e-5, 2.5e-5):
            p = 0.141 if law == "bending" else 0.5 + 2200 * (1e-4 - dt)
            rows.append(_point(f"audit-{law}-{dt:g}", "audit", "air", law, "excitation.collision_frequency", 1.0,
                               p, dt=dt))
    return pd.DataFrame(rows)


def _claims() -> pd.DataFrame:
    claims = [
        ("C1", "3.1.1", "In air the collar contacts the wall at every collision frequency.", ("agrees", "agrees")),
        ("C2", "3.1.2", "In mud the collar never touches the wall.", ("agrees", "disagrees")),
        ("C3", "3.2.1", "The larger the stabilizer diameter, the smaller the lateral vibration.",
         ("agrees", "inconclusive")),
        ("C4", "3.3", "The air displacement reaches the clearance at 50.5 rpm.", ("inconclusive", "disagrees")),
        ("C5", "3.1.1", "The collar first whirls forward, then backward.", ("not testable", "not testable")),
        ("C6", "3.2.4", "The longer the collar, the larger the lateral displacement.", ("disagrees", "agrees")),
    ]
    rows = []
    for claim_id, section, statement, verdicts in claims:
        for law, verdict in zip(LAWS, verdicts):
            rows.append({"claim_id": claim_id, "section": section, "statement": statement, "law": law,
                         "measured": f"measured {claim_id} under {law}: P = 0.42 [0.30, 0.55]", "verdict": verdict})
    return pd.DataFrame(rows)


def _crossings() -> pd.DataFrame:
    rows = []
    for law in LAWS:
        rows.append({"group": "rpm_sweep", "medium": "air", "law": law, "parameter": "operation.rpm",
                     "estimate": 50.2 - 2 * (law == "paper"), "low": 48.9 - 2 * (law == "paper"),
                     "high": 51.6 - 2 * (law == "paper"), "status": "ok",
                     "paper_value": 50.5})
        rows.append({"group": "rpm_sweep", "medium": "mud", "law": law, "parameter": "operation.rpm",
                     "estimate": 68.1, "low": 66.0, "high": 70.3, "status": "ok", "paper_value": 67.5})
        rows.append({"group": "length_sweep", "medium": "air", "law": law, "parameter": "collar.length",
                     "estimate": 21.95, "low": 21.4, "high": 22.5, "status": "ok", "paper_value": 22.2})
        # the paper law in mud never reaches 0.5 on the sweep: the crossing lies above 30 m
        never = law == "paper"
        rows.append({"group": "length_sweep", "medium": "mud", "law": law, "parameter": "collar.length",
                     "estimate": np.nan if never else 24.1, "low": 30.0 if never else 23.8,
                     "high": np.nan if never else 24.6, "status": "never" if never else "ok",
                     "paper_value": 23.3})
    return pd.DataFrame(rows)


def _envelope() -> pd.DataFrame:
    return pd.DataFrame([{"weight_on_bit": wob, "rpm_estimate": 58 - wob / 2e3, "rpm_conservative": 55 - wob / 2e3,
                          "rpm_optimistic": 61 - wob / 2e3, "target": 0.1,
                          "note": "P(contact after burn-in) <= 0.1 at the conservative rpm"}
                         for wob in (10e3, 15e3, 20e3, 25e3)])


def _audit() -> pd.DataFrame:
    """As pipeline.analysis.reproduction.timestep_audit writes it: ``change`` from the value at
    the finest dt of the case, ``converged`` per step (the finest by definition)."""
    rows = []
    dts = (1e-4, 5e-5, 2.5e-5)
    for law in LAWS:
        for case, medium in (("air-f1", "air"), ("mud-f1", "mud")):
            def values(dt):
                return {"p_contact_after_burn_in": 0.141 if law == "bending" else 0.5 + 2200 * (1e-4 - dt),
                        "p_contact": 0.2 if law == "bending" else 0.55 + 2000 * (1e-4 - dt),
                        "r_max_q50": 0.0300 + (0.0 if law == "bending" else 40 * (1e-4 - dt))}
            finest = values(dts[-1])
            for dt in dts:
                for quantity, value in values(dt).items():
                    change = value - finest[quantity]
                    tolerance = 0.02 if quantity.startswith("p_") else 0.01 * finest[quantity]
                    rows.append({"case": case, "law": law, "medium": medium, "dt": dt, "quantity": quantity,
                                 "value": value, "change": change, "converged": bool(abs(change) <= tolerance)})
    return pd.DataFrame(rows)


def _first_contact(points: pd.DataFrame) -> pd.DataFrame:
    parts = []
    for _, row in points[points["group"].isin(["frequency", "rpm"])].iterrows():
        final = row["p_contact"]
        t = np.concatenate([[0.0], np.sort(np.random.default_rng(len(parts)).uniform(0.5, 30.0, 6)), [T_END]])
        p = np.concatenate([[0.0], final * np.arange(1, 7) / 6, [final]])
        parts.append(pd.DataFrame({"scenario": row["scenario"], "t": t, "probability": p,
                                   "ci_low": np.clip(p - 0.1, 0, 1), "ci_high": np.clip(p + 0.1, 0, 1),
                                   "n_members": N, "n_failed": 0}))
    return pd.concat(parts, ignore_index=True)


def _reproduction_inputs(**drop):
    """The base report's inputs (one trajectory) with every reproduction table added."""
    study, tables, results, trajectories = _one_trajectory(_inputs())
    study["simulation"]["t_end"] = T_END
    points = _points()
    tables.update({"points": points, "claims": _claims(), "crossings": _crossings(), "envelope": _envelope(),
                   "audit": _audit(), "first_contact": _first_contact(points)})
    return study, tables, results, trajectories


def _images(text: str) -> list[dict]:
    return [attrs for tag, attrs in _parse(text) if tag == "img"]


def _without_images(text: str) -> str:
    return re.sub(r'src="data:image/png;base64,[^"]*"', 'src="IMG"', text)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduction") / "study.html"
    with pytest.MonkeyPatch.context() as monkeypatch:
        calls = _counting(monkeypatch)
        path = render_report(*_reproduction_inputs(), out)
    return path.read_text(encoding="utf-8"), len(calls)


# ------------------------------------------------------------------------------------------
def test_every_image_is_a_valid_png_and_every_figure_closed(rendered):
    text, drawn = rendered
    images = _images(text)
    # base report with one trajectory: probabilities, distributions, Sobol, convergence, trajectory;
    # reproduction: 5 studies, 2 sweeps, regime map, envelope, time-step audit, horizon
    assert drawn == 5 + 11
    assert len(images) == drawn
    for attrs in images:
        src = attrs["src"]
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1], validate=True)[:8] == PNG_MAGIC
        assert attrs.get("alt")
    assert plt.get_fignums() == []


def test_sections_follow_the_existing_ones_in_order(rendered):
    text, _ = rendered
    positions = [text.index(f'<section id="{name}">') for name in ("trajectories",) + SECTION_IDS]
    assert positions == sorted(positions)
    for name in SECTION_IDS:
        assert f'href="#{name}"' in text
        section = _section(text, name)
        if name != "repro-claims":
            assert "<img" in section, name
    for name in SECTION_IDS[1:]:
        assert "not the paper" in _section(text, name) or "not the outcome of one" in _section(text, name), name


def test_claims_table_puts_the_two_laws_side_by_side_with_every_verdict(rendered):
    text, _ = rendered
    section = _section(text, "repro-claims")
    table = section[section.index('<table class="claims">'):section.index("</table>")]
    header = table[:table.index("</thead>")]
    assert "paper statement" in header and "bending law" in header and "paper law" in header
    assert len(re.findall(r"<tr>", table)) == 1 + 6  # header and one row per claim
    cells = re.findall(r'<td class="verdict-cell (v-[a-z-]+)">(.*?)<br><span class="verdict">(.*?)</span></td>', table)
    assert len(cells) == 12
    assert {word for _, _, word in cells} == set(VERDICT_WORDS)
    for css, measured, word in cells:
        assert css == "v-" + word.replace(" ", "-")
        assert measured.startswith("measured C")
    c2 = re.search(r"<tr><td>C2</td>.*?</tr>", table, re.S).group(0)
    assert c2.index("agrees") < c2.index("disagrees")  # bending column first
    counts = section[section.index("Verdicts per law"):]
    bending = re.search(r"<tr[^>]*><td[^>]*>bending law[^<]*</td>(.*?)</tr>", counts, re.S).group(1)
    assert re.findall(r">(\d+)<", bending) == ["3", "1", "1", "1", "6"]
    paper = re.search(r"<tr[^>]*><td[^>]*>paper law[^<]*</td>(.*?)</tr>", counts, re.S).group(1)
    assert re.findall(r">(\d+)<", paper) == ["2", "2", "1", "1", "6"]


def test_crossings_and_envelope_tables_appear(rendered):
    text, _ = rendered
    sweeps = _section(text, "repro-sweeps")
    assert "50.2 [48.9, 51.6] rpm" in sweeps and "50.5 rpm" in sweeps
    assert "21.95 [21.4, 22.5] m" in sweeps and "23.3 m" in sweeps
    assert "&gt; 30 m (P stays below 0.5)" in sweeps and "never" in sweeps
    # flagged: the paper value outside the interval (paper law, air: 50.5 rpm against [46.9, 49.6];
    # bending law, mud: 23.3 m against [23.8, 24.6]; paper law, mud: the crossing lies above 30 m)
    flagged = re.findall(r'<tr class="miss">.*?</tr>', sweeps, re.S)
    assert len(flagged) == 3
    assert "rotation speed" in flagged[0] and "48.2 [46.9, 49.6] rpm" in flagged[0]
    assert "collar length" in flagged[1] and "24.1 [23.8, 24.6] m" in flagged[1]
    assert "&gt; 30 m" in flagged[2]
    regime = _section(text, "repro-regime")
    assert "Operating envelope" in regime
    envelope = regime[regime.index("Operating envelope"):]
    for wob, rpm in ((10, 53), (15, 50.5), (20, 48), (25, 45.5)):
        assert re.search(rf"<td[^>]*>{wob}</td><td[^>]*>{rpm}</td>", envelope), (wob, rpm)


def test_audit_shows_the_paper_law_not_converging(rendered):
    text, _ = rendered
    section = _section(text, "repro-audit")
    assert "MODEL.md section 4" in section and "confirms" in section
    assert '<p class="note good">bending law (k = K_b): 6 of 6 quantities converged' in section
    assert '<p class="note bad">paper law (eq. 13): 0 of 6 quantities converged' in section
    assert "dt = 0.0001 s" in section and "dt = 2.5e-05 s" in section
    # paper law, P(contact after burn-in): 0.500 at dt, 0.165 below the finest value, outside the tolerance
    assert "0.500 (-0.165) \u2717" in section and "0.610 (-0.055) \u2717" in section
    assert "0.665</td>" in section  # the finest step: the reference, no change shown
    horizon = section[section.index("<h3>Horizon</h3>"):]
    assert "<img" in horizon
    assert "paper, air, f = 0.2 Hz" in horizon and "bending, air, f = 5 Hz" in horizon
    assert "mud, f" not in horizon  # the representative scenarios are the air ones


def test_report_without_reproduction_tables_is_unchanged(tmp_path):
    study, tables, results, trajectories = _one_trajectory(_inputs())
    plain = render_report(study, tables, results, trajectories, tmp_path / "a.html").read_text(encoding="utf-8")
    assert "repro-" not in plain and "verdict" not in plain
    assert len(_images(plain)) == 5
    # first_contact belongs to the base contract: alone it adds nothing; an empty points table neither
    tables = dict(tables, first_contact=_first_contact(_points()), points=_points().iloc[0:0])
    same = render_report(study, tables, results, trajectories, tmp_path / "b.html").read_text(encoding="utf-8")
    # the distribution figure's jitter is not seeded: compare the page around the images
    assert _without_images(same) == _without_images(plain)


def test_missing_regime_and_audit_rows_are_skipped_with_a_sentence(tmp_path):
    study, tables, results, trajectories = _one_trajectory(_inputs())
    points = _points()
    tables = dict(tables, points=points[points["group"] == "frequency"], claims=_claims())
    with pytest.MonkeyPatch.context() as monkeypatch:
        calls = _counting(monkeypatch)
        text = render_report(study, tables, results, trajectories, tmp_path / "r.html").read_text(encoding="utf-8")
    assert len(calls) == len(_images(text)) == 5 + 1  # the frequency study only; no first_contact table
    assert "no regime grid" in _section(text, "repro-regime")
    assert "No envelope table" in _section(text, "repro-regime")
    audit = _section(text, "repro-audit")
    assert "no time-step audit" in audit and "horizon check is skipped" in audit
    assert "no rows of group &#8216;stabilizer&#8217;" in _section(text, "repro-stabilizer")
    assert "no rpm or length sweep" in _section(text, "repro-sweeps")
    assert "No crossings table" in _section(text, "repro-sweeps")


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
    assert rf.format_parameter_value("stabilizer.diameter", 0.308) == "308 mm"
    assert rf.format_parameter_value("operation.weight_on_bit", 20000.0) == "20 kN"
    assert rf.parameter_axis_label("operation.rpm") == "rotation speed (rpm)"
    assert rf.quantity_display("r_max_q50") == ("median r_max", "mm", 1e3)
    assert rf.quantity_display("p_contact_after_burn_in")[1] == ""
    assert report_html.VERDICT_CLASSES["not testable"] == "v-not-testable"
