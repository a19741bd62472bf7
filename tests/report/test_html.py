"""The HTML report: self-contained, every figure a PNG data: URI, the contract's cases in words.

The inputs are small synthetic tables that satisfy the report's contract (two scenarios, a
sensitivity table with one constant quantity, one failed member), not simulation output.
"""

from __future__ import annotations

import base64
import re
from html.parser import HTMLParser

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from pipeline.report import html as report_html
from pipeline.report.html import format_probability, render_report, select_trajectories

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SCENARIOS = ("air", "mud")
EVENTS = ("contact", "contact_after_burn_in", "backward_whirl", "backward_whirl_in_contact", "rolling")
QUANTITIES = ("r_max", "v_max", "contact_time_fraction", "mean_whirl_speed", "x_max", "y_max")
PARAMETERS = ("operation.rpm", "collar.length", "operation.weight_on_bit")
C0 = 0.0413


# ------------------------------------------------------------------------------------------
# synthetic inputs
def _study() -> dict:
    return {
        "name": "synthetic-test",
        "seed": 20240611,
        "simulation": {"t_end": 60.0, "dt": 1e-4, "burn_in": 20.0},
        "scenarios": {"air": {"medium": "air"}, "mud": {"medium": "mud"}},
        "sensitivity": {"n_base": 16, "replicates": 4, "parameters": list(PARAMETERS)},
        "derived_collar_clearance": C0,
    }


def _results(n: int = 30) -> pd.DataFrame:
    rng = np.random.default_rng(7)
    rows = []
    for scenario in SCENARIOS:
        air = scenario == "air"
        for replicate in range(n):
            r_max = rng.normal(0.045 if air else 0.030, 0.004)
            whirl = rng.normal(-6.0 if air else 4.5, 3.0)
            rows.append({
                "scenario": scenario, "kind": "scenario", "replicate": replicate, "status": "ok",
                "r_max": r_max, "x_max": 0.95 * r_max, "y_max": 0.97 * r_max, "v_max": rng.uniform(0.05, 0.6),
                "contact_time_fraction": max(0.0, rng.normal(0.2 if air else 0.0, 0.1)),
                "mean_whirl_speed": whirl, "contacted": r_max > C0, "backward_whirl": whirl < 0,
            })
    # the sensitivity design's members (reported under scenario 'sensitivity', not drawn per scenario)
    for sample_index in range(8):
        for replicate in range(2):
            r_max = rng.uniform(0.02, 0.05)
            rows.append({
                "scenario": "sensitivity", "kind": "sensitivity", "sample_index": sample_index,
                "replicate": replicate, "status": "ok", "r_max": r_max, "x_max": r_max, "y_max": r_max,
                "v_max": 0.2, "contact_time_fraction": 0.0, "mean_whirl_speed": 3.0,
                "contacted": r_max > C0, "backward_whirl": False,
            })
    frame = pd.DataFrame(rows)
    frame["sample_index"] = frame["sample_index"].fillna(-1).astype(int)
    # one failed member in mud: diverged, its quantities are NaN
    failed = (frame["scenario"] == "mud") & (frame["replicate"] == 17)
    frame.loc[failed, "status"] = "non_finite"
    frame.loc[failed, ["r_max", "x_max", "y_max", "v_max", "contact_time_fraction", "mean_whirl_speed"]] = np.nan
    return frame


def _trajectories() -> pd.DataFrame:
    parts = []
    t = np.linspace(0.0, 6.0, 400)
    for realization, (scenario, replicate, amplitude) in enumerate(
            [("air", 0, 0.042), ("air", 1, 0.040), ("mud", 0, 0.015)]):
        omega = -13.0 if scenario == "air" else 4.7
        x, y = amplitude * np.sin(omega * t), amplitude * np.cos(omega * t)
        vx, vy = amplitude * omega * np.cos(omega * t), -amplitude * omega * np.sin(omega * t)
        parts.append(pd.DataFrame({
            "realization": realization, "scenario": scenario, "replicate": replicate, "t": t,
            "x": x, "y": y, "vx": vx, "vy": vy, "r": np.hypot(x, y), "theta": omega * t,
            "whirl_speed": np.full_like(t, omega), "phi": np.pi * ((np.floor(t) * 0.37) % 1.0),
        }))
    return pd.concat(parts, ignore_index=True)


def _probabilities() -> pd.DataFrame:
    known = {("air", "contact_after_burn_in"): (0.15, 0.07, 0.29)}
    rows = []
    for scenario in SCENARIOS:
        n_failed = 1 if scenario == "mud" else 0
        trials = 30 - n_failed
        for i, event in enumerate(EVENTS):
            estimate, low, high = known.get((scenario, event), (0.05 * (i + 1), 0.01 * (i + 1), 0.1 * (i + 2)))
            rows.append({"scenario": scenario, "event": event, "successes": round(estimate * trials),
                         "trials": trials, "estimate": estimate, "ci_low": low, "ci_high": high,
                         "half_width": (high - low) / 2, "meets_target": (high - low) / 2 < 0.1,
                         "n_failed": n_failed})
    return pd.DataFrame(rows)


def _quantiles(results: pd.DataFrame) -> pd.DataFrame:
    rows = []
    ok = results[(results["status"] == "ok") & (results["kind"] == "scenario")]
    for scenario, group in ok.groupby("scenario"):
        for quantity in QUANTITIES:
            values = group[quantity]
            rows.append({"scenario": scenario, "quantity": quantity, "n": len(values), "mean": values.mean(),
                         **{f"q{int(q * 100):02d}": values.quantile(q) for q in (0.05, 0.25, 0.5, 0.75, 0.95)}})
    return pd.DataFrame(rows)


def _sobol() -> pd.DataFrame:
    rows = []
    for quantity, share in (("r_max", 0.31), ("mean_whirl_speed", 0.55), ("contact_time_fraction", np.nan)):
        for k, parameter in enumerate(PARAMETERS):
            constant = quantity == "contact_time_fraction"
            rows.append({"quantity": quantity, "parameter": parameter,
                         "S1": np.nan if constant else 0.5 / (k + 1), "S1_conf": np.nan if constant else 0.05,
                         "ST": np.nan if constant else 0.6 / (k + 1), "ST_conf": np.nan if constant else 0.07,
                         "status": "constant" if constant else "ok", "aleatory_share": share,
                         "n_base": 16, "replicates": 4})
    return pd.DataFrame(rows)


def _convergence_probability() -> pd.DataFrame:
    rows = []
    for k, scenario in enumerate(SCENARIOS):
        for j, event in enumerate(("contact_after_burn_in", "backward_whirl_in_contact")):
            for n in (4, 8, 16, 30):
                half = 0.98 / np.sqrt(n) * (0.5 - 0.1 * k - 0.05 * j)
                rows.append({"scenario": scenario, "event": event, "sample_size": n, "estimate": 0.2,
                             "ci_low": 0.2 - half, "ci_high": 0.2 + half, "half_width": half})
    return pd.DataFrame(rows)


def _convergence_sobol() -> pd.DataFrame:
    rows = []
    for i, quantity in enumerate(("r_max", "mean_whirl_speed")):
        for k, parameter in enumerate(PARAMETERS):
            for n in (4, 8, 16):
                rows.append({"quantity": quantity, "parameter": parameter, "sample_size": n, "ST": 0.3,
                             "ST_conf": (0.4 + 0.1 * k + 0.05 * i) / np.sqrt(n), "S1": 0.2,
                             "S1_conf": 0.3 / np.sqrt(n)})
    return pd.DataFrame(rows)


def _targets() -> pd.DataFrame:
    return pd.DataFrame([
        {"estimate": "P(contact after burn-in | air)", "value": 0.15, "half_width": 0.11, "target": 0.1,
         "meets_target": False, "statement": "P(contact after burn-in) in air is 0.15 [0.07, 0.29]; "
                                             "the interval is wider than the target 0.1."},
        {"estimate": "ST(r_max, operation.rpm)", "value": 0.6, "half_width": 0.07, "target": 0.1,
         "meets_target": True, "statement": "operation.rpm explains most of the variance of r_max."},
    ])


def _failures(results: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for scenario, group in results.groupby("scenario", sort=False):
        ok = int((group["status"] == "ok").sum())
        rows.append({"scenario": scenario, "n": len(group), "ok": ok,
                     "non_finite": int((group["status"] == "non_finite").sum()),
                     "penetration": int((group["status"] == "penetration").sum()),
                     "failed_fraction": 1 - ok / len(group)})
    return pd.DataFrame(rows)


def _inputs(sensitivity: bool = True, failed: bool = True):
    results = _results()
    if not failed:
        results["status"] = "ok"
        results = results.fillna({"r_max": 0.03, "x_max": 0.03, "y_max": 0.03, "v_max": 0.1,
                                  "contact_time_fraction": 0.0, "mean_whirl_speed": 4.0})
    tables = {
        "probabilities": _probabilities(),
        "quantiles": _quantiles(results),
        "convergence_probability": _convergence_probability(),
        "targets": _targets(),
        "failures": _failures(results),
        "run": pd.DataFrame([{"wall_seconds": 73.4, "kernel_seconds": 61.2, "realizations": len(results),
                              "chunks": 4, "workers": 2}]),
    }
    if sensitivity:
        tables["sobol"] = _sobol()
        tables["convergence_sobol"] = _convergence_sobol()
    return _study(), tables, results, _trajectories()


# ------------------------------------------------------------------------------------------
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


def _section(text: str, name: str) -> str:
    start = text.index(f'<section id="{name}">')
    return text[start:text.index("</section>", start)]


def _counting(monkeypatch) -> list:
    """Count the figures the report draws (every one goes through figure_to_data_uri)."""
    calls = []
    original = report_html.figure_to_data_uri

    def counting(fig, *args, **kwargs):
        calls.append(fig)
        return original(fig, *args, **kwargs)

    monkeypatch.setattr(report_html, "figure_to_data_uri", counting)
    return calls


@pytest.fixture
def counted(monkeypatch):
    return _counting(monkeypatch)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """The full report (two scenarios, Sobol with a constant quantity, a failed member, three
    trajectories), its text and the number of figures drawn for it."""
    out = tmp_path_factory.mktemp("report") / "study.html"
    with pytest.MonkeyPatch.context() as monkeypatch:
        calls = _counting(monkeypatch)
        path = render_report(*_inputs(), out)
    return path, path.read_text(encoding="utf-8"), len(calls)


def _one_trajectory(inputs):
    """The inputs with a single recorded realization: the tests that need no more stay fast."""
    study, tables, results, trajectories = inputs
    return study, tables, results, trajectories[trajectories["realization"] == 0]


# ------------------------------------------------------------------------------------------
def test_report_is_written_atomically_and_returns_its_path(rendered):
    path, text, _ = rendered
    assert path.is_file()
    assert text.lstrip().startswith("<!DOCTYPE html>")
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary file left behind


def test_every_image_is_an_embedded_png_and_one_per_figure(rendered):
    _, text, drawn = rendered
    images = [attrs for tag, attrs in _parse(text) if tag == "img"]
    # probabilities, distributions, Sobol, convergence, and the three recorded trajectories
    assert drawn == 7
    assert len(images) == drawn
    for attrs in images:
        src = attrs["src"]
        assert src.startswith("data:image/png;base64,")
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        assert data[:8] == PNG_MAGIC
        assert attrs.get("alt")
    assert plt.get_fignums() == []  # every figure closed after embedding


def test_nothing_is_fetched_from_outside_the_file(rendered):
    _, text, _ = rendered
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


def test_probabilities_are_shown_with_their_wilson_intervals(rendered):
    _, text, _ = rendered
    section = _section(text, "probabilities")
    assert "0.15 [0.07, 0.29]" in section
    assert len(re.findall(r"\d\.\d{2,4} \[\d\.\d{2,4}, \d\.\d{2,4}\]", section)) == len(_probabilities())
    # the summary names the after-burn-in variant for steady behaviour
    summary = _section(text, "summary")
    assert "after-burn-in variant" in summary and "steady" in summary
    assert "76 realizations" in summary and "(air, mud)" in summary


def test_format_probability():
    assert format_probability(0.14, 0.09, 0.21) == "0.14 [0.09, 0.21]"
    assert format_probability(0.0031, 0.0012, 0.0079) == "0.0031 [0.0012, 0.0079]"
    assert format_probability(0.0, 0.0, 0.11) == "0.00 [0.00, 0.11]"
    assert format_probability(float("nan"), 0.0, 1.0) == "\u2013"


def test_constant_quantity_is_reported_in_words(rendered):
    _, text, _ = rendered
    section = _section(text, "sensitivity")
    assert re.search(r"contact_time_fraction did not vary over the design", section)
    assert "aleatory share" in section.lower()
    assert "0.31" in section and "0.55" in section  # the aleatory shares of the drawn quantities


def test_failed_member_appears_in_the_failures_section(rendered):
    _, text, _ = rendered
    section = _section(text, "failures")
    assert "1 of 76 realizations" in section
    members = section[section.index("The failed members"):]
    row = re.search(r"<tr[^>]*><td[^>]*>mud</td>.*?</tr>", members, re.S).group(0)
    assert "non_finite" in row and ">17<" in row


def test_zero_failures_read_as_a_sentence_not_a_table(tmp_path):
    inputs = _one_trajectory(_inputs(failed=False))
    text = render_report(*inputs, tmp_path / "r.html").read_text(encoding="utf-8")
    section = _section(text, "failures")
    assert "All 76 realizations finished with status ok" in section
    assert "<table" not in section


def test_study_without_sensitivity_design_renders(tmp_path, counted):
    study, tables, results, trajectories = _one_trajectory(_inputs(sensitivity=False))
    study.pop("sensitivity")
    path = render_report(study, tables, results, trajectories, tmp_path / "nested" / "r.html")
    text = path.read_text(encoding="utf-8")
    assert "no sensitivity design" in _section(text, "sensitivity")
    images = [attrs for tag, attrs in _parse(text) if tag == "img"]
    # probabilities, distributions, convergence (one panel), one trajectory: no Sobol figure
    assert len(counted) == len(images) == 4
    assert all(a["src"].startswith("data:image/png;base64,") for a in images)
    # an empty sobol table means the same as none
    tables["sobol"] = pd.DataFrame(columns=_sobol().columns)
    text = render_report(study, tables, results, trajectories, tmp_path / "r2.html").read_text(encoding="utf-8")
    assert "no sensitivity design" in _section(text, "sensitivity")


def test_all_constant_sobol_draws_no_bars(tmp_path, counted):
    study, tables, results, trajectories = _one_trajectory(_inputs())
    sobol = tables["sobol"]
    tables["sobol"] = sobol[sobol["quantity"] == "contact_time_fraction"]
    text = render_report(study, tables, results, trajectories, tmp_path / "r.html").read_text(encoding="utf-8")
    assert "contact_time_fraction did not vary" in _section(text, "sensitivity")
    assert "<img" not in _section(text, "sensitivity")
    assert len(counted) == 4


def test_trajectories_one_per_scenario_first_and_at_most_six():
    many = pd.concat([_trajectories().assign(realization=lambda f, k=k: f["realization"] + 10 * k)
                      for k in range(4)], ignore_index=True)
    chosen = select_trajectories(many)
    assert len(chosen) == 6
    scenarios = many.drop_duplicates("realization").set_index("realization")["scenario"]
    assert set(scenarios.loc[chosen[:2]]) == {"air", "mud"}


def test_study_text_is_escaped(tmp_path):
    study, tables, results, trajectories = _one_trajectory(_inputs())
    study["name"] = "<script>alert(1)</script>"
    text = render_report(study, tables, results, trajectories, tmp_path / "r.html").read_text(encoding="utf-8")
    assert "<script>" not in text
    assert not any(tag == "script" for tag, _ in _parse(text))
