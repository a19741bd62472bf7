"""Rates per hour: the kernel's sub-window accumulators agree with its whole-run ones
and change no other number, the rate tables of a constructed process of known hazard recover it,
the design-review pipeline writes the rate tables and the report leads with them, and bad rate
options are refused in one line naming the key. The pipeline cases read the finished tiny review
(``review_finished``) or change a private copy of it (``review_copy``)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.analysis.rates.tables import RATE_COLUMNS, RATE_COLUMN_UNITS, scenario_rates
from pipeline.cli.commands import main
from pipeline.model.params import with_overrides
from pipeline.model.solver import SUB_WINDOW_COLUMNS, RunSettings, simulate_ensemble, sub_window_column
from pipeline.study.sampling import phases_from_seed
from pipeline.study.load import load_study
from tests.conftest import finished_project
from tests.helpers import edit_study, run_stages, write_study
from tests.helpers import refused

REVIEW = "configs/study-tiny-review.yaml"
K = 6


def _ensemble(air, stepping: str, sub_windows: int, members: int = 32, t_end: float = 12.0):
    """A contact-heavy ensemble (55 rpm: most members reach the wall and whirl backward)."""
    params = with_overrides(air, {"operation.rpm": 55.0}, source="test")
    phases = [phases_from_seed(1000 + i, t_end, params.excitation_collision_frequency) for i in range(members)]
    settings = RunSettings(t_end=t_end, dt=1e-4, burn_in=4.0, stepping=stepping, sub_windows=sub_windows)
    return simulate_ensemble(params, phases, settings, threads=1).quantities, settings


def _matrix(frame, name, k=K):
    return np.stack([frame[sub_window_column(j, name)].to_numpy(dtype=float) for j in range(k)], axis=1)


@pytest.mark.parametrize("stepping", ["fixed", "adaptive"])
def test_sub_windows_add_up_to_the_whole_run_and_change_no_other_number(air, stepping):
    """The sub-window accumulators are a partition of the run's: impacts sum to the run's and to
    the window's (the burn-in 4 s is the boundary of sub-window 2), the first contact is the first
    sub-window's first, the time shares average to the run's. And cutting the run into
    sub-windows changes no other column, bit for bit."""
    table, settings = _ensemble(air, stepping, K)
    single, _ = _ensemble(air, stepping, 1)
    others = [c for c in table.columns if not c.startswith("sw")]
    pd.testing.assert_frame_equal(table[others], single[others], check_exact=True)
    assert set(table.columns) - set(others) == {sub_window_column(k, n) for k in range(K) for n in SUB_WINDOW_COLUMNS}

    impacts = _matrix(table, "impacts")
    assert table["impact_count"].sum() > 100  # the case does what it is for
    np.testing.assert_array_equal(impacts.sum(axis=1), table["impact_count"])
    assert settings.sub_window_bounds[2] == pytest.approx(4.0)
    np.testing.assert_array_equal(impacts[:, 2:].sum(axis=1), table["impact_count_after_burn_in"])
    first = _matrix(table, "first_contact_time")
    earliest = np.array([row[np.isfinite(row)][0] if np.isfinite(row).any() else np.nan for row in first])
    np.testing.assert_array_equal(earliest, table["first_contact_time"].to_numpy())
    # every first time lies in its own sub-window
    bounds = settings.sub_window_bounds
    for k in range(K):
        inside = first[:, k][np.isfinite(first[:, k])]
        assert ((inside >= bounds[k] - 1e-12) & (inside <= bounds[k + 1] + 1e-12)).all()
    share = _matrix(table, "contact_share") @ np.diff(bounds) / bounds[-1]
    states = settings.n_steps + 1  # fixed: the last sub-window holds one state more
    np.testing.assert_allclose(share, table["contact_time_fraction"], atol=1e-9 if stepping == "adaptive" else 2 / states)
    # sustained backward whirl: a member is in it in some sub-window exactly when the run has one,
    # detected SUSTAINED_BACKWARD_WHIRL (2 s) or more after its run started
    backward = _matrix(table, "first_backward_whirl_time")
    has = np.isfinite(backward).any(axis=1)
    np.testing.assert_array_equal(has, table["sustained_backward_whirl_time"].notna())
    assert has.sum() >= 4
    detected = np.nanmin(backward[has], axis=1)
    assert (detected - table["sustained_backward_whirl_time"][has] >= 2.0 - 1e-9).all()
    assert ((_matrix(table, "backward_whirl_share") > 0) == np.isfinite(backward)).all()


class _Study:
    """The few study keys :func:`scenario_rates` reads."""

    def __init__(self, burn_in, t_end, sub_windows, exposure=1.0):
        self.simulation = type("S", (), {"t_end": t_end, "dt": 1e-4, "window_start": None if burn_in == "auto" else burn_in,
                                         "stepping": "adaptive", "max_step": 5e-3, "sub_windows": sub_windows})()
        self.operation = type("O", (), {"exposure": exposure})()


def _constructed_members(rate_per_s, t_end, K, n, seed, transient_end=0.0, transient_factor=1.0):
    """Members whose contacts (and backward whirls) form a Poisson process of known intensity:
    ``transient_factor * rate`` before ``transient_end`` (a sub-window boundary), ``rate`` after.
    The first event in sub-window k is b_k + an exponential time, kept if it falls inside."""
    rng = np.random.default_rng(seed)
    bounds = np.arange(K + 1) * t_end / K
    columns = {"status": ["ok"] * n, "failure_time": np.full(n, np.nan), "dt": 1e-4, "stepping": "adaptive"}
    for name in ("first_contact_time", "first_backward_whirl_time"):
        for k in range(K):
            intensity = rate_per_s * (transient_factor if bounds[k] < transient_end else 1.0)
            times = bounds[k] + rng.exponential(1.0 / intensity, n)
            columns[sub_window_column(k, name)] = np.where(times < bounds[k + 1], times, np.nan)
    for k in range(K):
        columns[sub_window_column(k, "impacts")] = rng.poisson(2.0, n)
        columns[sub_window_column(k, "contact_share")] = rng.uniform(0, 0.2, n)
        columns[sub_window_column(k, "backward_whirl_share")] = np.zeros(n)
    return pd.DataFrame(columns)


def test_a_constant_hazard_is_recovered_with_its_exposure_probability():
    """Exponential first contacts at 8 per hour (the issue's 45 rpm figure), 600 s runs: the rate
    interval holds 8/h, P(within 1 h) is 1 - exp(-rate), and auto finds no transient."""
    rate = 8.0 / 3600.0
    rows = _constructed_members(rate, 600.0, 12, 4000, seed=5)
    rates, shares, survival = scenario_rates(_Study("auto", 600.0, 12), rows, 0.95)
    contact = next(r for r in rates if r["event"] == "contact")
    assert contact["stationary"] and contact["burn_in_s"] <= 100.0
    assert contact["ci_low"] <= 8.0 <= contact["ci_high"]
    assert contact["p_exposure"] == pytest.approx(1 - math.exp(-contact["rate_per_hour"]))
    assert contact["p_exposure_low"] <= contact["p_exposure"] <= contact["p_exposure_high"]
    assert contact["mean_time_to_event_hours"] == pytest.approx(1 / contact["rate_per_hour"])
    # the survival curve's fitted line is the rate's exponential
    curve = pd.DataFrame([s for s in survival if s["event"] == "contact"])
    b = contact["burn_in_s"]
    np.testing.assert_allclose(curve["fitted"], np.exp(-contact["rate_per_hour"] * (curve["t"] - b) / 3600.0))
    impact = next(r for r in rates if r["event"] == "impact")
    assert impact["stationary"] and impact["ci_low"] <= 2.0 / 50.0 * 3600.0 <= impact["ci_high"]  # 2 per 50 s


def test_auto_burn_in_skips_a_constructed_transient_and_a_slow_one_is_not_a_number():
    """An onset hazard 5x higher over the first 200 s of 600 s (20/h, then 4/h; a third of the
    members is still free at 200 s): auto starts after it and recovers the late rate to +-15 %.
    A transient to the end of the run: "not stationary by t_end", no rate, the horizon to extend
    to named."""
    rate = 4.0 / 3600.0
    rows = _constructed_members(rate, 600.0, 12, 6000, seed=9, transient_end=200.0, transient_factor=5.0)
    contact = next(r for r in scenario_rates(_Study("auto", 600.0, 12), rows, 0.95)[0] if r["event"] == "contact")
    assert 200.0 <= contact["burn_in_s"] <= 300.0
    assert contact["ci_low"] <= 4.0 <= contact["ci_high"] and contact["ci_high"] / contact["ci_low"] < 1.35
    assert contact["members"] > 1500
    fixed = next(r for r in scenario_rates(_Study(0.0, 600.0, 12), rows, 0.95)[0] if r["event"] == "contact")
    assert not fixed["stationary"] and math.isnan(fixed["rate_per_hour"]) and "1200 s" in fixed["note"]
    rising = _rising_members(600.0, 12, 6000, seed=13)
    row = next(r for r in scenario_rates(_Study("auto", 600.0, 12), rising, 0.95)[0] if r["event"] == "contact")
    assert not row["stationary"] and math.isnan(row["rate_per_hour"]) and "not stationary by t_end" in row["note"]


def _rising_members(t_end, K, n, seed):
    """Contacts of a Poisson process whose intensity grows through the run, lam(t) = a t (4 per
    hour at T, so that most members are still free of contact at the end and every sub-window
    has events): the first event after b_k by inversion, sqrt(b_k^2 + 2 E / a), E exponential."""
    rng = np.random.default_rng(seed)
    a = 4.0 / 3600.0 / t_end
    bounds = np.arange(K + 1) * t_end / K
    columns = {"status": ["ok"] * n, "failure_time": np.full(n, np.nan), "dt": 1e-4, "stepping": "adaptive"}
    for name in ("first_contact_time", "first_backward_whirl_time"):
        for k in range(K):
            times = np.sqrt(bounds[k] ** 2 + 2.0 * rng.exponential(1.0, n) / a)
            columns[sub_window_column(k, name)] = np.where(times < bounds[k + 1], times, np.nan)
    for k in range(K):
        columns[sub_window_column(k, "impacts")] = np.zeros(n, dtype=int)
        columns[sub_window_column(k, "contact_share")] = np.zeros(n)
        columns[sub_window_column(k, "backward_whirl_share")] = np.zeros(n)
    return pd.DataFrame(columns)


def test_the_review_pipeline_writes_rates_and_the_report_leads_with_them(review_finished):
    data = review_finished / "data/tiny-review"
    rates = pd.read_parquet(data / "analysis/rates.parquet")
    assert list(rates.columns) == RATE_COLUMNS and set(RATE_COLUMN_UNITS) == set(RATE_COLUMNS)
    results = pd.concat([pd.read_parquet(p) for p in sorted((data / "results").glob("*.parquet"))])
    simulated = results[results["kind"].isin(["scenario", "envelope"])]["scenario"].unique()
    assert set(rates["scenario"]) == set(simulated)
    assert (rates.groupby("scenario").size() == 3).all()  # contact, backward whirl, impacts
    held = rates[rates["stationary"] & rates["rate_per_hour"].notna()]
    assert len(held) and (held["ci_low"] <= held["rate_per_hour"]).all() and (held["rate_per_hour"] <= held["ci_high"]).all()
    first = held[held["event"] != "impact"]
    np.testing.assert_allclose(first["p_exposure"], -np.expm1(-first["rate_per_hour"] * first["exposure"]))
    # at 55 rpm every collar touches within the 2 s burn-in: no onset is left to time, and
    # P(contact within the exposure) is 1
    contact = rates[(rates["event"] == "contact") & (rates["case"] == "fast")]
    assert (contact["members"] == 0).all() and contact["rate_per_hour"].isna().all()
    assert (contact["p_exposure"] == 1.0).all() and contact["note"].str.contains("before the burn-in").all()
    missing = rates[~rates["stationary"]]
    assert len(missing) and missing["rate_per_hour"].isna().all()
    assert missing["note"].str.contains("not stationary by t_end").all()
    html = (review_finished / "reports/tiny-review.html").read_text()
    assert html.index('id="rates"') < html.index('id="review"') < html.index('id="probabilities"')
    assert "Rates per hour of drilling" in html and "within 1 hour of drilling" in html
    for note in rates.loc[rates["case"] != "envelope", "note"].unique():
        assert note in html  # every reason a rate is missing reaches the reader
    comparison = pd.read_parquet(data / "analysis/rate_comparison.parquet")
    assert set(comparison["verdict"]) <= {"safer", "riskier", "indistinguishable", "unknown"}


@pytest.mark.parametrize("edit, key", [
    (lambda t: t.update(operation={"exposure": 0.0}), "operation.exposure"),
    (lambda t: t.update(operation={"exposure": -1.0}), "operation.exposure"),
    (lambda t: t.update(operation={"exposure": "an hour"}), "operation.exposure"),
    (lambda t: t.update(operation={"exposure": float("nan")}), "operation.exposure"),

    (lambda t: t["simulation"].update(sub_windows=3), "simulation.sub_windows"),
    (lambda t: t["simulation"].update(sub_windows=12.5), "simulation.sub_windows"),
    (lambda t: t["simulation"].update(burn_in="automatic"), "simulation.burn_in"),
])
def test_bad_rate_options_are_refused_in_one_line_naming_the_key(project, capsys, edit, key):
    refused(capsys, ["sample", "--study", write_study(project, name="variant", edit=edit)], "configs/variant.yaml", key)


def test_auto_burn_in_keeps_the_window_at_its_default(project):
    path = write_study(project, name="variant", edit=lambda t: t["simulation"].update(burn_in="auto", t_end=60.0))
    study = load_study(path)
    assert study.simulation.window_start is None and study.simulation.burn_in == "auto"
    assert RunSettings(t_end=60.0, dt=1e-4, burn_in=study.simulation.window_start).burn_in_time == 20.0


def test_run_settings_refuse_bad_sub_window_counts():
    for bad in (0, -1, 2.5, True, 100):
        with pytest.raises(ValueError, match="sub_windows"):
            RunSettings(t_end=1.0, dt=1e-3, sub_windows=bad)
    bounds = RunSettings(t_end=1.0, dt=3e-3, sub_windows=4).sub_window_bounds  # 333 steps: not divisible
    assert bounds[0] == 0.0 and bounds[-1] == pytest.approx(0.999) and np.all(np.diff(bounds) > 0)


# ---- the rpm curve -----------------------------------------------------------------------------
def _critical_speed_rate(rpm: float) -> float:
    """A constructed severity curve per hour with two critical bands, 39-41 and 54-56 rpm, where
    contact is 30x likelier than elsewhere (30/h against 1/h)."""
    return 30.0 if any(abs(rpm - centre) <= 1.5 for centre in (40.0, 55.0)) else 1.0


def _curve_members(lattice, n, seed):
    return {float(rpm): _constructed_members(_critical_speed_rate(rpm) / 3600.0, 600.0, 12, n, seed + i)
            for i, rpm in enumerate(lattice)}


def _rate_of(prefix, level):
    from pipeline.analysis.rates.tables import first_event_rate

    return first_event_rate(_Study("auto", 600.0, 12), prefix.reset_index(drop=True), "contact", level)[0]


def test_the_curve_finds_both_critical_bands_without_assuming_monotonicity():
    """On a 30-60 rpm lattice the constructed curve is above the 5/h target exactly at 39-41 and
    54-56 rpm. Both bands come back, bounded by safe speeds, with the safe intervals between them;
    a bisection would have seen only the ends (30 and 60 rpm, both safe) and called it all safe."""
    from pipeline.analysis.envelope.rate_curve import search_curve
    from tests.helpers import rpm_lattice

    lattice = rpm_lattice(30.0, 60.0, 1.0)
    members = _curve_members(lattice, 256, seed=100)
    curve = search_curve(lattice, members, _rate_of, 5.0, batch=64, max_replicates=256)
    assert curve.done and not curve.requests
    bands = [(b["low"], b["high"]) for b in curve.bands]
    assert bands == [(39.0, 41.0), (54.0, 56.0)], bands
    assert all(b["certain"] for b in curve.bands)
    assert all(not b["open_low"] and not b["open_high"] for b in curve.bands)
    assert [(s["low"], s["high"]) for s in curve.safe] == [(30.0, 38.0), (42.0, 53.0), (57.0, 60.0)]
    table = curve.table()
    assert (table.loc[table["classification"] == "safe", "ci_high"] <= 5.0).all()
    # every true rate lies in its interval at the 95 % level of the whole look sequence: with 31
    # points, at most a few may miss
    truth = np.array([_critical_speed_rate(r) for r in table["rpm"]])
    covered = (table["ci_low"] <= truth) & (truth <= table["ci_high"])
    assert covered.sum() >= 29


def test_the_curve_replays_and_asks_only_where_a_point_is_undecided():
    """With members only for the first look everywhere, the curve asks for a second look only at
    undecided speeds; given more, the points decided at the first look keep their numbers."""
    from pipeline.analysis.envelope.rate_curve import search_curve

    lattice = [36.0, 38.0, 40.0, 50.0]
    full = _curve_members(lattice, 256, seed=200)
    first = {rpm: rows.iloc[:32] for rpm, rows in full.items()}
    # a target of 1.2/h: the 1/h speeds are undecided after 32 members (about 5 events), 30/h is not
    pending = search_curve(lattice, first, _rate_of, 1.2, batch=32, max_replicates=256)
    assert not pending.done and set(pending.requests.values()) == {64}
    decided = {p.rpm: p for p in pending.points}
    assert set(decided) == {40.0} and set(pending.requests) == {36.0, 38.0, 50.0}
    done = search_curve(lattice, full, _rate_of, 1.2, batch=32, max_replicates=256)
    assert done.done
    for point in done.points:
        if point.rpm in decided:
            assert point == decided[point.rpm]
    with pytest.raises(ValueError, match="target"):
        search_curve(lattice, full, _rate_of, 0.0, batch=32, max_replicates=256)


def _rate_envelope(tree):
    tree["envelope"]["target"] = {"event": "contact", "rate_per_hour": 200.0}
    tree["simulation"]["burn_in"] = "auto"


@pytest.mark.slow  # a study of its own (a rate target, burn_in auto) through all four stages
def test_a_rate_envelope_through_the_pipeline_gives_bands_and_the_rpm_figure(tmp_path_factory):
    key = "tiny-review-rate-envelope"
    folder, _ = finished_project(tmp_path_factory, key, "study-tiny-review.yaml", edit=_rate_envelope)
    analysis = folder / "data" / key / "analysis"
    curve = pd.read_parquet(analysis / "envelope_curve.parquet")
    bands = pd.read_parquet(analysis / "envelope_bands.parquet")
    edges = pd.read_parquet(analysis / "envelope_edges.parquet")
    assert not (analysis / "envelope.parquet").exists()  # no bisection: nothing assumes monotonicity
    lattice = np.arange(40.0, 56.0 + 1e-9, 2.0)
    for (candidate, wob), rows in curve.groupby(["candidate", "weight_on_bit"]):
        assert np.array_equal(np.sort(rows["rpm"].to_numpy()), lattice)  # every lattice speed
        mine = bands[(bands["candidate"] == candidate) & (bands["weight_on_bit"] == wob)].sort_values("rpm_from")
        # the ranges and bands tile the lattice end to end, meeting at the edges, kinds alternating
        assert mine["rpm_from"].iloc[0] == lattice[0] and mine["rpm_to"].iloc[-1] == lattice[-1]
        assert np.array_equal(mine["rpm_to"].to_numpy()[:-1], mine["rpm_from"].to_numpy()[1:])
        assert (mine["kind"].to_numpy()[1:] != mine["kind"].to_numpy()[:-1]).all()
        # each meeting point is an edge of the edges table, inside its own interval
        for end in mine.iloc[:-1].itertuples():
            edge = edges[(edges["candidate"] == candidate) & (edges["weight_on_bit"] == wob)
                         & (edges["edge_rpm"] == end.rpm_to)]
            assert len(edge) == 1 and end.to_low <= end.rpm_to <= end.to_high
        safe = rows[(rows["classification"] == "safe") & (rows["basis"] == "interval")]
        assert len(safe) and (safe["ci_high"] <= 200.0).all()
        # a speed not known safe by its interval is never inside a safe range (at most at its edge)
        guessed = rows[rows["basis"] != "interval"]["rpm"]
        in_safe = [r for b in mine[mine["kind"] == "safe"].itertuples() for r in guessed if b.rpm_from <= r < b.rpm_to]
        assert in_safe == []
    html = (folder / "reports" / f"{key}.html").read_text()
    assert 'id="rates-rpm"' in html and "Safe ranges and unsafe bands per candidate" in html


# ---- tried as a hostile user ----------------------------------------------------------------
def test_a_changed_exposure_makes_the_report_refuse_until_analyzed_again(review_copy, capsys):
    """P(within the exposure) is computed by analyze: a report after an edit of
    operation.exposure would show the old hour's probabilities, so it is refused."""
    edit_study(REVIEW, lambda tree: tree.update(operation={"exposure": 8.0}))
    capsys.readouterr()
    assert main(["report", "--study", REVIEW]) != 0
    assert "analysis options" in capsys.readouterr().err
    run_stages(REVIEW, "analyze", "report")
    rates = pd.read_parquet("data/tiny-review/analysis/rates.parquet")
    assert (rates["exposure"] == 8.0).all()
    assert "within 8 hours of drilling" in Path("reports/tiny-review.html").read_text()


def test_changed_sub_windows_refuse_the_old_results(review_copy, capsys):
    """The sub-window bounds decide every rate: results simulated with 12 sub-windows are not
    analyzed as if they had 6 (the design, which records the simulation section, is older)."""
    shutil.rmtree("data/tiny-review/analysis")  # where sample and simulate leave the study
    edit_study(REVIEW, lambda tree: tree["simulation"].update(sub_windows=6))
    capsys.readouterr()
    assert main(["analyze", "--study", REVIEW]) != 0
    assert "bha sample" in capsys.readouterr().err
    assert not Path("data/tiny-review/analysis/rates.parquet").exists()


def test_an_analysis_interrupted_in_the_rates_leaves_no_analysis_to_report(review_copy, monkeypatch, capsys):
    """Interrupted in the rates, over a complete earlier analysis: the report refuses what is
    left, and analyze and report run again to the end."""
    from pipeline.analysis import study_tables

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    with monkeypatch.context() as patched:
        patched.setattr(study_tables, "rate_tables", interrupted)
        assert main(["analyze", "--study", REVIEW]) == 130
    capsys.readouterr()
    assert main(["report", "--study", REVIEW]) != 0
    assert "holds no complete analysis" in capsys.readouterr().err
    run_stages(REVIEW, "analyze", "report")


@pytest.mark.parametrize("target, needle", [
    ({"event": "contact", "rate_per_hour": 0.0}, "positive finite"),
    ({"event": "contact", "rate_per_hour": -1.0}, "positive finite"),
    ({"event": "rolling", "rate_per_hour": 1.0}, "contact or backward_whirl"),
    ({"event": "contact"}, "needs rate_per_hour"),
    ({"event": "contact", "rate_per_hour": 2.0, "window": 40}, "unknown key 'window'"),
    ({"event": "contact", "rate_per_hour": float("nan")}, "positive finite"),
    ({"event": "contact", "rate_per_hour": True}, "positive finite"),
    ("one per hour", "a probability in (0, 1) or a rate"),
    (1.5, "less than 1"),
])
def test_every_wrong_target_says_what_is_wrong(project, capsys, target, needle):
    bad = write_study(project, "study-tiny-review.yaml", name="bad",
                      edit=lambda tree: tree["envelope"].update(target=target))
    refused(capsys, ["sample", "--study", bad], "envelope.target", needle)
