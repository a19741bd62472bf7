"""Every analysis table of a study, from its results: the one place where the analyze stage's
work is decided, as pure functions (no files).

:func:`analyze_tables` is the contract: a validated study, its per-realization results and the
base BHA parameters in, a dict of named tables out. The report shows these tables and nothing
it computes itself: the settings it quotes (``settings``: horizon, step, the burn-in actually
used, the collar clearance), which scenarios its per-scenario sections show (``scenarios.shown``),
the precision targets per scenario (``targets``) and the failure counts (``failures``) all come
from here.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..reference.quantities import in_kN
from ..model.solver import RunSettings
from ..reference.paper import Role
from ..reference.vocabulary import HEADLINE_EVENTS
from . import audit, conclusions, convergence, identity, probabilities, sobol, summary, verdicts
from .reproduction import claims, crossing, sustained_whirl
from .envelope import table as envelope
from .review.tables import design_review_tables
from .review.sequential import plan_realizations, settled_views
from .rare_events.tables import rare_event_tables
from .rates.tables import rate_tables

#: The per-scenario sections of a report show at most this many scenarios: a reproduction study
#: has hundreds of generated scenarios, which its own sections show by role.
MAX_SHOWN_SCENARIOS = 16

#: The envelope's default target: P(contact after burn-in) at most 10 %.
ENVELOPE_TARGET = 0.1

TARGET_COLUMNS = ["kind", "scenario", "event", "quantity", "parameter", "estimate", "value", "sample_size",
                  "half_width", "target", "meets_target", "needed_size", "statement"]


def burn_in_used(simulation) -> float:
    """The start of the analysis window, s, as the kernel uses it (``RunSettings.burn_in_time``)."""
    return RunSettings(t_end=simulation.t_end, dt=simulation.dt, burn_in=simulation.window_start).burn_in_time


def settings_table(study, base_params) -> pd.DataFrame:
    """One row: the settings a report quotes (SI)."""
    sim, options = study.simulation, study.analysis
    return pd.DataFrame([{
        "study": study.name, "seed": int(study.seed), "t_end": float(sim.t_end), "dt": float(sim.dt),
        "burn_in": burn_in_used(sim), "burn_in_is_default": sim.burn_in is None,
        "stepping": str(sim.stepping), "max_step": float(sim.max_step),
        "confidence": float(options.confidence), "target_half_width": float(options.target_half_width),
        "max_failed_fraction": float(options.max_failed_fraction),
        "collar_clearance": float(base_params.derived.collar_clearance),
    }])


def scenarios_table(study) -> pd.DataFrame:
    """One row per scenario: how it was generated, and whether the per-scenario sections show it.

    Shown: every scenario when there are at most :data:`MAX_SHOWN_SCENARIOS`; otherwise the named
    cases and the collision-frequency study, up to that many.
    """
    rows = []
    for spec in study.expanded_scenarios():
        law = spec.overrides.get("model.restoring_law", "bending")
        rows.append({"scenario": spec.name, "group": spec.group, "role": spec.role, "medium": spec.medium,
                     "law": law, "parameter": spec.parameter, "value": spec.value, "parameter2": spec.parameter2,
                     "value2": spec.value2, "dt": spec.dt, "stepping": spec.stepping or study.simulation.stepping,
                     "seed_name": spec.seed_name, "replicates": spec.replicates})
    frame = pd.DataFrame(rows, columns=list(summary.SCENARIO_COLUMNS))
    if len(frame) <= MAX_SHOWN_SCENARIOS:
        frame["shown"] = True
    else:
        wanted = (frame["group"] == "") | (frame["role"] == Role.COLLISION_FREQUENCY.value)
        frame["shown"] = wanted & (wanted.cumsum() <= MAX_SHOWN_SCENARIOS)
    return frame


def rate_target_rows(precision: pd.DataFrame | None, rates: pd.DataFrame | None) -> list[dict]:
    """One targets row per case whose onset rates are sampled on rate members: its contact rate's
    relative half-width against the case's relative_half_width (what the verdicts read; a rate
    without an onset has no relative width and says how far below it is known to lie)."""
    if precision is None or rates is None or "rate_members" not in precision:
        return []
    rows = []
    for row in precision[precision["rate_members"] > 0].itertuples():
        scenario = f"{row.candidate}/{row.scenario}" if row.candidate else row.scenario
        for event in str(row.rate_events).split(", "):
            rate = rates[(rates["scenario"] == scenario) & (rates["event"] == event)]
            if rate.empty:
                continue
            r = rate.iloc[0]
            width = float(row.achieved_relative_half_width)
            meets = bool(width <= row.relative_half_width_target)
            if r["events"] == 0 and math.isfinite(r["ci_high"]):
                statement = (f"{int(row.rate_members)} rate members, no onset: the rate is below {r['ci_high']:.2g} "
                             "per hour, which no relative precision describes")
            elif math.isfinite(width):
                statement = (f"{int(row.rate_members)} rate members give a 95 % half-width of {width:.0%} of the rate "
                             f"{'<=' if meets else '>'} target {row.relative_half_width_target:.0%}"
                             + ("" if meets else f" ({row.rate_stopped})"))
            else:
                statement = f"{int(row.rate_members)} rate members: {r['note'] or row.rate_stopped}"
            rows.append({"kind": "rate", "scenario": scenario, "event": event,
                         "estimate": f"{event} rate per hour in {scenario}", "value": float(r["rate_per_hour"]),
                         "sample_size": int(row.rate_members), "half_width": width,
                         "target": float(row.relative_half_width_target), "meets_target": meets,
                         "needed_size": math.nan, "statement": statement})
    return rows


def targets_table(probability_table: pd.DataFrame | None, sobol_table: pd.DataFrame | None, target: float,
                  confidence: float, rare_events: pd.DataFrame | None = None,
                  rate_rows: list[dict] | None = None) -> pd.DataFrame:
    """One row per headline estimate: its half-width against the target, the size that would
    meet it and a sentence (:func:`pipeline.analysis.convergence.meets_target`). Sobol rows whose
    quantity is constant or undefined say so instead.

    A probability that a scenario also estimates by subset simulation (``rare_events``) is judged
    by that estimate's relative precision instead: kind ``rare_event``, ``half_width`` its c.o.v.
    and ``target`` the scenario's ``rare_event.target_cov`` (an absolute half-width of 0.05 says
    nothing of a probability of 1e-5).

    A case whose rates are sampled on rate members (``rate_rows``, :func:`rate_target_rows`) is
    judged by its rates' relative precision instead: its window probabilities are for reference."""
    parts = [pd.DataFrame(rate_rows)] if rate_rows else []
    rated = {row["scenario"] for row in rate_rows or ()}
    rare_keys = set()
    if rare_events is not None and len(rare_events):
        rows = []
        for row in rare_events.itertuples():
            rare_keys.add((str(row.scenario), str(row.event)))
            flagged = bool(row.flagged)
            statement = (f"subset simulation, {row.repeats} repeats: c.o.v. {row.cov:.2g} ({row.cov_source}) "
                         f"{'<=' if row.cov <= row.target_cov else '>'} target {row.target_cov:g}")
            if flagged:
                statement += "; flagged by the level check: no estimate"
            elif not row.reached:
                statement += "; the event was not reached: a bound, not an estimate"
            rows.append({"kind": "rare_event", "scenario": row.scenario, "event": row.event,
                         "estimate": f"P({row.event}) in {row.scenario}", "value": row.probability,
                         "sample_size": row.evaluations, "half_width": row.cov, "target": row.target_cov,
                         "meets_target": bool(row.meets_target) and not flagged, "needed_size": math.nan,
                         "statement": statement})
        parts.append(pd.DataFrame(rows))
    if probability_table is not None and len(probability_table):
        headline = probability_table[probability_table["event"].isin(HEADLINE_EVENTS)
                                     & ~probability_table["scenario"].isin(sorted(rated))]
        covered = [(str(a), str(b)) in rare_keys for a, b in zip(headline["scenario"], headline["event"])]
        headline = headline[~np.asarray(covered, dtype=bool)] if len(headline) else headline
        if len(headline):
            part = convergence.meets_target(headline, target, confidence)
            part.insert(0, "kind", "probability")
            parts.append(part)
    if sobol_table is not None and len(sobol_table):
        status = sobol_table["status"].astype(str)
        estimable = sobol_table[status == "ok"]
        if len(estimable):
            part = convergence.meets_target(estimable, target, confidence)
            part.insert(0, "kind", "sobol")
            parts.append(part)
        rows = []
        for row in sobol_table[status != "ok"].itertuples():
            constant = row.status == "constant"
            rows.append({"kind": "sobol", "quantity": row.quantity, "parameter": row.parameter,
                         "estimate": f"ST of {row.parameter} for {row.quantity}", "value": 0.0 if constant else math.nan,
                         "sample_size": row.n_base, "half_width": 0.0 if constant else math.nan, "target": target,
                         "meets_target": bool(constant), "needed_size": row.n_base if constant else math.nan,
                         "statement": (f"{row.quantity} is constant over the design: no variance to apportion"
                                       if constant else f"{row.quantity}: {row.status}")})
        if rows:
            parts.append(pd.DataFrame(rows))
    if not parts:
        return pd.DataFrame(columns=TARGET_COLUMNS)
    table = pd.concat(parts, ignore_index=True)
    for column in TARGET_COLUMNS:
        if column not in table:
            table[column] = ""
    for column in ("scenario", "event", "quantity", "parameter"):
        table[column] = table[column].fillna("").astype(str)
    return table[TARGET_COLUMNS]


def reproduction_pieces(study, results: pd.DataFrame, scenarios: pd.DataFrame, probability_table: pd.DataFrame):
    """The paper-reproduction tables in two independent pieces and how to join them: the
    crossings (a bootstrap of logistic fits, most of the time) and the rest (envelope, audit,
    the sustained-whirl view the claims read); the claims need both.

    Returns ``(pieces, join)``: ``join([piece() for piece in pieces])`` are the tables (per-point
    summary, crossings, envelope, audit, claims), however and wherever the pieces were run."""
    options = study.analysis
    points = summary.point_summary(results, scenarios, confidence=options.confidence)
    view = summary.scenario_view(points, probability_table)
    t_end = float(study.simulation.t_end)

    def crossings() -> pd.DataFrame:
        return crossing.crossings_table(view, results, seed=study.seed % (2**32), confidence=options.confidence)

    def rest() -> tuple[dict[str, pd.DataFrame], pd.DataFrame]:
        out = {}
        regime = view[view["role"].astype(str) == Role.REGIME_MAP.value]
        if len(regime):
            out["envelope"] = envelope.operating_envelope(regime, target=ENVELOPE_TARGET)
        if (view["role"].astype(str) == Role.TIME_STEP_AUDIT.value).any():
            out["audit"] = audit.timestep_audit(view)
        return out, sustained_whirl.with_sustained_whirl(view, results, t_end, options.confidence)

    def join(computed) -> dict[str, pd.DataFrame]:
        crossings_table, (tables, claims_view) = computed
        # the view holds the sustained-whirl columns already: the claims read no results
        return {"points": points, "crossings": crossings_table, **tables,
                "claims": claims.claims_table(claims_view, crossings_table, results=None, t_end=t_end,
                                              confidence=options.confidence)}

    return [crossings, rest], join


def sobol_tables(study, results: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Sobol indices and their convergence; 'undefined' with the reason when they cannot be had."""
    options, design = study.analysis, study.sensitivity
    names = list(design.parameters)
    members = results[results.kind == "sensitivity"]
    seed = study.seed % (2**32)
    try:
        table = sobol.sobol_table(names, members, list(options.sobol_quantities), confidence=options.confidence,
                                  bootstrap=options.bootstrap, seed=seed)
        conv = pd.concat([convergence.sobol_convergence(names, members, quantity, confidence=options.confidence,
                                                        bootstrap=options.bootstrap, seed=seed)
                          for quantity in options.sobol_quantities], ignore_index=True)
        return {"sobol": table, "convergence_sobol": conv}
    except ValueError as exc:
        # e.g. every replicate of a design point failed: the indices are undefined, say why
        table = pd.DataFrame([{"quantity": q, "parameter": p, "S1": math.nan, "S1_conf": math.nan, "ST": math.nan,
                               "ST_conf": math.nan, "status": f"undefined: {exc}", "aleatory_share": math.nan,
                               "n_base": design.n, "replicates": design.replicates, "n_failed": math.nan}
                              for q in options.sobol_quantities for p in names], columns=sobol.SOBOL_COLUMNS)
        return {"sobol": table}



def analyze_tables(study, results: pd.DataFrame, base_params, design: pd.DataFrame | None = None,
                   rare_estimates: dict | None = None, study_file: str | None = None,
                   plan=None) -> dict[str, pd.DataFrame]:
    """Every analysis table of a study, from its results (and its design, which a design review's
    sequential rules need, and its subset-simulation estimates); ``plan``: the sequential rules'
    decisions on ``results`` when the caller has them (:meth:`.sequential.ResultsPlan.decided_for`).

    The tables that depend on no other table but the probabilities and scenarios are computed
    in independent groups on every core (:func:`pipeline.execution.forking.fork_map`); the tables come back
    in one order whatever the cores."""
    from ..execution.forking import fork_map

    options = study.analysis
    tables: dict[str, pd.DataFrame] = {"settings": settings_table(study, base_params),
                                       "designs": verdicts.designs_table(study, base_params),
                                       "failures": probabilities.failure_counts(results)}
    members = results[results.kind == "scenario"]
    probability_table = scenario_table = None
    if len(members):
        probability_table = probabilities.scenario_probabilities(results, options.confidence,
                                                                 options.target_half_width)
    if study.expanded_scenarios():
        scenario_table = scenarios_table(study)

    def first_contact() -> dict[str, pd.DataFrame]:
        curves = []
        for name in members.scenario.unique():
            curve = probabilities.first_contact_curve(results, study.simulation.t_end, name, options.confidence)
            curve.insert(0, "scenario", name)
            curves.append(curve)
        return {"first_contact": pd.concat(curves, ignore_index=True)}

    # (name, group) in the order the tables are kept; each group returns its tables
    groups: list[tuple[str, object]] = []
    if len(members):
        groups += [
            ("quantiles", lambda: {"quantiles": probabilities.scenario_quantiles(results)}),
            ("convergence", lambda: {"convergence_probability": pd.concat(
                [convergence.probability_convergence(results, event, confidence=options.confidence)
                 for event in HEADLINE_EVENTS], ignore_index=True)}),
            ("first_contact", first_contact)]
    if study.sensitivity is not None:
        groups.append(("sobol", lambda: sobol_tables(study, results)))
    if len(members):
        groups.append(("worst_members", lambda: {"worst_members": verdicts.worst_members(
            results, study_file or f"configs/{study.name}.yaml")}))
    join_reproduction = None
    if study.sweeps or study.grids or study.audit is not None:
        pieces, join_reproduction = reproduction_pieces(study, results, scenario_table.drop(columns="shown"),
                                                        probability_table)
        groups += [("crossings", pieces[0]), ("reproduction", pieces[1])]
    settled = None
    if design is not None:
        if plan is None and (design["sequence"].astype(str) != "").any():
            plan = plan_realizations(study, design, results, parallel=True)  # once, for both groups below
        settled = settled_views(plan) if plan is not None else None
        groups.append(("design_review", lambda: design_review_tables(study, design, results, plan)))
    if rare_estimates:
        groups.append(("rare_events", lambda: rare_event_tables(study, results, rare_estimates, base_params)))
    groups.append(("rates", lambda: rate_tables(study, results, base_params, settled)))
    # the longest groups are handed out first, so that the short ones fill the other cores
    longest_first = sorted(range(len(groups)), key=lambda i: LONGEST_GROUPS.index(groups[i][0])
                           if groups[i][0] in LONGEST_GROUPS else len(LONGEST_GROUPS))
    results_in_order = fork_map([groups[i][1] for i in longest_first])
    computed = {groups[i][0]: result for i, result in zip(longest_first, results_in_order)}  # by group name

    if probability_table is not None:
        tables["probabilities"] = probability_table
    for name, _ in groups:
        if name in AFTER_SCENARIOS and scenario_table is not None and "scenarios" not in tables:
            tables["scenarios"] = scenario_table  # where it always stood: after the Sobol tables
        if name == "crossings":
            continue  # joined with the rest of the reproduction tables
        tables.update(join_reproduction([computed["crossings"], computed["reproduction"]]) if name == "reproduction"
                      else computed[name])
    if study.candidates is not None and "rates" in tables:
        tables["verdicts"] = verdicts.verdict_table(tables["rates"], tables.get("rate_comparison"),
                                                    study.candidates.baseline)
    tables["targets"] = targets_table(tables.get("probabilities"), tables.get("sobol"), options.target_half_width,
                                      options.confidence, tables.get("rare_events"),
                                      rate_target_rows(tables.get("precision"), tables.get("rates")))
    tables["conclusions"] = conclusions.conclusions_table(tables)
    known = identity.scenario_identity(study, base_params, study.simulation.t_end - burn_in_used(study.simulation))
    return {name: identity.with_identity(name, table, known) for name, table in tables.items()}


#: The groups of :func:`analyze_tables` kept after the scenarios table (the order of the tables
#: is the order they are written in).
AFTER_SCENARIOS = ("worst_members", "crossings", "reproduction", "design_review", "rare_events", "rates")

#: The groups of :func:`analyze_tables` that take longest, longest first (measured on the shipped
#: studies: the crossings' bootstrap and the rates take most of the reproduction study's analysis,
#: the sequential decisions and rates most of the design review's).
LONGEST_GROUPS = ("crossings", "design_review", "rates", "reproduction", "first_contact", "rare_events", "sobol")


def failure_verdicts(failures: pd.DataFrame, limit: float) -> list[str]:
    """The scenarios (and the Sobol design, reported as ``sensitivity``) whose failed share
    exceeds ``limit``, each as ``name: share (k of n)``."""
    over = failures[failures["failed_fraction"] > limit]
    return [f"{row.scenario}: {row.failed_fraction:.1%} ({row.n - row.ok} of {row.n})" for row in over.itertuples()]


#: ``dvc metrics show`` prints one column per key: a study with more scenarios than this reports
#: its probabilities in its report and tables only (the reproduction study has hundreds).
MAX_METRIC_SCENARIOS = 20


def metrics(tables: dict[str, pd.DataFrame]) -> dict:
    """The headline numbers for ``dvc metrics show`` / ``dvc metrics diff`` / ``dvc exp show``:
    flat enough to compare experiments side by side (estimates only: the intervals are in the
    analysis tables)."""
    failures = tables["failures"]
    targets = tables["targets"]
    out: dict = {"realizations": int(failures["n"].sum()),
                 "failed_fraction": round(float(1 - failures["ok"].sum() / max(failures["n"].sum(), 1)), 5),
                 "targets_met": int(targets.meets_target.sum()), "targets": int(len(targets))}
    probabilities = tables.get("probabilities")
    if probabilities is not None and probabilities.scenario.nunique() <= MAX_METRIC_SCENARIOS:
        for event in HEADLINE_EVENTS:
            rows = probabilities[probabilities.event == event]
            out[f"P_{event}"] = {str(r.scenario): round(float(r.estimate), 4) for r in rows.itertuples()}
    if "sobol" in tables:
        for row in tables["sobol"].itertuples():
            if row.quantity == "r_max" and math.isfinite(row.ST):
                out.setdefault("ST_r_max", {})[row.parameter] = round(float(row.ST), 3)
    if "claims" in tables:
        claims = tables["claims"]
        out["claims_agree"] = {law: int((rows.verdict == "agrees").sum()) for law, rows in claims.groupby("law")}
    edges = tables.get("envelope_edges")
    if edges is not None and not edges.empty:  # a rate target's edges, each with its interval in the table
        for (candidate, wob), rows in edges.groupby(["candidate", "weight_on_bit"], sort=False):
            for k, row in enumerate(rows.sort_values("edge_rpm").itertuples()):
                if math.isfinite(row.edge_rpm):
                    name = f"{candidate or 'design'}_wob{wob:g}" + (f"_{k + 1}" if len(rows) > 1 else "")
                    out.setdefault("edge_rpm", {})[name] = round(float(row.edge_rpm), 2)
    if "envelope" in tables and "rpm_limit" in tables["envelope"]:  # a design review's (not the grid's)
        for row in tables["envelope"].itertuples():
            if math.isfinite(row.rpm_limit):
                out.setdefault("rpm_limit", {})[f"{row.candidate or 'design'}_wob{row.weight_on_bit:g}"] = float(row.rpm_limit)
    if "rare_events" in tables:
        for row in tables["rare_events"].itertuples():
            out.setdefault("P_subset", {})[str(row.scenario)] = float(f"{row.probability:.4g}")
            out.setdefault("cov_subset", {})[str(row.scenario)] = round(float(row.cov), 3)
    if "comparison" in tables:
        for row in tables["comparison"][tables["comparison"].event == "contact_after_burn_in"].itertuples():
            if math.isfinite(row.difference):
                out.setdefault("difference_contact_after_burn_in", {})[f"{row.candidate}_{row.scenario}"] = \
                    round(float(row.difference), 4)
    rates = tables.get("rates")
    if rates is not None and not rates.empty:
        cases = rates[(rates["case"] != "envelope") & (rates["event"] == "contact")]
        if cases["scenario"].nunique() <= MAX_METRIC_SCENARIOS:
            for row in cases.itertuples():
                if math.isfinite(row.rate_per_hour):
                    out.setdefault("rate_contact_per_hour", {})[str(row.scenario)] = float(f"{row.rate_per_hour:.4g}")
    if "verdicts" in tables:
        for row in tables["verdicts"][tables["verdicts"]["event"] == "contact"].itertuples():
            if math.isfinite(row.ratio):
                out.setdefault("rate_ratio_contact", {})[f"{row.candidate}_{row.case}"] = float(f"{row.ratio:.4g}")
    if "crossings" in tables:
        for row in tables["crossings"].itertuples():
            if math.isfinite(row.estimate):
                out.setdefault("crossing", {})[f"{row.role}_{row.medium}_{row.law}"] = round(float(row.estimate), 2)
    return out


#: Every plot CSV :func:`plot_tables` may write (``data/<study>/plots/<name>.csv``).
PLOT_NAMES = frozenset({"convergence_probability", "sobol", "rate_curve", "rates", "rate_ratio", "rare_events"})


def plot_tables(tables: dict[str, pd.DataFrame]) -> dict[str, pd.DataFrame]:
    """The CSV files ``dvc plots`` draws (their columns stay as they are: a plot template reads them);
    their names are among :data:`PLOT_NAMES`."""
    plots = {}
    if "convergence_probability" in tables:
        conv = tables["convergence_probability"]
        conv = conv.drop(columns=[c for c in identity.IDENTITY_COLUMNS if c in conv.columns])
        plots["convergence_probability"] = conv[conv.event == "contact_after_burn_in"]
    else:
        plots["convergence_probability"] = pd.DataFrame(columns=["scenario", "sample_size", "half_width"])
    if "sobol" in tables:
        table = tables["sobol"].copy()
        table["label"] = table["quantity"] + ": " + table["parameter"]
        plots["sobol"] = table[["label", "quantity", "parameter", "S1", "ST", "ST_conf"]]
    else:
        plots["sobol"] = pd.DataFrame(columns=["label", "ST"])
    # a design review's: the envelope's rate curve, each case's rate and each candidate's rate ratio
    curve = tables.get("envelope_curve")
    if curve is not None and "rate_per_hour" in curve and not curve.empty:
        frame = curve[["candidate", "weight_on_bit", "rpm", "rate_per_hour", "ci_low", "ci_high", "classification"]]
        frame.insert(0, "series", [f"{c or 'design'} at {in_kN(w):g} kN" for c, w in zip(frame.candidate, frame.weight_on_bit)])
        plots["rate_curve"] = frame
    if "verdicts" in tables:
        rows = tables["verdicts"][tables["verdicts"]["event"] == "contact"]
        rated = rows[np.isfinite(rows["rate_per_hour"].astype(float))]
        plots["rates"] = pd.DataFrame({"label": rated["candidate"] + " / " + rated["case"],
                                       "estimate": rated["rate_per_hour"], "low": rated["rate_low"],
                                       "high": rated["rate_high"]})
        rows = rows[np.isfinite(rows["ratio"].astype(float))]
        plots["rate_ratio"] = pd.DataFrame({"label": rows["candidate"] + " / " + rows["case"],
                                            "estimate": rows["ratio"], "low": rows["ratio_low"],
                                            "high": rows["ratio_high"], "verdict": rows["verdict"]})
    if "rare_events" in tables:
        rare = tables["rare_events"]
        plots["rare_events"] = pd.DataFrame({"label": rare["scenario"], "estimate": rare["probability"],
                                             "low": rare["ci_low"], "high": rare["ci_high"], "cov": rare["cov"]})
    return plots
