"""Scenario statistics against answers computed by hand: Wilson intervals, event counts with
failed members, quantiles, failure counts and the Kaplan-Meier first-contact curve."""

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

from pipeline.analysis import (
    EVENTS,
    failure_counts,
    first_contact_curve,
    scenario_probabilities,
    scenario_quantiles,
    wilson_interval,
)

Z95 = norm.ppf(0.975)


def wilson_closed_form(k: int, n: int, confidence: float) -> tuple[float, float]:
    """(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)."""
    z = norm.ppf(0.5 + confidence / 2)
    p = k / n
    centre = p + z * z / (2 * n)
    spread = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (centre - spread) / (1 + z * z / n), (centre + spread) / (1 + z * z / n)


def test_wilson_7_of_20_known_value():
    low, high = wilson_interval(7, 20, 0.95)
    assert low == pytest.approx(0.1812, abs=1e-4)
    assert high == pytest.approx(0.5671, abs=1e-4)
    ref_low, ref_high = wilson_closed_form(7, 20, 0.95)
    assert low == pytest.approx(ref_low, abs=1e-4)
    assert high == pytest.approx(ref_high, abs=1e-4)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 500), fraction=st.floats(0, 1), confidence=st.sampled_from([0.8, 0.9, 0.95, 0.99]))
def test_wilson_matches_closed_form_and_contains_estimate(n, fraction, confidence):
    k = int(round(fraction * n))
    low, high = wilson_interval(k, n, confidence)
    ref_low, ref_high = wilson_closed_form(k, n, confidence)
    assert low == pytest.approx(ref_low, abs=1e-9)
    assert high == pytest.approx(ref_high, abs=1e-9)
    assert 0.0 <= low <= k / n <= high <= 1.0


def test_wilson_no_trials_and_bad_counts():
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError):
        wilson_interval(5, 4)
    with pytest.raises(ValueError):
        wilson_interval(1, 4, confidence=1.5)


def member_rows(scenario, status, contacted, after=None, backward=None, rolling=None, kind="scenario", **extra):
    n = len(status)
    after = contacted if after is None else after
    frame = pd.DataFrame({
        "kind": kind,
        "scenario": scenario if kind == "scenario" else "sensitivity",
        "sample_index": -1 if kind == "scenario" else np.arange(n),
        "replicate": np.arange(n, dtype=np.int64),
        "status": status,
        "contacted": contacted,
        "contacted_after_burn_in": after,
        "backward_whirl": [False] * n if backward is None else backward,
        "rolling": [False] * n if rolling is None else rolling,
    })
    for name, values in extra.items():
        frame[name] = values
    return frame


@pytest.fixture
def constructed():
    # Scenario A: 6 ok members, 2 non_finite and 2 penetration; the failed ones carry True
    # everywhere but in the last one's after-burn-in flag (it failed before the window opened),
    # so counting a failure where its outcome is unknown would change every number below.
    ok = ["ok"] * 6
    failed = ["non_finite", "non_finite", "penetration", "penetration"]
    a = member_rows(
        "A", ok + failed,
        contacted=[True, True, True, False, False, False] + [True] * 4,
        after=[True, True, False, False, False, False] + [True] * 3 + [False],
        backward=[True, False, True, False, True, False] + [True] * 4,
        rolling=[True, False, False, False, False, False] + [True] * 4,
        r_max=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0] + [1e6] * 4,
        mean_whirl_speed=[-1.0, 0.5, -2.0, 1.0, 3.0, 2.0] + [np.nan] * 4,
        first_contact_time=np.nan,
    )
    # Scenario B: 400 ok members, none touches.
    b = member_rows("B", ["ok"] * 400, contacted=[False] * 400,
                    r_max=np.linspace(0.0, 1.0, 400), mean_whirl_speed=np.linspace(-1, 1, 400),
                    first_contact_time=np.nan)
    # Sensitivity rows must not enter any scenario probability.
    s = member_rows(None, ["ok"] * 5 + ["penetration"], contacted=[True] * 6, kind="sensitivity",
                    r_max=9.0, mean_whirl_speed=9.0, first_contact_time=0.1)
    return pd.concat([a, b, s], ignore_index=True)


def test_scenario_probabilities_count_penetration_failures_as_contacts(constructed):
    """ok members count everywhere; a penetration failure counts as a contact in every window
    that holds its failing state (its flag is true there) and nowhere else; a non-finite
    failure never counts."""
    table = scenario_probabilities(constructed, confidence=0.95, target_half_width=0.05)
    assert list(table.columns) == ["scenario", "event", "successes", "trials", "estimate", "ci_low", "ci_high",
                                   "half_width", "meets_target", "n_failed", "failures_counted"]
    assert set(table.scenario) == {"A", "B"}
    assert len(table) == 2 * len(EVENTS)
    a = table[table.scenario == "A"].set_index("event")
    # event: (successes, trials): 3 ok contacts + 2 penetrations of 6 + 2; after burn-in 2 ok + 1
    # penetration of 6 + 1 (the other failed before the window); the rest: ok members only
    expected = {"contact": (5, 8), "contact_after_burn_in": (3, 7), "backward_whirl": (3, 6),
                "backward_whirl_in_contact": (1, 6), "rolling": (1, 6)}
    for event, (successes, trials) in expected.items():
        row = a.loc[event]
        assert (row.successes, row.trials) == (successes, trials), event
        assert row.n_failed == 4
        assert row.failures_counted == trials - 6
        assert row.estimate == pytest.approx(successes / trials)
        low, high = wilson_closed_form(successes, trials, 0.95)
        assert row.ci_low == pytest.approx(low, abs=1e-9)
        assert row.ci_high == pytest.approx(high, abs=1e-9)
        assert row.half_width == pytest.approx((high - low) / 2)
        assert not row.meets_target  # six members cannot give +-0.05
    b = table[(table.scenario == "B") & (table.event == "contact")].iloc[0]
    assert (b.successes, b.trials, b.n_failed, b.estimate) == (0, 400, 0, 0.0)
    # 0 of 400: the Wilson interval is [0, z^2 / (n + z^2)], half of it below 0.05
    assert b.ci_high == pytest.approx(Z95**2 / (400 + Z95**2), rel=1e-9)
    assert b.meets_target


def test_target_is_a_threshold_on_the_half_width(constructed):
    loose = scenario_probabilities(constructed, target_half_width=0.5)
    assert loose[loose.scenario == "A"].meets_target.all()
    strict = scenario_probabilities(constructed, target_half_width=1e-4)
    assert not strict.meets_target.any()


def test_categorical_status_and_scenario_columns(constructed):
    categorical = constructed.copy()
    categorical["status"] = pd.Categorical(categorical.status, categories=["ok", "non_finite", "penetration"])
    categorical["scenario"] = pd.Categorical(categorical.scenario)
    pd.testing.assert_frame_equal(scenario_probabilities(categorical), scenario_probabilities(constructed))


def test_failure_counts(constructed):
    table = failure_counts(constructed).set_index("scenario")
    assert list(table.reset_index().columns) == ["scenario", "n", "ok", "non_finite", "penetration",
                                                 "failed_fraction"]
    assert table.loc["A"].tolist() == [10, 6, 2, 2, 0.4]
    assert table.loc["B"].tolist() == [400, 400, 0, 0, 0.0]
    assert table.loc["sensitivity"].tolist() == [6, 5, 0, 1, pytest.approx(1 / 6)]


def test_scenario_quantiles_over_ok_members(constructed):
    table = scenario_quantiles(constructed, quantities=("r_max", "mean_whirl_speed", "first_contact_time"))
    assert list(table.columns) == ["scenario", "quantity", "n", "mean", "q05", "q25", "q50", "q75", "q95",
                                   "n_failed"]
    a = table[table.scenario == "A"].set_index("quantity")
    # r_max of the six ok members is 1..6: median 3.5, mean 3.5; the failed 1e6 must not show
    assert a.loc["r_max", "n"] == 6
    assert a.loc["r_max", "mean"] == pytest.approx(3.5)
    assert a.loc["r_max", "q50"] == pytest.approx(3.5)
    assert a.loc["r_max", "q95"] < 6.0 + 1e-12
    assert a.loc["r_max", "q25"] == pytest.approx(2.25)  # linear interpolation: 1 + 0.25 * 5
    assert a.loc["mean_whirl_speed", "mean"] == pytest.approx(3.5 / 6)
    assert a.loc["r_max", "n_failed"] == 4
    # never touched: no finite value, NaN statistics and no crash
    assert a.loc["first_contact_time", "n"] == 0
    assert np.isnan(a.loc["first_contact_time", ["mean", "q05", "q95"]].astype(float)).all()


def km_members(times, statuses=None):
    n = len(times)
    return pd.DataFrame({"kind": "scenario", "scenario": "S", "sample_index": -1, "replicate": np.arange(n),
                         "status": statuses or ["ok"] * n, "first_contact_time": times})


def test_first_contact_curve_against_hand_kaplan_meier():
    # Four members touch (1, 2, 2, 5 s), two never do (censored at t_end = 10 s), and a
    # penetration member that "touched" at 0.5 s must be left out.
    frame = km_members([1.0, 2.0, 2.0, 5.0, np.nan, np.nan, 0.5], ["ok"] * 6 + ["penetration"])
    curve = first_contact_curve(frame, t_end=10.0, scenario="S", confidence=0.95)
    assert curve.t.tolist() == [0.0, 1.0, 2.0, 5.0, 10.0]
    # Kaplan-Meier by hand: S(1) = 5/6, S(2) = 5/6 * 3/5, S(5) = 1/2 * 2/3
    survival = np.array([1.0, 5 / 6, 1 / 2, 1 / 3, 1 / 3])
    np.testing.assert_allclose(curve.probability, 1 - survival, atol=1e-12)
    # Greenwood: Var = S^2 sum d / (n (n - d)), linear interval clipped to [0, 1]
    greenwood_sum = np.cumsum([0.0, 1 / (6 * 5), 2 / (5 * 3), 1 / (3 * 2), 0.0])
    sd = survival * np.sqrt(greenwood_sum)
    np.testing.assert_allclose(curve.ci_low, np.clip(1 - survival - Z95 * sd, 0, 1), atol=1e-9)
    np.testing.assert_allclose(curve.ci_high, np.clip(1 - survival + Z95 * sd, 0, 1), atol=1e-9)
    assert (curve.n_members == 6).all() and (curve.n_failed == 1).all()


def test_first_contact_curve_all_censored():
    frame = km_members([np.nan] * 5 + [12.0])  # one member "touches" after t_end: censored too
    curve = first_contact_curve(frame, t_end=10.0, scenario="S")
    assert curve.t.tolist() == [0.0, 10.0]
    assert (curve.probability == 0.0).all()
    assert (curve.ci_low == 0.0).all()
    assert curve.ci_high.iloc[-1] == pytest.approx(Z95**2 / (6 + Z95**2))
    assert curve.notna().all().all()


def test_first_contact_curve_when_everyone_touches_has_no_nan():
    curve = first_contact_curve(km_members([1.0, 2.0, 3.0, 4.0]), t_end=10.0, scenario="S")
    np.testing.assert_allclose(curve.probability, [0.0, 0.25, 0.5, 0.75, 1.0, 1.0])
    assert curve.notna().all().all()
    assert (np.diff(curve.ci_low) >= 0).all()
    assert curve.ci_high.iloc[-1] == 1.0
    assert (curve.ci_low <= curve.probability).all() and (curve.probability <= curve.ci_high).all()
