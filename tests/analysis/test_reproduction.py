"""The reproduction analysis on constructed data with known answers: the point summary's counts
and intervals and the scenario view over the study's one probability table, the logistic
crossing of a known population, the operating envelope of a grid built to have a known limit,
the time-step audit of a converged and a non-converged case, and the claims' verdicts on views
built to agree, disagree, overlap or lack the scenarios. Every capability finds its rows by the
role a study gives its sweep (pipeline.reference.paper.Role), never by the sweep's name."""

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

from pipeline.analysis.audit import AUDIT_COLUMNS, timestep_audit
from pipeline.analysis.reproduction.claims import CLAIMS as TABLE_CLAIMS
from pipeline.analysis.reproduction.claims import CLAIMS_COLUMNS, claims_table, combine_verdicts
from pipeline.analysis.reproduction.claims import evaluate as evaluate_test
from pipeline.analysis.reproduction.crossing import CROSSINGS_COLUMNS, crossing, crossings_table
from pipeline.analysis.envelope.table import ENVELOPE_COLUMNS, operating_envelope
from pipeline.analysis.probabilities import scenario_probabilities
from pipeline.analysis.summary import median_interval, point_summary, scenario_view
from pipeline.reference.paper import CLAIMS, Role
from pipeline.reference.vocabulary import VERDICTS

#: The sweep names of configs/reproduction.yaml and the roles they carry.
ROLE_OF = {"frequency": "collision_frequency", "stabilizer": "stabilizer_diameter", "rpm": "rotation_speed",
           "wob": "weight_on_bit", "length": "collar_length", "rpm_sweep": "rpm_critical",
           "length_sweep": "length_critical", "regime": "regime_map", "audit": "time_step_audit"}


def view_of(results, scenarios):
    """The scenario view a study's analysis builds: quantiles beside the one probability table."""
    return scenario_view(point_summary(results, scenarios), scenario_probabilities(results))

Z95 = norm.ppf(0.975)


def wilson_by_hand(k, n):
    p = k / n
    centre = p + Z95 ** 2 / (2 * n)
    spread = Z95 * math.sqrt(p * (1 - p) / n + Z95 ** 2 / (4 * n * n))
    return (centre - spread) / (1 + Z95 ** 2 / n), (centre + spread) / (1 + Z95 ** 2 / n)


def members(scenario, n, **columns):
    """n ok members of one scenario; ``columns`` give per-member values (lists) or constants."""
    frame = pd.DataFrame({
        "scenario": scenario, "kind": "scenario", "status": "ok",
        "contacted": False, "contacted_after_burn_in": False, "backward_whirl": False, "rolling": False,
        "x_max": 0.01, "y_max": 0.01, "r_max": 0.01, "v_max": 0.1, "mean_whirl_speed": 4.0,
        "contact_time_fraction": 0.0, "first_contact_time": np.nan,
    }, index=range(n))
    for name, value in columns.items():
        frame[name] = value
    return frame


def scenario_table(rows):
    base = {"group": "", "role": "", "medium": "air", "law": "bending", "parameter": "", "value": np.nan,
            "parameter2": "", "value2": np.nan, "dt": 1e-4, "seed_name": "", "replicates": 0}
    return pd.DataFrame([{**base, "role": ROLE_OF.get(row.get("group", ""), ""), **row} for row in rows])


# ------------------------------------------------------------------------------ point_summary

def test_point_summary_counts_intervals_and_quantiles():
    r_max = np.linspace(0.010, 0.045, 10)
    contacted_after = [True] * 3 + [False] * 7
    contacted = [True] * 5 + [False] * 5
    backward = [True, True, False, False, True, False, False, False, False, False]
    whirl = [-13.0, -12.0, 5.0, 5.0, -2.0, 4.0, 4.0, 4.0, 4.0, 4.0]
    ok = members("A", 10, r_max=r_max, contacted_after_burn_in=contacted_after, contacted=contacted,
                 backward_whirl=backward, mean_whirl_speed=whirl, v_max=np.arange(1, 11) / 10.0)
    failed = members("A", 2, status=["non_finite", "penetration"], contacted=True, contacted_after_burn_in=True,
                     r_max=1.0, v_max=50.0, mean_whirl_speed=np.nan)
    sensitivity = members("sensitivity", 5, kind="sensitivity", contacted=True)
    results = pd.concat([ok, failed, sensitivity], ignore_index=True)
    scenarios = scenario_table([{"scenario": "A", "group": "frequency", "value": 1.0},
                                {"scenario": "B", "group": "frequency", "value": 5.0}])
    summary = view_of(results, scenarios)

    assert list(summary["scenario"]) == ["A", "B"]
    a = summary.iloc[0]
    assert (a["n"], a["n_failed"]) == (10, 2)
    assert a["group"] == "frequency" and a["value"] == 1.0
    # the penetration failure is a contact (its flags are true), the non-finite one counts nowhere
    assert a["p_contact_after_burn_in"] == pytest.approx(4 / 11)
    assert a["p_contact"] == pytest.approx(6 / 11)
    assert a["p_backward_whirl"] == pytest.approx(0.3)
    assert a["p_backward_whirl_in_contact"] == pytest.approx(0.2)  # members 0 and 1
    for column, k, n in (("p_contact_after_burn_in", 4, 11), ("p_contact", 6, 11), ("p_backward_whirl_in_contact", 2, 10)):
        low, high = wilson_by_hand(k, n)
        assert a[column + "_low"] == pytest.approx(low, abs=1e-9)
        assert a[column + "_high"] == pytest.approx(high, abs=1e-9)
        assert a[column + "_trials"] == n
    # quantiles of the ok members only (the failed member's r_max = 1 m must not enter)
    assert a["r_max_q50"] == pytest.approx(np.median(r_max))
    assert a["r_max_q95"] == pytest.approx(0.010 + 0.95 * 9 * (0.035 / 9))
    assert a["r_max_q05"] == pytest.approx(0.010 + 0.05 * 9 * (0.035 / 9))
    assert a["r_max_q50_low"] <= a["r_max_q50"] <= a["r_max_q50_high"]
    assert a["v_max_max"] == pytest.approx(1.0)
    assert a["backward_whirl_speed_q50"] == pytest.approx(-12.5)  # median of -13, -12
    assert a["n_backward_whirl_in_contact"] == 2
    assert a["mean_whirl_speed_q50"] == pytest.approx(4.0)

    b = summary.iloc[1]
    assert (b["n"], b["n_failed"]) == (0, 0)
    assert math.isnan(b["p_contact"]) and math.isnan(b["r_max_q50"]) and math.isnan(b["backward_whirl_speed_q50"])


def test_point_summary_no_backward_whirl_in_contact_is_nan():
    results = members("A", 6, backward_whirl=True, contacted_after_burn_in=False, mean_whirl_speed=-3.0)
    summary = view_of(results, scenario_table([{"scenario": "A"}]))
    assert summary.loc[0, "p_backward_whirl"] == 1.0
    assert summary.loc[0, "p_backward_whirl_in_contact"] == 0.0
    assert math.isnan(summary.loc[0, "backward_whirl_speed_q50"])


def test_median_interval_order_statistics():
    # n = 100 at 95 %: the classical distribution-free interval is [x_(40), x_(61)]
    median, low, high = median_interval(np.arange(1.0, 101.0))
    assert (median, low, high) == (50.5, 40.0, 61.0)
    assert all(math.isnan(v) for v in median_interval(np.array([])))
    # too few values for 95 %: the sample range
    assert median_interval(np.array([3.0, 1.0, 2.0]))[1:] == (1.0, 3.0)


# ------------------------------------------------------------------------------ crossing

def logistic_population(x50=50.0, scale=3.0, draws=200, seed=1, decreasing=False):
    """Results and summary rows of P = 1/(1 + exp(-(x - x50)/scale)) at 25 points."""
    rng = np.random.default_rng(seed)
    values = np.linspace(26.0, 74.0, 25)
    frames, rows = [], []
    for i, x in enumerate(values):
        p = 1.0 / (1.0 + math.exp(-(x - x50) / scale))
        if decreasing:
            p = 1.0 - p
        outcome = rng.random(draws) < p
        name = f"s{i}"
        frames.append(members(name, draws, contacted_after_burn_in=outcome))
        rows.append({"scenario": name, "group": "rpm_sweep", "parameter": "operation.rpm", "value": x})
    results = pd.concat(frames, ignore_index=True)
    return results, view_of(results, scenario_table(rows))


@pytest.fixture(scope="module")
def population():
    return logistic_population()


def test_crossing_of_known_logistic_population(population):
    results, summary = population
    from_results = crossing(summary, results=results, bootstrap=200, seed=3)
    assert from_results["status"] == "ok"
    assert abs(from_results["estimate"] - 50.0) < 1.5
    assert from_results["low"] <= 50.0 <= from_results["high"]
    assert from_results["high"] - from_results["low"] < 3.0
    # the counts from the summary give the same likelihood, hence the same estimate
    from_counts = crossing(summary, bootstrap=50, seed=3)
    assert from_counts["estimate"] == pytest.approx(from_results["estimate"], abs=1e-4)


def test_crossing_decreasing_series():
    results, summary = logistic_population(x50=40.0, decreasing=True, seed=7)
    result = crossing(summary, bootstrap=100)
    assert result["status"] == "ok"
    assert abs(result["estimate"] - 40.0) < 1.5
    assert result["low"] <= 40.0 <= result["high"]


def test_crossing_at_another_level(population):
    _, summary = population
    # P = 0.2 at x = 50 + 3 log(0.25) = 45.84
    result = crossing(summary, level=0.2, bootstrap=100)
    assert abs(result["estimate"] - (50.0 + 3.0 * math.log(0.25))) < 1.5


def counts_summary(values, k, n):
    return pd.DataFrame({"value": values, "p_contact_after_burn_in_successes": k, "p_contact_after_burn_in_trials": n})


def test_crossing_never_always_flat_and_insufficient():
    values = np.array([35.0, 40.0, 45.0, 50.0])
    never = crossing(counts_summary(values, [0, 2, 5, 10], [100] * 4))
    assert never["status"] == "never"
    assert math.isnan(never["estimate"]) and never["low"] == 50.0
    always = crossing(counts_summary(values, [90, 95, 99, 100], [100] * 4))
    assert always["status"] == "always"
    assert math.isnan(always["estimate"]) and always["high"] == 35.0
    flat = crossing(counts_summary(values, [50, 50, 50, 50], [100] * 4), bootstrap=100)
    assert flat["status"] == "non-monotone"
    single = crossing(counts_summary([45.0], [10], [20]))
    assert single["status"] == "insufficient" and math.isnan(single["estimate"])


def test_crossing_step_between_two_grid_points_is_finite():
    # all 0 up to 45, all 1 from 50: separable; the crossing lies between 45 and 50
    result = crossing(counts_summary([35.0, 40.0, 45.0, 50.0, 55.0], [0, 0, 0, 100, 100], [100] * 5), bootstrap=50)
    assert result["status"] == "ok"
    assert 45.0 < result["estimate"] < 50.0
    assert (result["low"], result["high"]) == (45.0, 50.0)  # the data cannot place it more precisely
    falling = crossing(counts_summary([35.0, 40.0, 45.0], [20, 20, 0], [20] * 3), bootstrap=20)
    assert (falling["low"], falling["high"]) == (40.0, 45.0)


def test_crossings_table_series_and_paper_values():
    values = np.array([40.0, 50.0, 60.0, 70.0])
    rows = []
    for medium, k in (("air", [0, 40, 100, 100]), ("mud", [0, 0, 1, 3])):
        for v, ki in zip(values, k):
            rows.append({"scenario": f"{medium}{v}", "group": "renamed", "role": "rpm_critical", "medium": medium,
                         "law": "bending", "parameter": "operation.rpm", "value": v,
                         "p_contact_after_burn_in_successes": ki, "p_contact_after_burn_in_trials": 100})
    table = crossings_table(pd.DataFrame(rows), bootstrap=50)
    assert list(table.columns) == CROSSINGS_COLUMNS
    assert len(table) == 2  # no length sweep: none reported
    assert set(table["role"]) == {"rpm_critical"} and set(table["group"]) == {"renamed"}
    air = table[table.medium == "air"].iloc[0]
    mud = table[table.medium == "mud"].iloc[0]
    assert air["paper_value"] == 50.5 and mud["paper_value"] == 67.5
    assert air["status"] == "ok" and 40.0 < air["estimate"] < 60.0
    assert mud["status"] == "never" and mud["low"] == 70.0
    assert air["parameter"] == "operation.rpm"


# ------------------------------------------------------------------------------ operating_envelope

def regime_grid(swap=False):
    rpm = [30.0, 40.0, 50.0, 60.0]
    # wob -> (estimate, low, high) per rpm
    grid = {
        10000.0: ([0.01, 0.05, 0.08, 0.30], [0.00, 0.02, 0.05, 0.20], [0.04, 0.09, 0.15, 0.40]),
        20000.0: ([0.02, 0.20, 0.05, 0.05], [0.00, 0.12, 0.01, 0.01], [0.08, 0.30, 0.09, 0.09]),
        30000.0: ([0.50, 0.60, 0.70, 0.80], [0.40, 0.50, 0.60, 0.70], [0.60, 0.70, 0.80, 0.90]),
        5000.0: ([0.00, 0.00, 0.01, 0.02], [0.00, 0.00, 0.00, 0.00], [0.03, 0.03, 0.05, 0.07]),
    }
    rows = []
    for wob, (p, low, high) in grid.items():
        for i, speed in enumerate(rpm):
            row = {"group": "regime", "parameter": "operation.rpm", "value": speed,
                   "parameter2": "operation.weight_on_bit", "value2": wob, "p_contact_after_burn_in": p[i],
                   "p_contact_after_burn_in_low": low[i], "p_contact_after_burn_in_high": high[i]}
            if swap:
                row.update(parameter="operation.weight_on_bit", value=wob, parameter2="operation.rpm", value2=speed)
            rows.append(row)
    return pd.DataFrame(rows).sample(frac=1.0, random_state=0)  # order must not matter


@pytest.mark.parametrize("swap", [False, True])
def test_operating_envelope_known_limits(swap):
    envelope = operating_envelope(regime_grid(swap), target=0.1)
    assert list(envelope.columns) == ENVELOPE_COLUMNS
    assert list(envelope["weight_on_bit"]) == [5000.0, 10000.0, 20000.0, 30000.0]
    rows = envelope.set_index("weight_on_bit")
    assert (rows.loc[10000.0, "rpm_estimate"], rows.loc[10000.0, "rpm_conservative"],
            rows.loc[10000.0, "rpm_optimistic"]) == (50.0, 40.0, 50.0)
    # 60 rpm meets the target at 20 kN but 40 rpm does not: the limit stops below 40
    assert (rows.loc[20000.0, "rpm_estimate"], rows.loc[20000.0, "rpm_conservative"],
            rows.loc[20000.0, "rpm_optimistic"]) == (30.0, 30.0, 30.0)
    # nothing meets the target at 30 kN
    assert rows.loc[30000.0, ["rpm_estimate", "rpm_conservative", "rpm_optimistic"]].isna().all()
    assert "lowest rpm" in rows.loc[30000.0, "note"]
    # every rpm meets it at 5 kN: the limit is the top of the grid, and the note says so
    assert rows.loc[5000.0, "rpm_estimate"] == 60.0 and rows.loc[5000.0, "rpm_conservative"] == 60.0
    assert "every rpm" in rows.loc[5000.0, "note"]
    assert (envelope["target"] == 0.1).all()
    limits = rows.loc[10000.0, ["rpm_conservative", "rpm_estimate", "rpm_optimistic"]].tolist()
    assert limits == sorted(limits)


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_operating_envelope_bounds_are_ordered(data):
    # whenever low <= p <= high at every point, conservative <= estimate <= optimistic (NaN as -inf)
    rows = []
    for wob in (10000.0, 20000.0):
        for speed in (30.0, 40.0, 50.0, 60.0, 70.0):
            p = data.draw(st.floats(0.0, 1.0))
            low = data.draw(st.floats(0.0, p))
            high = data.draw(st.floats(p, 1.0))
            rows.append({"parameter": "operation.rpm", "value": speed, "parameter2": "operation.weight_on_bit",
                         "value2": wob, "p_contact_after_burn_in": p, "p_contact_after_burn_in_low": low,
                         "p_contact_after_burn_in_high": high})
    target = data.draw(st.floats(0.0, 1.0))
    envelope = operating_envelope(pd.DataFrame(rows), target=target).fillna(-np.inf)
    assert (envelope["rpm_conservative"] <= envelope["rpm_estimate"]).all()
    assert (envelope["rpm_estimate"] <= envelope["rpm_optimistic"]).all()
    grid = pd.DataFrame(rows)
    for _, row in envelope.iterrows():  # the limit itself and every rpm below it meet the target
        points = grid[grid.value2 == row["weight_on_bit"]]
        if np.isfinite(row["rpm_estimate"]):
            assert (points[points.value <= row["rpm_estimate"]]["p_contact_after_burn_in"] <= target).all()


def test_operating_envelope_rejects_two_series_on_one_grid():
    grid = regime_grid()
    with pytest.raises(ValueError, match="twice"):
        operating_envelope(pd.concat([grid, grid]))


# ------------------------------------------------------------------------------ timestep_audit

def audit_row(case, law, dt, p_after, p_contact, r_max, v_max, whirl, half_width=0.05):
    row = {"scenario": f"{case}-{dt}", "role": "time_step_audit", "medium": "air", "law": law, "dt": dt, "seed_name": case,
           "r_max_q50": r_max, "v_max_q50": v_max, "mean_whirl_speed_q50": whirl}
    for event, p in (("contact_after_burn_in", p_after), ("contact", p_contact), ("backward_whirl", 0.1),
                     ("backward_whirl_in_contact", 0.1)):
        row[f"p_{event}"] = p
        row[f"p_{event}_low"] = max(p - half_width, 0.0)
        row[f"p_{event}_high"] = min(p + half_width, 1.0)
    return row


def test_timestep_audit_converged_and_not():
    rows = [
        # converged: probabilities within the half-width, medians within 1 %
        audit_row("conv", "bending", 4e-4, 0.33, 0.52, 0.0402, 0.503, 4.02),
        audit_row("conv", "bending", 1e-4, 0.30, 0.50, 0.0400, 0.500, 4.00),
        audit_row("conv", "bending", 2e-4, 0.31, 0.51, 0.0401, 0.501, 4.01),
        # not converged: P(contact) moves by 0.30 and 0.15, v_max by 25 % and 12.5 %
        audit_row("div", "paper", 4e-4, 0.30, 0.60, 0.0400, 0.50, 4.0, half_width=0.04),
        audit_row("div", "paper", 2e-4, 0.30, 0.45, 0.0400, 0.45, 4.0, half_width=0.04),
        audit_row("div", "paper", 1e-4, 0.30, 0.30, 0.0400, 0.40, 4.0, half_width=0.04),
        # not an audit row: ignored
        {**audit_row("x", "bending", 1e-4, 0.9, 0.9, 0.1, 0.1, 1.0), "role": "collision_frequency"},
    ]
    audit = timestep_audit(pd.DataFrame(rows))
    assert list(audit.columns) == AUDIT_COLUMNS
    assert set(audit["case"]) == {"conv", "div"}
    assert len(audit) == 2 * 3 * 7
    for case in ("conv", "div"):
        dts = audit[audit.case == case].drop_duplicates("dt")["dt"].tolist()
        assert dts == [4e-4, 2e-4, 1e-4]
    conv = audit[audit.case == "conv"]
    assert conv["converged"].all()
    finest = conv[conv.dt == 1e-4]
    assert (finest["change"] == 0.0).all()
    div = audit[audit.case == "div"].set_index(["dt", "quantity"])
    assert div.loc[(4e-4, "p_contact"), "change"] == pytest.approx(0.30)
    assert not div.loc[(4e-4, "p_contact"), "converged"]
    assert not div.loc[(2e-4, "p_contact"), "converged"]
    assert not div.loc[(4e-4, "v_max_q50"), "converged"]
    assert div.loc[(4e-4, "v_max_q50"), "change"] == pytest.approx(0.10)
    assert div.loc[(4e-4, "p_contact_after_burn_in"), "converged"]
    assert div.loc[(4e-4, "r_max_q50"), "converged"]
    assert (div.xs("p_contact", level="quantity")["value"].tolist() == [0.60, 0.45, 0.30])


def test_timestep_audit_tolerance_is_the_larger_of_002_and_half_width():
    # change 0.03 with half-width 0.05: converged; change 0.03 with half-width 0.01: not
    wide = timestep_audit(pd.DataFrame([audit_row("w", "bending", 2e-4, 0.33, 0.5, 0.04, 0.5, 4.0),
                                        audit_row("w", "bending", 1e-4, 0.30, 0.5, 0.04, 0.5, 4.0)]))
    narrow = timestep_audit(pd.DataFrame([audit_row("n", "bending", 2e-4, 0.33, 0.5, 0.04, 0.5, 4.0, half_width=0.01),
                                          audit_row("n", "bending", 1e-4, 0.30, 0.5, 0.04, 0.5, 4.0, half_width=0.01)]))
    def pick(audit):
        return audit[(audit.dt == 2e-4) & (audit.quantity == "p_contact_after_burn_in")]["converged"].item()

    assert pick(wide) and not pick(narrow)


def test_timestep_audit_from_results():
    results = pd.concat([members("a1", 20, contacted_after_burn_in=[True] * 5 + [False] * 15),
                         members("a2", 20, contacted_after_burn_in=[True] * 15 + [False] * 5)], ignore_index=True)
    scenarios = scenario_table([{"scenario": "a1", "group": "audit", "dt": 2e-4, "seed_name": "s"},
                                {"scenario": "a2", "group": "audit", "dt": 1e-4, "seed_name": "s"}])
    audit = timestep_audit(view_of(results, scenarios)).set_index(["dt", "quantity"])
    assert audit.loc[(2e-4, "p_contact_after_burn_in"), "value"] == pytest.approx(0.25)
    assert audit.loc[(2e-4, "p_contact_after_burn_in"), "change"] == pytest.approx(-0.5)
    assert not audit.loc[(2e-4, "p_contact_after_burn_in"), "converged"]


# ------------------------------------------------------------------------------ claims

def srow(group, medium, value, law="bending", **stats):
    """A summary row with neutral statistics (nothing happened) unless given."""
    row = {"scenario": f"{group}-{medium}-{value}-{law}", "group": group, "role": ROLE_OF[group], "medium": medium,
           "law": law, "parameter": "", "value": value, "n": 400, "n_failed": 0}
    for event in ("contact_after_burn_in", "contact", "backward_whirl", "backward_whirl_in_contact"):
        row.update({f"p_{event}": 0.0, f"p_{event}_low": 0.0, f"p_{event}_high": 0.01})
    for q in ("x_max", "y_max", "r_max"):
        row.update({f"{q}_q05": 0.010, f"{q}_q50": 0.015, f"{q}_q50_low": 0.0148, f"{q}_q50_high": 0.0152,
                    f"{q}_q95": 0.02})
    row.update({"v_max_q05": 0.05, "v_max_q50": 0.1, "v_max_q50_low": 0.099, "v_max_q50_high": 0.101,
                "v_max_q95": 0.12, "v_max_max": 0.15, "mean_whirl_speed_q50": 4.7,
                "backward_whirl_speed_q50": np.nan, "backward_whirl_speed_q50_low": np.nan,
                "backward_whirl_speed_q50_high": np.nan})
    for name, value_ in stats.items():
        if isinstance(value_, tuple):
            row[name], row[name + "_low"], row[name + "_high"] = value_
        else:
            row[name] = value_
    return row


def evaluate(claim_id, summary, crossings=None, law="bending"):
    claim = next(c for c in CLAIMS if c.claim_id == claim_id)
    measured, verdict = evaluate_test(claim.test, summary, crossings if crossings is not None else {}, law)
    assert verdict in VERDICTS
    assert isinstance(measured, str) and measured
    return measured, verdict


def frequency_pair(air_p, mud_p, value=1.0):
    return pd.DataFrame([srow("frequency", "air", value, p_contact_after_burn_in=air_p),
                         srow("frequency", "mud", value, p_contact_after_burn_in=mud_p)])


def test_air_more_contact_than_mud_agrees_disagrees_inconclusive_untestable():
    measured, verdict = evaluate("air_mud_contact", frequency_pair((0.44, 0.39, 0.49), (0.0, 0.0, 0.01)))
    assert verdict == "agrees"
    assert "0.44 [0.39, 0.49]" in measured and "mud 0.00 [0.00, 0.01]" in measured and "f = 1 Hz" in measured
    assert evaluate("air_mud_contact", frequency_pair((0.0, 0.0, 0.01), (0.44, 0.39, 0.49)))[1] == "disagrees"
    assert evaluate("air_mud_contact", frequency_pair((0.20, 0.15, 0.26), (0.18, 0.14, 0.23)))[1] == "inconclusive"
    no_frequency = pd.DataFrame([srow("rpm", "air", 45.0)])
    assert evaluate("air_mud_contact", no_frequency)[1] == "not testable"
    # only air was run: nothing to compare with
    assert evaluate("air_mud_contact", frequency_pair((0.4, 0.3, 0.5), (0, 0, 0)).iloc[:1])[1] == "not testable"


def test_air_mud_claim_needs_every_frequency():
    # agrees at 1 Hz, disagrees at 5 Hz -> the claim as stated disagrees
    summary = pd.concat([frequency_pair((0.44, 0.39, 0.49), (0.0, 0.0, 0.01), 1.0),
                         frequency_pair((0.05, 0.03, 0.08), (0.30, 0.25, 0.35), 5.0)], ignore_index=True)
    measured, verdict = evaluate("air_mud_contact", summary)
    assert verdict == "disagrees"
    assert "f = 1 Hz" in measured and "f = 5 Hz" in measured


def test_air_larger_displacement_than_mud_by_median_intervals():
    summary = pd.DataFrame([srow("frequency", "air", 1.0, r_max_q50=(0.0413, 0.0412, 0.0414)),
                            srow("frequency", "mud", 1.0, r_max_q50=(0.012, 0.0118, 0.0123))])
    measured, verdict = evaluate("air_mud_displacement", summary)
    assert verdict == "agrees" and "mm" in measured
    # both at the wall, intervals separated by micrometres: a tie, not a verdict
    tie = pd.DataFrame([srow("frequency", "air", 1.0, r_max_q50=(0.041320, 0.041318, 0.041322)),
                        srow("frequency", "mud", 1.0, r_max_q50=(0.041310, 0.041308, 0.041312))])
    assert evaluate("air_mud_displacement", tie)[1] == "inconclusive"


def test_higher_frequency_more_severe():
    agrees = pd.DataFrame([srow("frequency", "air", 5.0, r_max_q50=(0.035, 0.034, 0.036)),
                           srow("frequency", "air", 0.2, r_max_q50=(0.020, 0.019, 0.021))])
    assert evaluate("frequency_displacement_air", agrees)[1] == "agrees"
    reverse = pd.DataFrame([srow("frequency", "air", 5.0, r_max_q50=(0.020, 0.019, 0.021)),
                            srow("frequency", "air", 0.2, r_max_q50=(0.035, 0.034, 0.036))])
    assert evaluate("frequency_displacement_air", reverse)[1] == "disagrees"
    assert evaluate("frequency_displacement_air", agrees.iloc[:1])[1] == "not testable"


def test_low_frequency_backward_whirl_and_nothing_to_measure():
    summary = pd.DataFrame([srow("frequency", "air", 0.2, p_backward_whirl_in_contact=(0.40, 0.35, 0.45)),
                            srow("frequency", "air", 5.0, p_backward_whirl_in_contact=(0.10, 0.07, 0.13))])
    assert evaluate("low_frequency_backward_whirl", summary)[1] == "agrees"
    nothing = pd.DataFrame([srow("frequency", "air", 0.2), srow("frequency", "air", 5.0)])
    assert evaluate("low_frequency_backward_whirl", nothing)[1] == "not testable"


@pytest.mark.parametrize("speed, expected", [((-13.04, -13.06, -13.02), "agrees"),
                                             ((-5.0, -5.2, -4.8), "disagrees"),
                                             ((-12.0, -12.5, -11.0), "inconclusive"),
                                             ((13.04, 13.02, 13.06), "disagrees")])
def test_backward_whirl_speed(speed, expected):
    summary = pd.DataFrame([srow("frequency", "air", 1.0, backward_whirl_speed_q50=speed)])
    measured, verdict = evaluate("backward_whirl_speed", summary)
    assert verdict == expected
    assert "rad/s" in measured


def test_backward_whirl_speed_without_backward_whirl_is_not_testable():
    assert evaluate("backward_whirl_speed", pd.DataFrame([srow("frequency", "air", 1.0)]))[1] == "not testable"


def test_mud_no_contact_and_speed_bound():
    quiet = pd.DataFrame([srow("frequency", "mud", f) for f in (0.2, 1.0, 5.0)])
    assert evaluate("mud_no_contact", quiet)[1] == "agrees"
    assert evaluate("mud_speed_bound", quiet)[1] == "agrees"  # q95 0.12 m/s
    loud = pd.DataFrame([srow("frequency", "mud", 1.0, p_contact_after_burn_in=(0.9, 0.86, 0.93), v_max_q50=0.25,
                              v_max_q95=0.4, v_max_max=0.5)])
    assert evaluate("mud_no_contact", loud)[1] == "disagrees"
    assert evaluate("mud_speed_bound", loud)[1] == "disagrees"
    assert evaluate("mud_no_contact", pd.DataFrame([srow("frequency", "air", 1.0)]))[1] == "not testable"


def stabilizer_summary(p309=(0.10, 0.07, 0.14)):
    rows = []
    for d, p, r in ((0.306, (0.95, 0.92, 0.97), 0.0414), (0.307, (0.70, 0.65, 0.74), 0.0413),
                    (0.309, p309, 0.030), (0.310, (0.0, 0.0, 0.01), 0.015)):
        rows.append(srow("stabilizer", "air", d, p_contact_after_burn_in=p, r_max_q50=(r, r * 0.99, r * 1.001)))
    return pd.DataFrame(rows)


def test_stabilizer_contact_pattern_and_trend():
    measured, verdict = evaluate("stabilizer_contact", stabilizer_summary())
    assert verdict == "agrees"
    assert "306 mm" in measured and "310 mm" in measured
    assert evaluate("stabilizer_contact", stabilizer_summary(p309=(0.8, 0.75, 0.85)))[1] == "disagrees"
    assert evaluate("stabilizer_contact", stabilizer_summary(p309=(0.5, 0.45, 0.55)))[1] == "inconclusive"
    partial = stabilizer_summary().iloc[:2]  # 309 and 310 mm not run
    assert evaluate("stabilizer_contact", partial)[1] == "inconclusive"
    assert evaluate("stabilizer_trend", stabilizer_summary())[1] == "agrees"
    reverse = stabilizer_summary()
    reverse["value"] = reverse["value"].to_numpy()[::-1]
    assert evaluate("stabilizer_trend", reverse)[1] == "disagrees"
    assert evaluate("stabilizer_trend", pd.DataFrame([srow("rpm", "air", 45.0)]))[1] == "not testable"


def test_trend_with_a_significant_reversal_disagrees():
    rows = [srow("rpm", "air", v, r_max_q50=(r, r - 0.0002, r + 0.0002))
            for v, r in ((35.0, 0.020), (40.0, 0.035), (45.0, 0.025), (50.0, 0.0413))]
    assert evaluate("rpm_trend", pd.DataFrame(rows))[1] == "disagrees"


def test_rpm_wob_length_contact_patterns():
    rpm = pd.DataFrame([srow("rpm", "air", 35.0), srow("rpm", "air", 50.0, p_contact_after_burn_in=(1.0, 0.99, 1.0))])
    assert evaluate("rpm_contact", rpm)[1] == "agrees"
    wob = pd.DataFrame([srow("wob", "air", 10000.0, p_contact_after_burn_in=(0.9, 0.86, 0.93)),
                        srow("wob", "air", 25000.0, p_contact_after_burn_in=(1.0, 0.99, 1.0))])
    measured, verdict = evaluate("wob_contact", wob)
    assert verdict == "disagrees" and "10 kN" in measured
    length = pd.DataFrame([srow("length", "air", 12.0), srow("length", "air", 16.5),
                           srow("length", "air", 25.5, p_contact_after_burn_in=(0.97, 0.95, 0.98))])
    assert evaluate("length_contact", length)[1] == "agrees"
    # the 'paper' law was not run: nothing to test for it
    assert evaluate("length_contact", length, law="paper")[1] == "not testable"


def test_critical_values_against_the_crossing_interval():
    def c(estimate, low, high, status="ok"):
        return {("rpm_critical", "air", "bending"): {"estimate": estimate, "low": low, "high": high, "status": status}}
    assert evaluate("rpm_critical_air", None, c(51.0, 49.8, 52.1))[1] == "agrees"
    assert evaluate("rpm_critical_air", None, c(60.0, 58.0, 62.0))[1] == "disagrees"
    assert evaluate("rpm_critical_air", None, c(50.0, 30.0, 80.0, "non-monotone"))[1] == "inconclusive"
    # never crosses up to 70 rpm: a crossing at 50.5 would have been seen
    assert evaluate("rpm_critical_air", None, c(np.nan, 70.0, np.nan, "never"))[1] == "disagrees"
    assert evaluate("rpm_critical_air", None, c(np.nan, 45.0, np.nan, "never"))[1] == "inconclusive"
    assert evaluate("rpm_critical_air", None, {})[1] == "not testable"
    mud = {("rpm_critical", "mud", "bending"): {"estimate": 67.0, "low": 65.0, "high": 69.0, "status": "ok"}}
    measured, verdict = evaluate("rpm_critical_mud", None, mud)
    assert verdict == "agrees" and "67.5" in measured


def test_crossing_order_mud_above_air_and_table_input():
    table = pd.DataFrame([
        {"role": "length_critical", "medium": "air", "law": "bending", "parameter": "collar.length", "estimate": 22.0,
         "low": 21.7, "high": 22.4, "status": "ok", "paper_value": 22.2},
        {"role": "length_critical", "medium": "mud", "law": "bending", "parameter": "collar.length", "estimate": np.nan,
         "low": 26.0, "high": np.nan, "status": "never", "paper_value": 23.3},
    ])
    assert evaluate("length_mud_above_air", None, table)[1] == "agrees"
    assert evaluate("length_critical_air", None, table)[1] == "agrees"
    swapped = table.assign(medium=["mud", "air"])
    assert evaluate("length_mud_above_air", None, swapped)[1] == "disagrees"


def test_claims_table_shape_and_verdicts():
    summary = pd.concat([frequency_pair((0.44, 0.39, 0.49), (0.0, 0.0, 0.01)), stabilizer_summary()],
                        ignore_index=True)
    table = claims_table(summary, crossings=None)
    assert list(table.columns) == CLAIMS_COLUMNS
    # the paper's claims and the second reading of the 13 rad/s claim
    assert len(TABLE_CLAIMS) == len(CLAIMS) + 1 and len(table) == 2 * len(TABLE_CLAIMS)
    assert set(table["law"]) == {"bending", "paper"}
    assert table["verdict"].isin(VERDICTS).all()
    assert table["claim_id"].is_unique is False and table[["claim_id", "law"]].duplicated().sum() == 0
    by = table.set_index(["claim_id", "law"])["verdict"]
    assert by[("air_mud_contact", "bending")] == "agrees"
    assert by[("stabilizer_contact", "bending")] == "agrees"
    assert by[("air_mud_contact", "paper")] == "not testable"
    assert by[("rpm_critical_air", "bending")] == "not testable"
    assert table["statement"].str.len().min() > 20 and table["section"].str.len().min() > 0


def test_every_claim_survives_an_empty_summary():
    empty = pd.DataFrame(columns=["scenario", "group", "role", "medium", "law", "value", "n"])
    table = claims_table(empty, crossings={})
    assert (table["verdict"] == "not testable").all()


def test_combine_verdicts():
    assert combine_verdicts(["agrees", "agrees"]) == "agrees"
    assert combine_verdicts(["agrees", "disagrees", "inconclusive"]) == "disagrees"
    assert combine_verdicts(["agrees", "not testable"]) == "inconclusive"
    assert combine_verdicts(["not testable"]) == "not testable"
    assert combine_verdicts([]) == "not testable"


def test_claims_find_their_data_by_role_not_by_the_sweep_name():
    """A study may call its collision-frequency study anything: the claims read the role."""
    named = frequency_pair((0.44, 0.39, 0.49), (0.0, 0.0, 0.01))
    renamed = named.assign(group="my-own-name")
    assert evaluate("air_mud_contact", renamed) == evaluate("air_mud_contact", named)
    unroled = named.assign(role="")
    assert evaluate("air_mud_contact", unroled)[1] == "not testable"
    assert Role("rpm_critical") is Role.RPM_CRITICAL
