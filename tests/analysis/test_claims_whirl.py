"""The two open questions of the reproduction, on constructed data with known answers.

1. The 13 rad/s claim read a second time, on the contact whirl speed of the members that enter
   sustained backward whirl: a population built to whirl at -13 rad/s on the wall agrees, one at
   -3 rad/s disagrees, a claims table given no results reads 'not available', and the first
   reading's row stays what it was.
2. A crossing the logistic fit puts outside the swept values is 'outside sweep', without a number,
   and every claim on it is 'not testable'; a crossing inside stays 'ok'; a bootstrap bound out of
   all proportion to the sweep is NaN with a note, never a number like 4.5e307.
"""

import math

import numpy as np
import pandas as pd
import pytest

from pipeline.analysis.reproduction.claims import CLAIMS, claims_table
from pipeline.analysis.reproduction.claims import evaluate as evaluate_test
from pipeline.analysis.reproduction.crossing import BOUND_SPANS, OUTSIDE_SWEEP, crossing, crossings_table
from pipeline.analysis.reproduction.sustained_whirl import sustained_whirl_summary
from pipeline.reference.vocabulary import VERDICTS
from tests.analysis.test_reproduction import members, scenario_table, view_of

FREQUENCIES = (0.2, 1.0, 5.0)


def claim(claim_id):
    return next(c for c in CLAIMS if c.claim_id == claim_id)


def whirl_population(speed, share=0.4, n=200, seed=0, frequencies=FREQUENCIES):
    """Results and scenario table of the air collision-frequency study (bending law): a share of
    the members enters sustained backward whirl and whirls at ``speed`` +- noise on the wall, the
    others whirl forward (contact whirl speed +3 rad/s or none); every member's mean whirl speed
    over the window is -2.7 rad/s or +4 rad/s, what the first reading sees."""
    rng = np.random.default_rng(seed)
    frames, rows = [], []
    for f in frequencies:
        name = f"frequency-air-{f}"
        entered = rng.random(n) < share
        touched = entered | (rng.random(n) < 0.5)
        columns = {"contacted": touched, "contacted_after_burn_in": touched, "backward_whirl": entered,
                   "mean_whirl_speed": np.where(entered, -2.7 + rng.normal(0, 0.1, n), 4.0)}
        columns["contact_whirl_speed"] = np.where(entered, speed + rng.normal(0, 0.3, n),
                                                  np.where(touched, 3.0, np.nan))
        columns["sustained_backward_whirl_time"] = np.where(entered, rng.uniform(2.0, 20.0, n), np.nan)
        frames.append(members(name, n, **columns))
        rows.append({"scenario": name, "group": "frequency", "medium": "air", "parameter":
                     "excitation.collision_frequency", "value": f})
    failed = members(frames[0]["scenario"].iloc[0], 5, status="non_finite", mean_whirl_speed=np.nan)
    # a failed member's numbers must count nowhere
    failed = failed.assign(contact_whirl_speed=40.0, sustained_backward_whirl_time=1.0)
    results = pd.concat([*frames, failed], ignore_index=True)
    return results, scenario_table(rows)


def table_of(results, scenarios, with_results=True):
    view = view_of(results, scenarios)
    return claims_table(view, crossings=None, results=results if with_results else None, t_end=30.0)


def verdict(table, claim_id, law="bending"):
    row = table[(table.claim_id == claim_id) & (table.law == law)].iloc[0]
    return row["measured"], row["verdict"]


# ------------------------------------------------------------------------------ the second reading

def test_the_second_reading_follows_the_first_in_the_claims():
    ids = [c.claim_id for c in CLAIMS]
    assert ids[ids.index("backward_whirl_speed") + 1] == "backward_whirl_speed_sustained"
    assert claim("backward_whirl_speed_sustained").section == claim("backward_whirl_speed").section


def test_sustained_members_at_minus_13_agree_while_the_window_mean_disagrees():
    results, scenarios = whirl_population(-13.0)
    table = table_of(results, scenarios)
    measured, second = verdict(table, "backward_whirl_speed_sustained")
    assert second == "agrees"
    assert "-13.0" in measured and "rad/s" in measured and "f = 1 Hz" in measured
    assert "entered" in measured and "by T" in measured
    # the first reading, on the mean whirl speed over the window (-2.7 rad/s), disagrees
    assert verdict(table, "backward_whirl_speed")[1] == "disagrees"
    # the paper law was not run: nothing to read for it
    assert verdict(table, "backward_whirl_speed_sustained", "paper")[1] == "not testable"


def test_sustained_members_at_minus_3_disagree():
    results, scenarios = whirl_population(-3.0, seed=1)
    measured, second = verdict(table_of(results, scenarios), "backward_whirl_speed_sustained")
    assert second == "disagrees" and "-3.0" in measured


def test_one_point_far_from_13_makes_the_claim_disagree():
    at_13, scenarios = whirl_population(-13.0, frequencies=(0.2, 1.0))
    at_5, extra = whirl_population(-5.0, frequencies=(5.0,), seed=2)
    results = pd.concat([at_13, at_5], ignore_index=True)
    table = table_of(results, pd.concat([scenarios, extra], ignore_index=True))
    assert verdict(table, "backward_whirl_speed_sustained")[1] == "disagrees"


def test_the_first_readings_row_is_unchanged_by_the_second():
    results, scenarios = whirl_population(-13.0)
    with_columns = table_of(results, scenarios)
    no_results = table_of(results, scenarios, with_results=False)
    first = ["backward_whirl_speed" == c for c in with_columns.claim_id]
    others = with_columns.claim_id != "backward_whirl_speed_sustained"
    pd.testing.assert_frame_equal(
        with_columns[others].reset_index(drop=True),
        no_results[no_results.claim_id != "backward_whirl_speed_sustained"].reset_index(drop=True))
    assert sum(first) == 2


def test_a_claims_table_given_no_results_reads_not_available():
    results, scenarios = whirl_population(-13.0)
    table = table_of(results, scenarios, with_results=False)
    measured, second = verdict(table, "backward_whirl_speed_sustained")
    assert second == "not testable"
    assert measured.startswith("not available")


def test_no_member_in_sustained_backward_whirl_is_not_testable():
    results, scenarios = whirl_population(-13.0, share=0.0)
    measured, second = verdict(table_of(results, scenarios), "backward_whirl_speed_sustained")
    assert second == "not testable"
    assert "no member in sustained backward whirl" in measured and "0 of 200 entered" in measured


def test_sustained_summary_fraction_entry_time_and_speed():
    # 10 ok members: entries at 1..6 s, four never; a failed member that must not count
    times = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, np.nan, np.nan, np.nan, np.nan]
    speeds = [-14.0, -13.0, -12.0, -13.5, -12.5, np.nan, 2.0, np.nan, 1.0, 1.0]
    results = pd.concat([members("A", 10, sustained_backward_whirl_time=times, contact_whirl_speed=speeds),
                         members("A", 1, status="penetration", sustained_backward_whirl_time=0.5,
                                 contact_whirl_speed=-40.0)], ignore_index=True)
    row = sustained_whirl_summary(results, ["A", "missing"], t_end=30.0).set_index("scenario").loc["A"]
    assert (row["n_sustained_members"], row["n_sustained_backward_whirl"]) == (10, 6)
    assert row["p_sustained_backward_whirl"] == pytest.approx(0.6)
    assert row["p_sustained_backward_whirl_low"] < 0.6 < row["p_sustained_backward_whirl_high"]
    assert row["sustained_entry_time_q50"] == pytest.approx(5.0)  # the KM curve reaches 0.5 at the 5th entry
    assert row["sustained_entry_time_q50_low"] <= 5.0
    # the entered members with a contact whirl speed: -14, -13, -12, -13.5, -12.5 (the 6th never touched)
    assert row["n_sustained_contact_whirl"] == 5
    assert row["sustained_contact_whirl_speed_q50"] == pytest.approx(-13.0)
    assert row["sustained_contact_whirl_speed_q50_low"] <= -13.0 <= row["sustained_contact_whirl_speed_q50_high"]
    # fewer than half entered: the median entry time lies beyond T
    few = sustained_whirl_summary(results.assign(sustained_backward_whirl_time=[1.0] + [np.nan] * 10), ["A"],
                                  t_end=30.0).iloc[0]
    assert math.isnan(few["sustained_entry_time_q50"]) and few["n_sustained_backward_whirl"] == 1


# ------------------------------------------------------------------------------ crossings outside the sweep

def length_sweep(x50, medium="mud", law="paper", scale=10.0, n=100):
    """A collar-length sweep over 10-30 m with P = 1/(1 + exp(-(L - x50)/scale)), exact counts."""
    rows = []
    for value in np.linspace(10.0, 30.0, 5):
        p = 1.0 / (1.0 + math.exp(-(value - x50) / scale))
        rows.append({"scenario": f"{medium}{value}", "group": "length_sweep", "role": "length_critical",
                     "medium": medium, "law": law, "parameter": "collar.length", "value": value,
                     "p_contact_after_burn_in_successes": round(n * p), "p_contact_after_burn_in_trials": n})
    return pd.DataFrame(rows)


@pytest.mark.parametrize("x50, side", [(8.0, "below"), (33.0, "above")])
def test_a_crossing_outside_the_sweep_has_no_number_and_tests_nothing(x50, side):
    view = pd.concat([length_sweep(x50), length_sweep(20.0, medium="air")], ignore_index=True)
    table = crossings_table(view, bootstrap=100)
    mud = table[table.medium == "mud"].iloc[0]
    assert mud["status"] == OUTSIDE_SWEEP
    assert math.isnan(mud["estimate"]) and math.isnan(mud["low"]) and math.isnan(mud["high"])
    assert side in mud["note"] and "extrapolation" in mud["note"]
    air = table[table.medium == "air"].iloc[0]
    assert air["status"] == "ok" and 10.0 <= air["estimate"] <= 30.0
    for claim_id in ("length_critical_mud", "length_mud_above_air"):
        measured, result = evaluate_test(claim(claim_id).test, pd.DataFrame(), table, "paper")
        assert result == "not testable", (claim_id, measured)
        assert "no crossing within the sweep" in measured and "nan" not in measured
    assert evaluate_test(claim("length_critical_air").test, pd.DataFrame(), table, "paper")[1] in VERDICTS


def test_a_crossing_inside_the_sweep_stays_ok_and_testable():
    table = crossings_table(length_sweep(23.0), bootstrap=100)
    mud = table.iloc[0]
    assert mud["status"] == "ok" and mud["note"] == ""
    assert mud["low"] <= 23.0 <= mud["high"] and abs(mud["estimate"] - 23.0) < 1.0
    measured, result = evaluate_test(claim("length_critical_mud").test, pd.DataFrame(), table, "paper")
    assert result == "agrees" and "23.3" in measured  # the paper's 23.3 m lies in the interval
    far = crossings_table(length_sweep(15.0), bootstrap=100)
    assert far.iloc[0]["status"] == "ok"
    assert evaluate_test(claim("length_critical_mud").test, pd.DataFrame(), far, "paper")[1] == "disagrees"


@pytest.mark.parametrize("seed", range(4))
def test_degenerate_bootstrap_bounds_are_nan_with_a_note(seed):
    # a nearly flat series: refits with a slope near 0 send the crossing far away
    view = pd.DataFrame({"value": [10.0, 20.0, 30.0], "p_contact_after_burn_in_successes": [49, 50, 51],
                         "p_contact_after_burn_in_trials": [100] * 3})
    result = crossing(view, bootstrap=200, seed=seed)
    assert result["status"] == "non-monotone" and 10.0 <= result["estimate"] <= 30.0
    span = 20.0
    for bound in (result["low"], result["high"]):
        assert math.isnan(bound) or 10.0 - BOUND_SPANS * span <= bound <= 30.0 + BOUND_SPANS * span
    assert math.isnan(result["low"]) or math.isnan(result["high"])
    assert "reported as NaN" in result["note"]


def test_an_unbounded_side_reads_as_unbounded_in_the_claims():
    table = pd.DataFrame([
        {"role": "length_critical", "medium": "air", "law": "bending", "parameter": "collar.length", "estimate": 22.0,
         "low": 21.7, "high": 22.4, "status": "ok", "paper_value": 22.2, "note": ""},
        {"role": "length_critical", "medium": "mud", "law": "bending", "parameter": "collar.length", "estimate": 28.0,
         "low": 26.0, "high": np.nan, "status": "ok", "paper_value": 23.3, "note": "bootstrap bound(s) high ..."},
    ])
    measured, result = evaluate_test(claim("length_mud_above_air").test, pd.DataFrame(), table, "bending")
    assert result == "agrees"  # mud's [26, unbounded) lies above air's [21.7, 22.4]
    assert "unbounded" in measured and "nan" not in measured
    # a critical value is not tested against a half-open interval
    assert evaluate_test(claim("length_critical_mud").test, pd.DataFrame(), table, "bending")[1] == "not testable"
