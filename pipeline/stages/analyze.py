"""The analyze stage: results -> probability, quantile, Sobol and convergence tables.

Reads the design and the result parts through the store, which refuses a design older than the
study file and results that are incomplete, corrupt or of another design. Writes every table
as Parquet under ``data/<study>/analysis/`` with a manifest naming the results and options it
was made from (tables this study does not produce are removed), the headline figures as
``data/<study>/metrics.json`` (``dvc metrics show``) and CSV copies of the convergence and
Sobol tables under ``data/<study>/plots/`` (``dvc plots show``).

Failed members are counted in every table. A scenario, or the Sobol design, whose failed share
exceeds ``analysis.max_failed_fraction`` fails the study loudly (exit status 1) after the
tables are written.
"""

from __future__ import annotations

import math

import pandas as pd

from ..analysis import convergence, probabilities, sobol
from ..store import StudyStore

#: The events whose probabilities the headline metrics and targets speak about: steady contact
#: (after burn-in) and the backward whirl that matters for drilling (on the wall).
HEADLINE_EVENTS = ("contact_after_burn_in", "backward_whirl_in_contact")


class StudyFailed(RuntimeError):
    """Too many members of the study diverged for its statistics to be trusted."""


def targets_table(probability_table: pd.DataFrame, sobol_table: pd.DataFrame | None, target: float, confidence: float) -> pd.DataFrame:
    """One row per headline estimate: its half-width against the target, in words."""
    rows = []
    level = f"{confidence:.0%}"
    for row in probability_table[probability_table.event.isin(HEADLINE_EVENTS)].itertuples():
        hw = float(row.half_width)
        needed = int(math.ceil(row.trials * (hw / target) ** 2)) if hw > target else row.trials
        met = bool(hw <= target)
        statement = (f"P({row.event}) in {row.scenario}: M = {row.trials} gives a {level} half-width of {hw:.3f} "
                     + ("<= target {:.3f}".format(target) if met else f"> target {target:.3f}: about {needed} realizations needed"))
        rows.append({"estimate": f"P({row.event}) {row.scenario}", "value": float(row.estimate), "half_width": hw,
                     "target": target, "meets_target": met, "statement": statement})
    if sobol_table is not None and len(sobol_table):
        for row in sobol_table.itertuples():
            if str(row.status).startswith("undefined"):
                rows.append({"estimate": f"ST {row.quantity} {row.parameter}", "value": float("nan"), "half_width": float("nan"),
                             "target": target, "meets_target": False, "statement": f"{row.quantity}: {row.status}"})
                continue
            if row.status == "constant":
                rows.append({"estimate": f"ST {row.quantity} {row.parameter}", "value": 0.0, "half_width": 0.0,
                             "target": target, "meets_target": True,
                             "statement": f"{row.quantity} is constant over the design: no variance to apportion"})
                continue
            hw = float(row.ST_conf)
            met = bool(hw <= target)
            needed = int(2 ** math.ceil(math.log2(max(row.n_base * (hw / target) ** 2, 1)))) if not met else int(row.n_base)
            statement = (f"ST of {row.parameter} for {row.quantity}: N = {row.n_base} gives a {level} half-width of {hw:.3f} "
                         + ("<= target {:.3f}".format(target) if met else f"> target {target:.3f}: about N = {needed} needed"))
            rows.append({"estimate": f"ST {row.quantity} {row.parameter}", "value": float(row.ST), "half_width": hw,
                         "target": target, "meets_target": met, "statement": statement})
    return pd.DataFrame(rows, columns=["estimate", "value", "half_width", "target", "meets_target", "statement"])


def analyze_tables(study, results: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Every analysis table of a study, from its results (pure: no files)."""
    options = study.analysis
    tables: dict[str, pd.DataFrame] = {}
    scenarios = results[results.kind == "scenario"]
    tables["failures"] = probabilities.failure_counts(results)
    if len(scenarios):
        tables["probabilities"] = probabilities.scenario_probabilities(results, options.confidence, options.target_half_width)
        tables["quantiles"] = probabilities.scenario_quantiles(results)
        tables["convergence_probability"] = pd.concat(
            [convergence.probability_convergence(results, event, confidence=options.confidence) for event in HEADLINE_EVENTS],
            ignore_index=True)
        curves = []
        for name in scenarios.scenario.unique():
            curve = probabilities.first_contact_curve(results, study.simulation.t_end, name)
            curve.insert(0, "scenario", name)
            curves.append(curve)
        tables["first_contact"] = pd.concat(curves, ignore_index=True)
    sobol_table = None
    if study.sensitivity is not None:
        names = list(study.sensitivity.parameters)
        sensitivity = results[results.kind == "sensitivity"]
        try:
            sobol_table = sobol.sobol_table(names, sensitivity, list(options.sobol_quantities), confidence=options.confidence,
                                            bootstrap=options.bootstrap, seed=study.seed % (2**32))
            tables["convergence_sobol"] = pd.concat(
                [convergence.sobol_convergence(names, sensitivity, quantity, confidence=options.confidence,
                                               bootstrap=options.bootstrap, seed=study.seed % (2**32))
                 for quantity in options.sobol_quantities], ignore_index=True)
        except ValueError as exc:
            # e.g. every replicate of a design point failed: the indices are undefined, say why
            sobol_table = pd.DataFrame([{"quantity": q, "parameter": p, "S1": float("nan"), "S1_conf": float("nan"),
                                         "ST": float("nan"), "ST_conf": float("nan"), "status": f"undefined: {exc}",
                                         "aleatory_share": float("nan"), "n_base": study.sensitivity.n,
                                         "replicates": study.sensitivity.replicates}
                                        for q in options.sobol_quantities for p in names])
        tables["sobol"] = sobol_table
    specs = study.expanded_scenarios()
    if specs:
        tables["scenarios"] = scenarios_table(study)
    if study.sweeps or study.grids or study.audit is not None:
        tables.update(reproduction_tables(study, results, tables["scenarios"]))
    tables["targets"] = targets_table(tables.get("probabilities", pd.DataFrame(columns=["event"])), sobol_table,
                                      options.target_half_width, options.confidence)
    return tables


def scenarios_table(study) -> pd.DataFrame:
    """One row per scenario: how it was generated (group, swept keys, law, medium, dt)."""
    rows = []
    for spec in study.expanded_scenarios():
        law = spec.overrides.get("model.restoring_law", "bending")
        rows.append({"scenario": spec.name, "group": spec.group, "medium": spec.medium, "law": law,
                     "parameter": spec.parameter, "value": spec.value, "parameter2": spec.parameter2,
                     "value2": spec.value2, "dt": spec.dt, "seed_name": spec.seed_name, "replicates": spec.replicates})
    return pd.DataFrame(rows)


def reproduction_tables(study, results: pd.DataFrame, scenarios: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """The paper-reproduction tables: per-point summary, crossings, envelope, audit, claims."""
    from ..analysis import reproduction

    options = study.analysis
    out: dict[str, pd.DataFrame] = {}
    points = reproduction.point_summary(results, scenarios, confidence=options.confidence)
    out["points"] = points
    crossings = reproduction.crossings_table(points, results, seed=study.seed % (2**32))
    out["crossings"] = crossings
    regime = points[points.group == "regime"]
    if len(regime):
        out["envelope"] = reproduction.operating_envelope(regime, target=0.1)
    if (points.group == "audit").any():
        out["audit"] = reproduction.timestep_audit(points, results)
    out["claims"] = reproduction.claims_table(points, crossings)
    return out


def metrics(study, tables: dict[str, pd.DataFrame]) -> dict:
    """The headline numbers, nested for ``dvc metrics show``."""
    out: dict = {"realizations": int(tables["failures"]["n"].sum()),
                 "failed_fraction": float(1 - tables["failures"]["ok"].sum() / max(tables["failures"]["n"].sum(), 1))}
    if "probabilities" in tables and tables["probabilities"].scenario.nunique() <= 20:
        table = tables["probabilities"]
        for row in table[table.event.isin(HEADLINE_EVENTS + ("contact", "backward_whirl"))].itertuples():
            out.setdefault(row.scenario, {})[f"P_{row.event}"] = {
                "estimate": round(float(row.estimate), 4), "ci_low": round(float(row.ci_low), 4), "ci_high": round(float(row.ci_high), 4)}
    if "claims" in tables:
        counts = tables["claims"].groupby(["law", "verdict"]).size()
        out["claims"] = {law: {verdict: int(n) for (l, verdict), n in counts.items() if l == law} for law in counts.index.get_level_values(0).unique()}
    if "sobol" in tables:
        for row in tables["sobol"].itertuples():
            if math.isfinite(row.ST):
                out.setdefault("sobol_ST", {}).setdefault(row.quantity, {})[row.parameter] = round(float(row.ST), 4)
    targets = tables["targets"]
    out["targets_met"] = f"{int(targets.meets_target.sum())} of {len(targets)}"
    return out


def failure_verdicts(failures: pd.DataFrame, limit: float) -> list[str]:
    """The scenarios (and the Sobol design, reported as ``sensitivity``) whose failed share
    exceeds ``limit``, each as ``name: share (k of n)``."""
    over = failures[failures["failed_fraction"] > limit]
    return [f"{row.scenario}: {row.failed_fraction:.1%} ({row.n - row.ok} of {row.n})" for row in over.itertuples()]


def plot_tables(tables: dict[str, pd.DataFrame]) -> dict[str, pd.DataFrame]:
    """The CSV files ``dvc plots`` draws."""
    plots = {}
    if "convergence_probability" in tables:
        conv = tables["convergence_probability"]
        plots["convergence_probability"] = conv[conv.event == "contact_after_burn_in"]
    else:
        plots["convergence_probability"] = pd.DataFrame(columns=["scenario", "sample_size", "half_width"])
    if "sobol" in tables:
        table = tables["sobol"].copy()
        table["label"] = table["quantity"] + ": " + table["parameter"]
        plots["sobol"] = table[["label", "quantity", "parameter", "S1", "ST", "ST_conf"]]
    else:
        plots["sobol"] = pd.DataFrame(columns=["label", "ST"])
    return plots


def run_analyze(study, study_file, log=print) -> dict[str, pd.DataFrame]:
    """The stage: verify, read, analyze, write; raise StudyFailed above the failure threshold."""
    store = StudyStore(study, study_file)
    with store.lock("bha analyze", log=log):
        design, meta = store.read_design()
        digest = meta["design_hash"]
        results = store.read_results(design, digest)
        store.begin_analysis()
        tables = analyze_tables(study, results.frame)
        store.write_analysis(tables, {"design_hash": digest, "results_hash": results.digest})
        store.write_metrics(metrics(study, tables), plot_tables(tables))
    over = failure_verdicts(tables["failures"], study.analysis.max_failed_fraction)
    if over:
        raise StudyFailed(f"failed members (non-finite or penetrating the wall) above analysis.max_failed_fraction = "
                          f"{study.analysis.max_failed_fraction:.1%} in {len(over)} of {len(tables['failures'])} "
                          f"groups: {'; '.join(over[:5])}{' ...' if len(over) > 5 else ''}; see "
                          f"{store.analysis_dir.relative_to(store.root) / 'failures.parquet'}")
    return tables
