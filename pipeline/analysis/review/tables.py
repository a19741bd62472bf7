"""The tables of a design review: candidates compared with the baseline on common random numbers,
the operating envelope of each candidate at the rpm lattice's resolution, and where each
precision-sampled scenario stopped.

Contract: :func:`design_review_tables` takes the study, its design and the results the
sequential rules needed (:mod:`pipeline.analysis.review.sequential`) and returns the tables
``comparison`` (probabilities), ``comparison_medians``, ``envelope_curve``, ``envelope_edges``
(a rate target's) and ``envelope_bands`` (the rpm curve, of rates or of probabilities) or
``envelope`` and ``envelope_points`` (a bisection's), and ``precision`` (each only when the study
has what it needs). Pure functions of tables.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ...reference.quantities import in_kN
from ...reference.vocabulary import EVENTS as EVENT_WORDS
from ..intervals import verdict
from .paired import (
    independent_difference_interval,
    paired_difference_interval,
    paired_median_difference,
)
from ..probabilities import event_outcomes, ok_mask
from ..envelope.rate_curve import PROBABILITY, RateCurve, curve_columns
from ..envelope.rate_envelope import RateEnvelope, ranges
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
#: One row per lattice speed of a rate target's envelope: its settled reading at its horizon (the
#: interval at the first looks' Bonferroni level, which classified it) and how it was classified.
CURVE_TABLE_COLUMNS = ["candidate", "weight_on_bit", "event", "target_per_hour", "rpm", "replicates", "horizon_s",
                       "events", "exposure_hours", "rate_per_hour", "ci_low", "ci_high", "burn_in_s", "p_settled",
                       "stationary", "classification", "basis", "path"]
#: The curve table of a probability target: P(event) per lattice speed with its Wilson interval.
PROBABILITY_CURVE_TABLE_COLUMNS = ["candidate", "weight_on_bit", "event", "target_probability",
                                   *curve_columns(PROBABILITY)]
#: One row per edge of a rate target's envelope: where the rate crosses the target, with its
#: interval (pipeline/analysis/envelope/edges.py), and how far its refinement came.
EDGE_COLUMNS = ["candidate", "weight_on_bit", "event", "target_per_hour", "side", "edge_rpm", "edge_low",
                "edge_high", "open_low", "open_high", "below", "above", "points", "window", "members", "events",
                "exposure_hours", "horizon_s", "slope_per_rpm", "lack_of_fit_p", "basis", "status", "consistent",
                "note"]
#: One row per safe range or unsafe band of a rate target's envelope: between edges (their
#: estimates and intervals) or the lattice's ends.
RANGE_COLUMNS = ["candidate", "weight_on_bit", "event", "target_per_hour", "kind", "rpm_from", "rpm_to", "from_low",
                 "from_high", "to_low", "to_high", "open_below", "open_above", "certain", "note"]
#: One row per safe interval or unsafe band of a probability target's curve (rpm; bounds None at the
#: lattice's end).
BAND_COLUMNS = ["candidate", "weight_on_bit", "event", "target_probability", "kind", "rpm_from", "rpm_to",
                "bound_below", "bound_above", "open_below", "open_above", "certain"]
PRECISION_COLUMNS = ["candidate", "scenario", "events", "half_width_target", "replicates", "max_replicates",
                     "look", "stopped", "achieved_half_width", "rate_events", "relative_half_width_target",
                     "rate_members", "rate_max_members", "rate_horizon_s", "achieved_relative_half_width",
                     "rate_stopped", "rate_path"]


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
    """The envelope (its points, and a rate target's edges and ranges; a bisection's limits) and
    the precision table, from the decisions the sequential rules reach on ``results`` (``plan``:
    those decisions when the caller has them, :meth:`.sequential.ResultsPlan.decided_for`)."""
    plan = plan if plan is not None else plan_realizations(study, design, results)
    envelope_rows, point_rows, curve_rows, band_rows, edge_rows = [], [], [], [], []
    precision: dict[tuple[str, str], dict] = {}
    for decision in plan.sequences:
        key = {"candidate": decision.candidate, "weight_on_bit": decision.weight_on_bit}
        if decision.kind == "envelope" and isinstance(decision.decision, dict):
            lattice = study.envelope.rpm
            for event, found in decision.decision.items():
                head = {**key, "event": event, "target_per_hour": found.target}
                curve_rows += _curve_rows(head, found)
                edge_rows += _edge_rows(head, found)
                band_rows += [{**head, **band} for band in ranges(found, lattice.low, lattice.high)]
        elif decision.kind == "envelope" and isinstance(decision.decision, RateCurve):
            curve = decision.decision
            head = {**key, "event": study.envelope.event, "target_probability": curve.target}
            curve_rows += [{**head, **row} for row in curve.table().to_dict("records")]
            for kind, intervals in (("unsafe", curve.bands), ("safe", curve.safe)):
                for band in intervals:
                    band_rows.append({**head, "kind": kind, "rpm_from": band["low"], "rpm_to": band["high"],
                                      "bound_below": band["low_bound"], "bound_above": band["high_bound"],
                                      "open_below": band["open_low"], "open_above": band["open_high"],
                                      "certain": band["certain"]})
        elif decision.kind == "envelope":
            search = decision.decision
            envelope_rows.append({**key, "rpm_limit": search.rpm_limit, "rpm_low": search.rpm_low,
                                  "rpm_high": search.rpm_high, "target": search.target,
                                  "event": study.envelope.event, "realizations": search.realizations,
                                  "note": search.note})
            for point in search.evaluated:
                point_rows.append({**key, "rpm": point.rpm, "replicates": point.replicates, "trials": point.trials,
                                   "successes": point.successes, "p_hat": point.p_hat, "low": point.low,
                                   "high": point.high, "classification": point.classification,
                                   "basis": point.basis})
        else:
            case = decision.scenario.split("/", 1)[1] if decision.candidate else decision.scenario
            row = precision.setdefault((decision.candidate, case), _precision_row(study, decision.candidate, case))
            target = study.scenarios.cases[case].precision or study.scenarios.precision
            if decision.kind == "precision":
                stop = decision.decision
                row.update(events=", ".join(target.events), half_width_target=target.half_width,
                           replicates=stop.replicates_needed, look=stop.look, stopped=stop.reason,
                           achieved_half_width=max(stop.half_widths.values()) if stop.half_widths else math.nan)
            else:
                rule = decision.decision
                row.update(rate_events=", ".join(target.rate_events),
                           relative_half_width_target=target.relative_half_width, rate_members=rule.members,
                           rate_max_members=target.max_replicates, rate_horizon_s=rule.horizon,
                           achieved_relative_half_width=max(rule.half_widths.values()) if rule.half_widths
                           else math.nan, rate_stopped=rule.reason, rate_path=rule.path)
    tables = {}
    if study.envelope is not None and study.envelope.method == "curve":
        if study.envelope.is_rate:
            tables["envelope_curve"] = pd.DataFrame(curve_rows, columns=CURVE_TABLE_COLUMNS)
            tables["envelope_edges"] = pd.DataFrame(_consistency(edge_rows), columns=EDGE_COLUMNS)
            tables["envelope_bands"] = pd.DataFrame(band_rows, columns=RANGE_COLUMNS)
        else:
            tables["envelope_curve"] = pd.DataFrame(curve_rows, columns=PROBABILITY_CURVE_TABLE_COLUMNS)
            tables["envelope_bands"] = pd.DataFrame(band_rows, columns=BAND_COLUMNS).astype(
                {"bound_below": float, "bound_above": float})
    elif study.envelope is not None:
        tables["envelope"] = pd.DataFrame(envelope_rows, columns=ENVELOPE_COLUMNS)
        tables["envelope_points"] = pd.DataFrame(point_rows, columns=POINT_COLUMNS)
    if precision:
        tables["precision"] = pd.DataFrame(list(precision.values()), columns=PRECISION_COLUMNS)
    return tables


def _precision_row(study, candidate: str, case: str) -> dict:
    """A case's precision row before its rules fill it: its full runs fixed at M unless a window
    target samples them."""
    target = study.scenarios.cases[case].precision or study.scenarios.precision
    return {"candidate": candidate, "scenario": case, "events": "", "half_width_target": math.nan,
            "replicates": study.scenarios.replicates, "max_replicates": target.max_replicates, "look": 0,
            "stopped": "", "achieved_half_width": math.nan, "rate_events": "", "relative_half_width_target": math.nan,
            "rate_members": 0, "rate_max_members": 0, "rate_horizon_s": math.nan,
            "achieved_relative_half_width": math.nan, "rate_stopped": "", "rate_path": ""}


def _curve_rows(head: dict, found: RateEnvelope) -> list[dict]:
    rows = []
    for point in found.points:
        r = point.reading
        rows.append({**head, "rpm": point.rpm, "replicates": point.state.members, "horizon_s": point.horizon,
                     "events": r.events, "exposure_hours": r.exposure_hours, "rate_per_hour": r.rate_per_hour,
                     "ci_low": r.ci_low, "ci_high": r.ci_high, "burn_in_s": r.burn_in_s, "p_settled": r.p_settled,
                     "stationary": r.settled, "classification": point.classification, "basis": point.basis,
                     "path": point.path})
    return rows


def _edge_rows(head: dict, found: RateEnvelope) -> list[dict]:
    points = {p.rpm: p for p in found.points}
    rows = []
    for edge in found.edges:
        fit = edge.fit
        window = [points[r] for r in edge.window]
        rows.append({**head, "side": edge.side, "edge_rpm": edge.edge_rpm, "edge_low": edge.edge_low,
                     "edge_high": edge.edge_high, "open_low": bool(fit.open_low) if fit else True,
                     "open_high": bool(fit.open_high) if fit else True, "below": edge.below, "above": edge.above,
                     "points": len(edge.window), "window": ", ".join(f"{r:g}" for r in edge.window),
                     "members": sum(p.state.members for p in window),
                     "events": fit.events if fit else 0, "exposure_hours": fit.exposure_hours if fit else 0.0,
                     "horizon_s": max((p.horizon for p in window), default=math.nan),
                     "slope_per_rpm": fit.slope_per_rpm if fit else math.nan,
                     "lack_of_fit_p": fit.lack_of_fit_p if fit else math.nan, "basis": fit.basis if fit else "",
                     "status": edge.status, "consistent": True, "note": edge.note})
    return rows


def _consistency(rows: list[dict]) -> list[dict]:
    """Each edge against the same candidate's, onset's and side's edge nearest it at the next
    lower weight on bit: more weight on bit lowers the bending stiffness and with it the critical
    speeds, so an edge may stay or move down as the weight rises, not up. An edge whose interval
    lies wholly above the other's is marked ``consistent = False`` and its note says so."""
    out = [{**row, "consistent": row.get("consistent", True)} for row in rows]
    by_key: dict[tuple, list[dict]] = {}
    for row in out:
        by_key.setdefault((row["candidate"], row["event"], row["side"]), []).append(row)
    for group in by_key.values():
        weights = sorted({row["weight_on_bit"] for row in group})
        for lower, higher in zip(weights, weights[1:]):
            before = [row for row in group if row["weight_on_bit"] == lower and math.isfinite(row["edge_rpm"])]
            for row in (r for r in group if r["weight_on_bit"] == higher and math.isfinite(r["edge_rpm"])):
                if not before:
                    continue
                other = min(before, key=lambda r: abs(r["edge_rpm"] - row["edge_rpm"]))
                if row["edge_low"] > other["edge_high"]:
                    row["consistent"] = False
                    row["note"] += (f"; it lies above the edge at {in_kN(lower):g} kN, {other['edge_rpm']:.1f} "
                                    f"[{other['edge_low']:.1f}, {other['edge_high']:.1f}] rpm, beyond both intervals: "
                                    "more weight on bit lowers the stiffness, so the edge should stay or move down")
    return out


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
