"""The conclusions table: every sentence is read from a table, warnings where a number is not to be
trusted as it stands (a precision target missed, a Sobol estimate outside [0, 1], failed members)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.analysis.conclusions import CONCLUSION_COLUMNS, MAX_NAMED_SCENARIOS, conclusions_table
from pipeline.analysis.summary import scenario_labels
from pipeline.reference.vocabulary import EVENTS, HEADLINE_EVENTS, QUANTITIES, format_probability


def probability_rows(scenario: str, successes: int, trials: int, events=HEADLINE_EVENTS):
    from scipy.stats import binomtest

    rows = []
    for event in events:
        low, high = binomtest(successes, trials).proportion_ci(method="wilson")
        rows.append({"scenario": scenario, "event": event, "successes": successes, "trials": trials,
                     "estimate": successes / trials, "ci_low": low, "ci_high": high})
    return rows


def sobol_rows(values: dict[str, tuple[float, float, float]], quantity="r_max", n_base=64, status="ok"):
    return pd.DataFrame([{"quantity": quantity, "parameter": key, "S1": s1, "ST": st, "ST_conf": conf,
                          "status": status, "n_base": n_base, "aleatory_share": 0.25}
                         for key, (s1, st, conf) in values.items()])


def test_named_scenarios_get_their_wilson_interval_in_the_headline():
    probabilities = pd.DataFrame(probability_rows("air-50rpm", 3, 10) + probability_rows("mud-45rpm", 0, 10))
    scenarios = pd.DataFrame({"scenario": ["air-50rpm", "mud-45rpm"], "medium": ["air", "mud"], "shown": [True, True]})
    table = conclusions_table({"probabilities": probabilities, "scenarios": scenarios})
    assert list(table.columns) == CONCLUSION_COLUMNS
    headline = table[table.kind == "headline"]
    assert len(headline) == 2 and set(headline.level) == {"finding"}
    contact = headline.text.iloc[0]
    row = probabilities.iloc[0]
    assert contact.startswith(EVENTS["contact_after_burn_in"].short)
    assert f"air-50rpm {format_probability(row.estimate, row.ci_low, row.ci_high)}" in contact
    assert "mud-45rpm 0" in contact


def test_many_scenarios_are_summarized_by_medium_with_their_range():
    n = MAX_NAMED_SCENARIOS + 3
    rows = []
    for i in range(n):
        rows += probability_rows(f"air/f{i}", i, 20, events=("contact_after_burn_in",))
        rows += probability_rows(f"mud/f{i}", 0, 20, events=("contact_after_burn_in",))
    probabilities = pd.DataFrame(rows)
    scenarios = pd.DataFrame({"scenario": [r for i in range(n) for r in (f"air/f{i}", f"mud/f{i}")],
                              "medium": ["air", "mud"] * n, "shown": True})
    headline = conclusions_table({"probabilities": probabilities, "scenarios": scenarios}).text.tolist()
    air = next(t for t in headline if " in air" in t)
    assert f"({'air/f0'})" in air and f"(air/f{n - 1})" in air and f"over {n} scenarios" in air
    mud = next(t for t in headline if " in mud" in t)
    # none in 20 x n trials: the sentence says so and quotes the largest upper bound
    assert f"none in {20 * n} realizations of {n} scenarios" in mud
    assert f"{probabilities[probabilities.scenario.str.startswith('mud')].ci_high.max():.2g}" in mud


def test_hidden_scenarios_stay_out_of_the_headline():
    probabilities = pd.DataFrame(probability_rows("air-50rpm", 3, 10) + probability_rows("point-7", 9, 10))
    scenarios = pd.DataFrame({"scenario": ["air-50rpm", "point-7"], "medium": ["air", "air"], "shown": [True, False]})
    text = " ".join(conclusions_table({"probabilities": probabilities, "scenarios": scenarios}).text)
    assert "air-50rpm" in text and "point-7" not in text


def test_sobol_ranking_names_the_dominant_parameter_and_the_next_ones():
    sobol = sobol_rows({"operation.rpm": (0.6, 0.7, 0.05), "operation.weight_on_bit": (0.1, 0.2, 0.04),
                        "collar.eccentricity": (0.0, 0.01, 0.02)})
    table = conclusions_table({"sobol": sobol})
    assert list(table.level) == ["finding"]
    text = table.text.iloc[0]
    assert text.startswith(f"{QUANTITIES['r_max'].label}: rotation speed (ST 0.70")  # names, not keys
    assert "dominates" in text and "then weight on bit (0.20)" in text and "25%" in text  # the aleatory share
    assert "0.70 \u00b1 0.05" in text
    assert "0.01" not in text  # below the negligible share: not named


@pytest.mark.parametrize("values, flagged", [
    ({"operation.rpm": (0.4, 1.3, 0.1), "operation.weight_on_bit": (0.1, 0.2, 0.04)}, "rotation speed"),  # ST > 1
    ({"operation.rpm": (0.4, 0.6, 0.1), "operation.weight_on_bit": (-0.2, 0.2, 0.04)}, "weight on bit"),  # S1 < 0
])
def test_sobol_estimates_outside_the_unit_interval_are_warnings(values, flagged):
    table = conclusions_table({"sobol": sobol_rows(values, n_base=16)})
    warnings = table[table.level == "warning"].text.tolist()
    assert len(warnings) == 1 and flagged in warnings[0] and "outside [0, 1]" in warnings[0] and "N = 16" in warnings[0]


def test_a_small_excursion_is_sampling_noise_and_no_warning():
    table = conclusions_table({"sobol": sobol_rows({"operation.rpm": (0.98, 1.03, 0.04), "operation.weight_on_bit": (-0.02, 0.01, 0.01)})})
    assert set(table.level) == {"finding"}


def test_wide_interval_is_called_not_resolved():
    text = conclusions_table({"sobol": sobol_rows({"operation.rpm": (0.4, 0.6, 0.45)}, n_base=8)}).text.iloc[0]
    assert "not resolved at N = 8" in text and "the largest estimate is rotation speed" in text
    assert "dominates" not in text and "matters most" not in text  # no ranking claimed from noise


def test_constant_and_undefined_quantities_are_said_in_words():
    constant = sobol_rows({"operation.rpm": (np.nan, np.nan, np.nan)}, quantity="impact_count", status="constant")
    undefined = sobol_rows({"operation.rpm": (np.nan, np.nan, np.nan)}, quantity="first_contact_time",
                           status="undefined: never contacted")
    table = conclusions_table({"sobol": pd.concat([constant, undefined])})
    assert list(table.level) == ["finding", "warning"]
    assert "does not vary" in table.text.iloc[0] and "undefined" in table.text.iloc[1]


def test_precision_targets_missed_and_met():
    targets = pd.DataFrame({"estimate": ["air-50rpm P(contact)", "mud-45rpm P(contact)"], "half_width": [0.2, 0.01],
                            "target": 0.05, "meets_target": [False, True], "needed_size": [1500, np.nan]})
    missed = conclusions_table({"targets": targets})
    assert list(missed.level) == ["warning"]
    assert "1 of 2" in missed.text.iloc[0] and "air-50rpm P(contact)" in missed.text.iloc[0]
    assert "about 1500 needed" in missed.text.iloc[0]
    met = conclusions_table({"targets": targets.assign(meets_target=True)})
    assert list(met.level) == ["finding"] and "All 2" in met.text.iloc[0]


def test_failed_members_are_a_warning_that_counts_penetrations_apart():
    failures = pd.DataFrame({"scenario": ["a", "b"], "n": [10, 10], "ok": [10, 7], "penetration": [0, 2]})
    table = conclusions_table({"failures": failures})
    assert list(table.level) == ["warning"]
    assert "3 of 20 realizations failed (2 by penetrating the wall" in table.text.iloc[0]
    assert "1 non-finite" in table.text.iloc[0]
    clean = conclusions_table({"failures": failures.assign(ok=failures.n, penetration=0)})
    assert clean.text.iloc[0] == "All 20 realizations finished with status ok."


def test_claims_are_counted_per_law():
    claims = pd.DataFrame({"law": ["bending"] * 3 + ["paper"] * 3,
                           "verdict": ["agrees", "agrees", "inconclusive", "disagrees", "agrees", "not testable"]})
    text = conclusions_table({"claims": claims}).text.tolist()
    assert len(text) == 2
    assert "3 claims, 2 agrees, 1 inconclusive" in text[0]
    assert "1 agrees, 1 disagrees, 1 not testable" in text[1]


def test_an_envelope_without_any_safe_speed_is_a_warning():
    envelope = pd.DataFrame({"weight_on_bit": [50e3, 100e3], "rpm_estimate": [np.nan, np.nan], "target": 0.1})
    table = conclusions_table({"envelope": envelope})
    assert list(table.level) == ["warning"] and "50 to 100 kN" in table.text.iloc[0]
    safe = conclusions_table({"envelope": envelope.assign(rpm_estimate=[40.0, 60.0])})
    assert list(safe.level) == ["finding"] and "40 to 60 rpm" in safe.text.iloc[0]


def test_no_tables_no_sentences():
    assert conclusions_table({}).empty


def scenario_table():
    """Scenarios as the analysis writes them: a named case, two sweep points in two laws, two audit
    steps of one case, and two grid cells."""
    nan = float("nan")
    rows = [("air-50rpm", "", "air", "bending", "", nan, "", nan, "air-50rpm"),
            ("frequency/air/bending/collision_frequency=0.2", "frequency", "air", "bending",
             "excitation.collision_frequency", 0.2, "", nan, "frequency/air/collision_frequency=0.2"),
            ("frequency/air/paper/collision_frequency=0.2", "frequency", "air", "paper",
             "excitation.collision_frequency", 0.2, "", nan, "frequency/air/collision_frequency=0.2"),
            ("audit/base/bending/dt=5e-05", "audit", "air", "bending", "simulation.dt", 5e-05, "", nan, "audit/base"),
            ("regime/mud/bending/rpm=40,weight_on_bit=10000", "regime", "mud", "bending", "operation.rpm", 40.0,
             "operation.weight_on_bit", 10000.0, "regime/mud/rpm=40,weight_on_bit=10000")]
    return pd.DataFrame(rows, columns=["scenario", "group", "medium", "law", "parameter", "value", "parameter2",
                                       "value2", "seed_name"])


def test_scenario_labels_are_short_and_say_the_point():
    labels = scenario_labels(scenario_table())
    assert labels == {
        "air-50rpm": "air-50rpm",
        "frequency/air/bending/collision_frequency=0.2": "air, f = 0.2 Hz, bending",
        "frequency/air/paper/collision_frequency=0.2": "air, f = 0.2 Hz, paper",
        "audit/base/bending/dt=5e-05": "base, air, dt = 5e-05 s, bending",
        "regime/mud/bending/rpm=40,weight_on_bit=10000": "mud, 40 rpm, WOB = 10 kN, bending",
    }


def test_scenario_labels_never_merge_two_scenarios():
    table = scenario_table().iloc[[1, 2]].assign(law="bending")  # same medium, point and law: one label
    table["scenario"] = ["a/x", "a/y"]
    assert scenario_labels(table) == {"a/x": "a/x", "a/y": "a/y"}
    assert scenario_labels(None) == {} and scenario_labels(pd.DataFrame()) == {}


def test_conclusions_name_generated_scenarios_by_their_labels():
    scenarios = scenario_table().assign(shown=True)
    probabilities = pd.DataFrame(probability_rows("frequency/air/bending/collision_frequency=0.2", 2, 10))
    targets = pd.DataFrame({"kind": ["probability"], "scenario": ["audit/base/bending/dt=5e-05"],
                            "event": ["contact_after_burn_in"], "estimate": ["P(contact_after_burn_in) in audit/..."],
                            "half_width": [0.3], "target": [0.05], "meets_target": [False], "needed_size": [300]})
    text = conclusions_table({"probabilities": probabilities, "scenarios": scenarios, "targets": targets}).text.tolist()
    assert any("air, f = 0.2 Hz, bending 0.20 [" in t for t in text), text
    assert any("P(contact after burn-in) in base, air, dt = 5e-05 s, bending" in t for t in text), text


# ---- small probabilities ----
def _rare_row(scenario, probability, low, high, cov=0.15, flagged=False, reached=True, meets=True, target=0.3):
    return {"scenario": scenario, "event": "contact_after_burn_in", "probability": probability, "ci_low": low,
            "ci_high": high, "cov": cov, "cov_source": "repeats", "repeats": 8, "target_cov": target,
            "meets_target": meets, "flagged": flagged, "reached": reached, "evaluations": 36800}


def _rare_tables(rare_rows):
    from pipeline.analysis.study_tables import targets_table

    probabilities = pd.DataFrame(probability_rows("f-0.2", 1, 40000) + probability_rows("ds-309", 143, 40000))
    probabilities["half_width"] = (probabilities.ci_high - probabilities.ci_low) / 2
    probabilities["n_failed"] = 0
    scenarios = pd.DataFrame({"scenario": ["f-0.2", "ds-309"], "medium": ["air", "air"], "shown": [True, True]})
    rare = pd.DataFrame(rare_rows)
    tables = {"probabilities": probabilities, "scenarios": scenarios, "rare_events": rare,
              "targets": targets_table(probabilities, None, 0.05, 0.95, rare)}
    return tables, conclusions_table(tables)


def test_the_headline_gives_the_rare_event_estimate_not_the_plain_zero():
    tables, table = _rare_tables([_rare_row("f-0.2", 4.6e-5, 3.1e-5, 6.9e-5)])
    contact = table[table.kind == "headline"].text.iloc[0]
    assert "f-0.2 4.6e-05 [3.1e-05, 6.9e-05] (subset simulation, 8 repeats, c.o.v. 0.15; plain 1 of 40000)" in contact
    assert "f-0.2 0.0000" not in contact
    plain = tables["probabilities"].iloc[2]  # ds-309 has no rare event: its plain Wilson estimate stays
    assert f"ds-309 {format_probability(plain.estimate, plain.ci_low, plain.ci_high)}" in contact
    # the precision sentences: the relative target for the small one, the half-width for the rest
    precision = table[table.kind == "precision"].text.tolist()
    assert any("small probabilities meet their relative precision target (c.o.v. <= 0.3" in t
               and "c.o.v. 0.15" in t for t in precision)
    targets = tables["targets"]
    small = targets[targets.kind == "rare_event"]
    assert len(small) == 1 and small.half_width.iloc[0] == 0.15 and small.target.iloc[0] == 0.3
    # the plain row of the same scenario and event is judged by the relative target only
    plain_rows = targets[(targets.kind == "probability") & (targets.scenario == "f-0.2")]
    assert set(plain_rows.event) == {"backward_whirl_in_contact"}
    assert any("estimates meet the precision target (half-width 0.05)" in t for t in precision)


def test_a_flagged_or_unreached_estimate_stays_out_of_the_headline():
    _, table = _rare_tables([_rare_row("f-0.2", 1.3e-4, 7e-5, 2.3e-4, flagged=True, meets=True)])
    contact = table[table.kind == "headline"].text.iloc[0]
    assert "1.3e-04" not in contact and "flagged by its level check and is no answer" in contact
    assert any(level == "warning" and "miss their relative" in text
               for level, text in zip(table.level, table.text))
    _, table = _rare_tables([_rare_row("f-0.2", 1e-6, 0.0, 5e-6, reached=False, meets=False)])
    contact = table[table.kind == "headline"].text.iloc[0]
    assert "did not reach the event" in contact


def test_a_cov_above_its_target_is_a_warning():
    _, table = _rare_tables([_rare_row("f-0.2", 4.6e-5, 2e-5, 1e-4, cov=0.45, meets=False)])
    warning = table[(table.kind == "precision") & (table.level == "warning")].text.iloc[0]
    assert "1 of 1 small probabilities miss" in warning and "c.o.v. 0.45" in warning and "> target 0.3" in warning


# ---- a small run: one sentence for the unresolved Sobol design, the scope line first ----
#: Four quantities of a quick-sized design (N = 16): wide total indices and estimates outside [0, 1].
UNRESOLVED = {
    "r_max": {"collar.length": (0.59, 0.78, 0.43), "operation.rpm": (-0.08, 0.12, 0.13)},
    "contact_time_fraction_after_burn_in": {"operation.weight_on_bit": (0.58, 2.58, 2.49),
                                            "contact.friction_coefficient": (-0.56, 1.33, 2.38)},
    "mean_whirl_speed": {"collar.length": (0.65, 0.77, 0.56), "operation.rpm": (-0.07, 0.47, 0.42)},
    "contacted_after_burn_in": {"collar.length": (0.50, 0.75, 0.51), "operation.rpm": (-0.29, 0.50, 0.49)},
}
#: A resolved quantity: one parameter dominates with a narrow interval, every estimate inside [0, 1].
RESOLVED = {"operation.rpm": (0.6, 0.7, 0.05), "operation.weight_on_bit": (0.1, 0.2, 0.04)}


def _small_run(quantities: dict, members: int = 32, rates: pd.DataFrame | None = None):
    """The tables of a small run, as the analysis writes them: the Sobol table of ``quantities``,
    two scenarios of ``members`` realizations each, and the targets table made from them."""
    from pipeline.analysis.study_tables import targets_table

    sobol = pd.concat([sobol_rows(values, quantity=name, n_base=16) for name, values in quantities.items()],
                      ignore_index=True)
    probabilities = pd.DataFrame(probability_rows("air-f1", 2, members) + probability_rows("mud-f1", 0, members))
    probabilities["half_width"] = (probabilities.ci_high - probabilities.ci_low) / 2
    probabilities["n_failed"] = 0
    scenarios = pd.DataFrame({"scenario": ["air-f1", "mud-f1"], "medium": ["air", "mud"], "shown": [True, True]})
    tables = {"sobol": sobol, "probabilities": probabilities, "scenarios": scenarios,
              "targets": targets_table(probabilities, sobol, 0.05, 0.95)}
    if rates is not None:
        tables["rates"] = rates
    return tables, conclusions_table(tables)


def test_four_unresolved_quantities_are_one_sentence_not_eight():
    tables, table = _small_run(UNRESOLVED)
    sensitivity = table[table.kind == "sensitivity"]
    assert len(sensitivity) == 1, sensitivity.text.tolist()
    text = sensitivity.text.iloc[0]
    assert sensitivity.level.iloc[0] == "warning"  # estimates outside [0, 1]: not to be trusted as they stand
    assert text.startswith("The Sobol indices of all 4 quantities are not resolved at N = 16 base points")
    wild = sum(int(abs(v - 0.5) > 0.55) for values in UNRESOLVED.values() for s1, st, _ in values.values()
               for v in (s1, st))
    assert f"({wild} estimates outside [0, 1])" in text
    # what resolves them: the base points the targets table gives for each quantity's largest total index
    sobol_targets = tables["targets"][tables["targets"].kind == "sobol"].set_index(["quantity", "parameter"])
    largest = [max(values, key=lambda p: values[p][1]) for values in UNRESOLVED.values()]
    needed = [int(sobol_targets.loc[(name, key), "needed_size"]) for name, key in zip(UNRESOLVED, largest)]
    assert f"about {min(needed)} to {max(needed)} base points" in text and "half-width 0.05" in text
    assert "Sensitivity section" in text
    for name in UNRESOLVED:  # one sentence for the design: no quantity is named on its own
        assert QUANTITIES[name].label not in text


def test_a_resolved_quantity_keeps_its_own_sentence():
    quantities = {**{k: v for k, v in UNRESOLVED.items() if k != "mean_whirl_speed"}, "mean_whirl_speed": RESOLVED}
    _, table = _small_run(quantities)
    sensitivity = table[table.kind == "sensitivity"]
    assert len(sensitivity) == 2, sensitivity.text.tolist()
    own = sensitivity.text.iloc[0]
    assert sensitivity.level.iloc[0] == "finding"
    assert own.startswith(f"{QUANTITIES['mean_whirl_speed'].label}: rotation speed (ST 0.70 \u00b1 0.05) dominates")
    design = sensitivity.text.iloc[1]
    names = [QUANTITIES[k].label for k in quantities if k != "mean_whirl_speed"]
    assert f"The Sobol indices of {names[0]}, {names[1]} and {names[2]} (3 of 4 quantities) are not resolved" in design
    assert QUANTITIES["mean_whirl_speed"].label not in design


def test_a_small_run_opens_on_its_scope_line_and_a_full_sized_one_does_not():
    tables, table = _small_run(UNRESOLVED)
    targets = tables["targets"]
    assert (~targets.meets_target).sum() * 2 > len(targets)  # most estimates miss their target
    scope = table.iloc[0]
    assert scope.kind == "scope" and scope.level == "note"  # first, and not a warning
    assert "A small run (32 realizations per scenario, N = 16 Sobol base points)" in scope.text
    assert "every kind of result end to end" in scope.text and "wide at this size" in scope.text
    assert "the sizes the convergence table gives" in scope.text
    assert list(table.kind).count("scope") == 1
    # the precision target the study set is still a warning of its own
    assert ((table.kind == "precision") & (table.level == "warning")).any()
    # the same tables with every target met: no scope line
    met = dict(tables, targets=targets.assign(meets_target=True))
    assert "scope" not in set(conclusions_table(met).kind)
    # a run that misses a minority of its targets is not called small
    some = targets.assign(meets_target=[i >= len(targets) // 2 - 1 for i in range(len(targets))])
    assert (~some.meets_target).sum() * 2 < len(some)
    assert "scope" not in set(conclusions_table(dict(tables, targets=some)).kind)


def test_a_small_run_keeps_its_non_stationary_rate_warning():
    note = ("not stationary by t_end: the hazard of wall contact still changes over the last two thirds of the run; "
            "extend simulation.t_end to at least 60 s")
    nan = float("nan")
    rates = pd.DataFrame({"candidate": ["", ""], "case": ["air-f1", "mud-f1"], "event": ["contact", "contact"],
                          "exposure": [1.0, 1.0], "stationary": [False, True], "rate_per_hour": [nan, 0.0],
                          "ci_low": [nan, 0.0], "ci_high": [nan, 20.7], "p_exposure": [nan, 0.0],
                          "p_exposure_low": [nan, 0.0], "p_exposure_high": [nan, 1.0], "note": [note, ""]})
    _, table = _small_run(UNRESOLVED, rates=rates)
    assert table.kind.iloc[0] == "scope"
    rate_rows = table[table.kind == "rates"]
    assert list(rate_rows.level) == ["warning", "finding"]
    assert rate_rows.text.iloc[0] == f"air-f1: no contact rate: {note}."


def _operating_point_rates(half_width: float, meets: bool):
    """Rates of a small run whose air-f1 was sampled on rate members to +-25 % (targets row of kind
    rate, as the analysis writes it) and whose mud-f1 comes from its full runs."""
    rates = pd.DataFrame({"scenario": ["mud-f1", "air-f1"], "candidate": ["", ""], "case": ["mud-f1", "air-f1"],
                          "rpm": [45.0, 45.0], "weight_on_bit": [20000.0, 20000.0], "medium": ["mud", "air"],
                          "event": ["contact", "contact"], "events": [0, 67], "exposure": [1.0, 1.0],
                          "stationary": [True, True], "rate_per_hour": [0.0, 8.45], "ci_low": [0.0, 6.55],
                          "ci_high": [2.77, 10.7], "p_exposure": [0.0, 0.9998], "p_exposure_low": [0.0, 0.9986],
                          "p_exposure_high": [0.94, 1.0], "burn_in_s": [50.0, 800.0], "t_end_s": [200.0, 1600.0],
                          "note": ["", ""]})
    target = pd.DataFrame({"kind": ["rate"], "scenario": ["air-f1"], "event": ["contact"], "value": [8.45],
                           "sample_size": [512], "half_width": [half_width], "target": [0.25],
                           "meets_target": [meets], "estimate": ["contact rate per hour in air-f1"],
                           "statement": ["512 rate members give a 95 % half-width of 25% of the rate"]})
    return rates, target


def test_a_rate_answered_to_its_precision_leads_and_the_small_run_follows():
    """The main job's first screen: the operating point's settled rate with its precision, members
    and horizon comes first; the small run's scope line after the rates, saying what it covers."""
    rates, target = _operating_point_rates(0.247, True)
    tables, _ = _small_run(UNRESOLVED, rates=rates)
    tables["targets"] = pd.concat([tables["targets"], target], ignore_index=True)
    table = conclusions_table(tables)
    assert list(table.kind[:3]) == ["rates", "rates", "scope"]
    assert table.text.iloc[0] == (
        "air-f1 (45 rpm, 20 kN, air): 8.45 first wall contacts per hour of drilling [6.55, 10.7], known to +-25% "
        "(target +-25%), from 67 onsets of 512 rate members read over [800, 1600] s, where the hazard has settled; "
        "P(contact within 1 h) = 1.00 [1.00, 1.00].")
    assert table.level.iloc[0] == "finding"
    assert table.text.iloc[1].startswith("mud-f1: 0 first wall contacts per hour")
    assert table.text.iloc[2].startswith("The other numbers come from a small run (32 realizations per scenario")


def test_a_rate_that_missed_its_precision_is_a_warning_and_the_scope_line_stays_first():
    rates, target = _operating_point_rates(0.38, False)
    tables, _ = _small_run(UNRESOLVED, rates=rates)
    tables["targets"] = pd.concat([tables["targets"], target], ignore_index=True)
    table = conclusions_table(tables)
    assert table.kind.iloc[0] == "scope" and table.text.iloc[0].startswith("A small run")
    first_rate = table[table.kind == "rates"].iloc[0]
    assert first_rate.level == "warning" and "known to +-38% (target +-25%)" in first_rate.text
