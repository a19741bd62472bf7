"""The numbers the README quotes come from the committed outputs: each figure
below is read from the README's own text and compared with ``data/<study>/metrics.json`` (kept in
git, written by ``dvc repro``) at the precision the README prints, so an edit of either that makes
them disagree fails here."""

import json
import re

import pytest
from tests.helpers import REPO

#: The figures moved with their text out of the README into the guides.
RARE = (REPO / "docs" / "guide" / "small-probabilities.md").read_text(encoding="utf-8")
REVIEW = (REPO / "docs" / "guide" / "design-review.md").read_text(encoding="utf-8")


def _metrics(study: str) -> dict:
    return json.loads((REPO / "data" / study / "metrics.json").read_text())


def _agrees(quoted: str, value: float) -> bool:
    """``quoted`` (as printed: 7.80, 6.7e-5, 0.118) is ``value`` rounded to the digits it shows."""
    mantissa = quoted.lower().split("e")[0].lstrip("-")
    digits = len(mantissa.replace(".", "").lstrip("0")) or 1
    return float(quoted) == pytest.approx(float(f"{value:.{digits}g}"), rel=1e-9)


def _row(first_cell: str, text: str) -> list[str]:
    """The cells of the table row in ``text`` whose first cell is ``first_cell``."""
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0] == first_cell:
            return cells
    raise AssertionError(f"no README table row starts with {first_cell!r}")


NUMBER = r"[-+]?\d[\d.]*(?:e[-+]?\d+)?"


@pytest.mark.parametrize("label, scenario", [("D_s = 309 mm", "ds-309"), ("f = 0.2 Hz", "f-0.2"),
                                             ("42 rpm", "rpm-42"), ("40 rpm", "rpm-40")])
def test_the_rare_event_table_is_the_committed_estimate(label, scenario):
    metrics = _metrics("rare-events")
    cells = _row(label, RARE)
    estimate = re.match(NUMBER, cells[1]).group(0)
    assert _agrees(estimate, metrics["P_subset"][scenario]), (label, estimate, metrics["P_subset"][scenario])
    within, repeats = re.findall(NUMBER, cells[2])[:2]
    pooled = within if float(within) >= float(repeats) else repeats  # the c.o.v. is the larger of the two
    assert _agrees(pooled, metrics["cov_subset"][scenario]), (label, pooled, metrics["cov_subset"][scenario])


@pytest.mark.parametrize("label, key", [("paper-bha (baseline)", "paper-bha/operating-point"),
                                        ("stabilizer-309", "stabilizer-309/operating-point")])
def test_the_design_review_rates_are_the_committed_ones(label, key):
    metrics = _metrics("design-review")
    cells = _row(label, REVIEW)
    rate = re.match(NUMBER, cells[1]).group(0)
    assert _agrees(rate, metrics["rate_contact_per_hour"][key]), (label, rate)
    if label == "stabilizer-309":
        ratio = re.match(NUMBER, cells[2]).group(0)
        assert _agrees(ratio, metrics["rate_ratio_contact"]["stabilizer-309_operating-point"]), ratio


def test_the_design_reviews_edges_are_the_committed_ones():
    """Every edge the guide's table quotes is the committed metrics' edge at the digit it prints,
    and the README's two are too."""
    edges = _metrics("design-review")["edge_rpm"]
    for label, candidate in (("paper-bha (baseline)", "paper-bha"), ("stabilizer-309", "stabilizer-309"),
                             ("stabilizer-310", "stabilizer-310"), ("span-19", "span-19")):
        quoted = re.findall(r"(\d+\.\d) \[", _row(label, REVIEW)[4])
        assert len(quoted) == 3, (label, quoted)
        for estimate, wob in zip(quoted, (10000, 20000, 30000)):
            assert _agrees(estimate, edges[f"{candidate}_wob{wob}"]), (label, wob, estimate)
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    for words, key in (("BHA is safe", "paper-bha_wob20000"), ("310 mm stabilizer below", "stabilizer-310_wob20000")):
        estimate = re.search(re.escape(words) + r"[^\d]*(\d+\.\d) rpm|" + re.escape(words) + r" (\d+\.\d)", readme)
        assert estimate is not None, words
        assert _agrees(next(g for g in estimate.groups() if g), edges[key]), (words, estimate.group(0))


def test_the_main_jobs_rate_is_the_committed_one():
    """The README's answer of the main job (the first-contact rate at the BHA file's operating
    point) is the quick study's committed rate at the digits it prints."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    quoted = re.search(r"first touch the wall per hour of drilling\? (" + NUMBER + r") times", readme)
    assert quoted is not None
    assert _agrees(quoted.group(1), _metrics("quick")["rate_contact_per_hour"]["air-f1"]), quoted.group(0)
