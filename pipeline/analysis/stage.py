"""The analyze stage: results Parquet -> probability, quantile, Sobol and convergence tables.

Reads the design and the result parts (pandas and pyarrow only), refuses results that belong
to another design, and writes every table as Parquet under ``data/<study>/analysis/``, the
headline figures as ``data/<study>/metrics.json`` (``dvc metrics show``) and CSV copies of the
convergence and Sobol tables under ``data/<study>/plots/`` (``dvc plots show``). Members that
failed are counted in every table; a study whose failed share exceeds
``analysis.max_failed_fraction`` fails loudly after writing them.
"""

from __future__ import annotations

import json
import math

import pandas as pd

from ..io import read_metadata, write_parquet
from ..model.params import ConfigError
from . import convergence, probabilities, sobol

#: The events whose probabilities the headline metrics and targets speak about: steady contact
#: (after burn-in) and the backward whirl that matters for drilling (on the wall).
HEADLINE_EVENTS = ("contact_after_burn_in", "backward_whirl_in_contact")


class StudyFailed(RuntimeError):
    """Too many members of the study diverged for its statistics to be trusted."""


def check_design_hash(study, results: pd.DataFrame) -> str:
    expected = read_metadata(study.design_path).get("design_hash")
    found = sorted(set(results["design_hash"].unique()))
    if found != [expected]:
        raise ConfigError(str(study.results_dir), f"results were computed for design {found}, the current design is "
                          f"{expected}: run `bha simulate` again", "analysis")
    return expected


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
    from . import reproduction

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


def metrics(study, tables: dict[str, pd.DataFrame], run: dict | None) -> dict:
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
    if run:
        out["simulate_wall_seconds"] = round(run.get("wall_seconds", 0.0), 1)
    return out


def run_analysis(study) -> dict[str, pd.DataFrame]:
    """The stage: read, check, analyze, write; raise StudyFailed above the failure threshold."""
    from ..io import read_design
    from ..simulate import read_results

    design = read_design(study)
    results = read_results(study, design)
    digest = check_design_hash(study, results)
    tables = analyze_tables(study, results)
    run_path = study.data_dir / "simulate.json"
    run = json.loads(run_path.read_text()) if run_path.exists() else None
    if run:
        tables["run"] = pd.DataFrame([{k: run[k] for k in ("wall_seconds", "kernel_seconds", "realizations", "chunks", "workers")}])
    out = study.analysis_dir
    for name, table in tables.items():
        write_parquet(table, out / f"{name}.parquet", {"kind": f"analysis/{name}", "design_hash": digest})
    plots = study.data_dir / "plots"
    plots.mkdir(parents=True, exist_ok=True)
    if "convergence_probability" in tables:
        conv = tables["convergence_probability"]
        conv[conv.event == "contact_after_burn_in"].to_csv(plots / "convergence_probability.csv", index=False)
    else:
        pd.DataFrame(columns=["scenario", "sample_size", "half_width"]).to_csv(plots / "convergence_probability.csv", index=False)
    if "sobol" in tables:
        table = tables["sobol"].copy()
        table["label"] = table["quantity"] + ": " + table["parameter"]
        table[["label", "quantity", "parameter", "S1", "ST", "ST_conf"]].to_csv(plots / "sobol.csv", index=False)
    else:
        pd.DataFrame(columns=["label", "ST"]).to_csv(plots / "sobol.csv", index=False)
    (study.data_dir / "metrics.json").write_text(json.dumps(metrics(study, tables, run), indent=2))
    failed = float(1 - tables["failures"]["ok"].sum() / max(tables["failures"]["n"].sum(), 1))
    if failed > study.analysis.max_failed_fraction:
        raise StudyFailed(f"{failed:.1%} of the realizations failed (non-finite or penetrating the wall), more than "
                          f"analysis.max_failed_fraction = {study.analysis.max_failed_fraction:.1%}; see "
                          f"{out / 'failures.parquet'}")
    return tables
