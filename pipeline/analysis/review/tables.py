"""The tables of a design review: candidates compared with the baseline on common random numbers,
the operating envelope of each candidate at the rpm lattice's resolution, and where each
precision-sampled scenario stopped.

Contract: :func:`design_review_tables` takes the study, its design and the results the
sequential rules needed (:mod:`pipeline.analysis.review.sequential`) and returns the tables
``comparison`` (probabilities), ``comparison_medians``, ``envelope_curve`` and ``envelope_bands``
(the rpm curve, of rates or of probabilities) or ``envelope`` and ``envelope_points`` (a
bisection's), and ``precision`` (each only when the study has what it needs). Pure functions of
tables.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ...reference.vocabulary import EVENTS as EVENT_WORDS
from .paired import (
    independent_difference_interval,
    paired_difference_interval,
    paired_median_difference,
    verdict,
)
from ..probabilities import event_outcomes, ok_mask
from ...study.schema import RateTarget
from ..envelope.rate_curve import CURVE_COLUMNS, PROBABILITY, RATE, RateCurve, curve_columns
from .sequential import plan_realizations

#: The events a comparison reports: contact at all, contact after the start-up transient and the
#: backward whirl on the wall, every one a risk (more likely is riskier).
COMPARISON_EVENTS = ("contact", "contact_after_burn_in", "backward_whirl_in_contact")

#: The quantities whose medians a comparison reports, and which way is riskier (+1: larger).
COMPARISON_QUANTITIES = {
    "r_max_after_burn_in": +1,  # m, closer to the wall
    "v_max": +1,  # m/s
    "contact_time_fraction_after_burn_in": +1,  # time on the wall
    "impact_count_after_burn_in": +1,
    "peak_contact_force_after_burn_in": +1,  # N
}

COMPARISON_COLUMNS = ["candidate", "baseline", "scenario", "event", "p_candidate", "p_baseline", "difference",
                      "ci_low", "ci_high", "independent_ci_low", "independent_ci_high", "n_pairs",
                      "discordant_candidate_only", "discordant_baseline_only", "verdict"]
MEDIAN_COLUMNS = ["candidate", "baseline", "scenario", "quantity", "median_candidate", "median_baseline",
                  "difference", "ci_low", "ci_high", "n_pairs", "verdict"]
ENVELOPE_COLUMNS = ["candidate", "weight_on_bit", "rpm_limit", "rpm_low", "rpm_high", "target", "event",
                    "realizations", "note"]
POINT_COLUMNS = ["candidate", "weight_on_bit", "rpm", "replicates", "trials", "successes", "p_hat", "low", "high",
                 "classification", "basis"]
CURVE_TABLE_COLUMNS = ["candidate", "weight_on_bit", "event", "target_per_hour", *CURVE_COLUMNS]
#: The curve table of a probability target: P(event) per lattice speed with its Wilson interval.
PROBABILITY_CURVE_TABLE_COLUMNS = ["candidate", "weight_on_bit", "event", "target_probability",
                                   *curve_columns(PROBABILITY)]
#: One row per safe interval or unsafe band of an rpm curve (rpm; bounds None at the lattice's end);
#: a probability target's table has target_probability in place of target_per_hour.
BAND_COLUMNS = ["candidate", "weight_on_bit", "event", "target_per_hour", "kind", "rpm_from", "rpm_to",
                "bound_below", "bound_above", "open_below", "open_above", "certain"]
PRECISION_COLUMNS = ["candidate", "scenario", "events", "half_width_target", "replicates", "max_replicates",
                     "look", "stopped", "achieved_half_width", "rate_events", "relative_half_width_target",
                     "achieved_relative_half_width", "rate_stopped"]


def _case_rows(results: pd.DataFrame, candidate: str, case: str) -> pd.DataFrame:
    rows = results[(results["kind"].astype(str) == "scenario") & (results["scenario"] == f"{candidate}/{case}")]
    return rows.set_index("replicate").sort_index()


def _event_values(rows: pd.DataFrame, event: str) -> np.ndarray:
    counted, happened = event_outcomes(rows, event)
    return np.where(counted, happened.astype(np.float64), np.nan)


def comparison_tables(study, results: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Every candidate against the baseline, scenario by scenario, replicate k with replicate k.

    Probabilities: Newcombe's paired interval for the difference (method 10 with the continuity
    corrected phi, the published version; the uncorrected one undercovers when only a few pairs
    disagree, as two close designs on the same dice do), and beside it the interval two
    independent samples of the same sizes would give. Medians: a percentile bootstrap of the
    pairs. ``verdict``: safer / riskier / indistinguishable at ``analysis.confidence``.
    """
    confidence = study.analysis.confidence
    baseline = study.candidates.baseline
    probability_rows, median_rows = [], []
    for candidate in study.candidates.designs:
        if candidate == baseline:
            continue
        for case in study.scenarios.cases:
            mine, theirs = _case_rows(results, candidate, case), _case_rows(results, baseline, case)
            common = mine.index.intersection(theirs.index)  # precision sampling may stop apart
            mine, theirs = mine.loc[common], theirs.loc[common]
            for event in COMPARISON_EVENTS:
                a, b = _event_values(mine, event), _event_values(theirs, event)
                paired = paired_difference_interval(a, b, confidence, phi_continuity_correction=True)
                independent = independent_difference_interval(a, b, confidence)
                probability_rows.append({
                    "candidate": candidate, "baseline": baseline, "scenario": case, "event": event,
                    "p_candidate": paired.p_candidate, "p_baseline": paired.p_baseline,
                    "difference": paired.difference, "ci_low": paired.ci_low, "ci_high": paired.ci_high,
                    "independent_ci_low": independent.ci_low, "independent_ci_high": independent.ci_high,
                    "n_pairs": paired.n_pairs, "discordant_candidate_only": paired.discordant_candidate_only,
                    "discordant_baseline_only": paired.discordant_baseline_only,
                    "verdict": verdict(paired.ci_low, paired.ci_high, +1)})
            both_ok = ok_mask(mine) & ok_mask(theirs)
            for quantity, direction in COMPARISON_QUANTITIES.items():
                a = mine[quantity].to_numpy(dtype=np.float64)[both_ok]
                b = theirs[quantity].to_numpy(dtype=np.float64)[both_ok]
                # the seed of the bootstrap: fixed, so the table is a function of the results
                median = paired_median_difference(a, b, confidence, seed=0)
                median_rows.append({
                    "candidate": candidate, "baseline": baseline, "scenario": case, "quantity": quantity,
                    "median_candidate": median.median_candidate, "median_baseline": median.median_baseline,
                    "difference": median.difference, "ci_low": median.ci_low, "ci_high": median.ci_high,
                    "n_pairs": median.n_pairs, "verdict": verdict(median.ci_low, median.ci_high, direction)})
    return {"comparison": pd.DataFrame(probability_rows, columns=COMPARISON_COLUMNS),
            "comparison_medians": pd.DataFrame(median_rows, columns=MEDIAN_COLUMNS)}


def sequential_tables(study, design: pd.DataFrame, results: pd.DataFrame, plan=None) -> dict[str, pd.DataFrame]:
    """The envelope (one row per candidate and weight on bit), its evaluated points and the
    precision table, from the decisions the sequential rules reach on ``results`` (``plan``:
    those decisions when the caller has them, :meth:`.sequential.ResultsPlan.decided_for`)."""
    plan = plan if plan is not None else plan_realizations(study, design, results)
    envelope_rows, point_rows, precision_rows, curve_rows, band_rows = [], [], [], [], []
    for decision in plan.sequences:
        if decision.kind == "envelope" and isinstance(decision.decision, RateCurve):
            curve = decision.decision
            key = {"candidate": decision.candidate, "weight_on_bit": decision.weight_on_bit}
            target_column = curve.measure.target_column
            event = study.envelope.target.event if curve.measure == RATE else study.envelope.event
            curve_rows += [{**key, "event": event, target_column: curve.target, **row}
                           for row in curve.table().to_dict("records")]
            for kind, intervals in (("unsafe", curve.bands), ("safe", curve.safe)):
                for band in intervals:
                    band_rows.append({**key, "event": event, target_column: curve.target, "kind": kind,
                                      "rpm_from": band["low"], "rpm_to": band["high"],
                                      "bound_below": band["low_bound"], "bound_above": band["high_bound"],
                                      "open_below": band["open_low"], "open_above": band["open_high"],
                                      "certain": band["certain"]})
        elif decision.kind == "envelope":
            search = decision.decision
            envelope_rows.append({"candidate": decision.candidate, "weight_on_bit": decision.weight_on_bit,
                                  "rpm_limit": search.rpm_limit, "rpm_low": search.rpm_low,
                                  "rpm_high": search.rpm_high, "target": search.target,
                                  "event": study.envelope.event, "realizations": search.realizations,
                                  "note": search.note})
            for point in search.evaluated:
                point_rows.append({"candidate": decision.candidate, "weight_on_bit": decision.weight_on_bit,
                                   "rpm": point.rpm, "replicates": point.replicates, "trials": point.trials,
                                   "successes": point.successes, "p_hat": point.p_hat, "low": point.low,
                                   "high": point.high, "classification": point.classification,
                                   "basis": point.basis})
        else:
            stop = decision.decision
            spec_name = decision.scenario
            case = spec_name.split("/", 1)[1] if decision.candidate else spec_name
            precision = (study.scenarios.cases[case].precision or study.scenarios.precision)
            rate_stop = decision.rate_decision
            replicates = max(d.replicates_needed for d in (stop, rate_stop) if d is not None)
            precision_rows.append({
                "candidate": decision.candidate, "scenario": case,
                "events": ", ".join(precision.events) if stop is not None else "",
                "half_width_target": precision.half_width if stop is not None else math.nan,
                "replicates": replicates, "max_replicates": precision.max_replicates,
                "look": max(d.look for d in (stop, rate_stop) if d is not None),
                "stopped": stop.reason if stop is not None else "",
                "achieved_half_width": max(stop.half_widths.values()) if stop is not None and stop.half_widths
                else math.nan,
                "rate_events": ", ".join(precision.rate_events) if rate_stop is not None else "",
                "relative_half_width_target": precision.relative_half_width if rate_stop is not None else math.nan,
                "achieved_relative_half_width": max(rate_stop.half_widths.values())
                if rate_stop is not None and rate_stop.half_widths else math.nan,
                "rate_stopped": rate_stop.reason if rate_stop is not None else ""})
    tables = {}
    if study.envelope is not None and study.envelope.method == "curve":
        rate = isinstance(study.envelope.target, RateTarget)
        bands = BAND_COLUMNS if rate else [c.replace("target_per_hour", "target_probability") for c in BAND_COLUMNS]
        tables["envelope_curve"] = pd.DataFrame(curve_rows, columns=CURVE_TABLE_COLUMNS if rate
                                                else PROBABILITY_CURVE_TABLE_COLUMNS)
        tables["envelope_bands"] = pd.DataFrame(band_rows, columns=bands).astype(
            {"bound_below": float, "bound_above": float})
    elif study.envelope is not None:
        tables["envelope"] = pd.DataFrame(envelope_rows, columns=ENVELOPE_COLUMNS)
        tables["envelope_points"] = pd.DataFrame(point_rows, columns=POINT_COLUMNS)
    if precision_rows:
        tables["precision"] = pd.DataFrame(precision_rows, columns=PRECISION_COLUMNS)
    return tables


def design_review_tables(study, design: pd.DataFrame, results: pd.DataFrame, plan=None) -> dict[str, pd.DataFrame]:
    """Every design-review table the study produces (none for a study without candidates, an
    envelope or precision sampling); ``plan``: the sequential rules' decisions on ``results``,
    when known."""
    tables = {}
    if study.candidates is not None and study.scenarios.cases:
        tables.update(comparison_tables(study, results))
    if (design["sequence"].astype(str) != "").any():
        tables.update(sequential_tables(study, design, results, plan))
    return tables


def scenario_answers(comparison: pd.DataFrame, event: str = "contact_after_burn_in") -> list[str]:
    """One line per candidate and scenario: is it safer than the baseline, by how much."""
    label = EVENT_WORDS[event].short if event in EVENT_WORDS else f"P({event})"
    lines = []
    for row in comparison[comparison["event"] == event].itertuples():
        if row.verdict == "unknown":
            lines.append(f"{row.scenario}: {row.candidate} against {row.baseline}: no pairs to compare")
            continue
        words = {"safer": "is safer than", "riskier": "is riskier than",
                 "indistinguishable": "cannot be told apart from"}[row.verdict]
        lines.append(f"{row.scenario}: {row.candidate} {words} {row.baseline}: {label} {row.p_candidate:.3f} "
                     f"against {row.p_baseline:.3f}, difference {row.difference:+.3f} "
                     f"[{row.ci_low:+.3f}, {row.ci_high:+.3f}] ({row.n_pairs} pairs)")
    return lines
