"""The analyze stage: results -> probability, quantile, Sobol, convergence and reproduction tables.

Reads the design and the result parts through the store, which refuses a design older than the
study file and results that are incomplete, corrupt or of another design; computes every table
with :func:`pipeline.analysis.study_tables.analyze_tables`; writes them as Parquet under
``data/<study>/analysis/`` with a manifest naming the results and options they were made from
(tables this study does not produce are removed), the headline figures as
``data/<study>/metrics.json`` (``dvc metrics show``) and CSV copies of the convergence and
Sobol tables under ``data/<study>/plots/`` (``dvc plots show``).

Failed members are counted in every table. A scenario, or the Sobol design, whose failed share
exceeds ``analysis.max_failed_fraction`` fails the study loudly (exit status 1) after the
tables are written.
"""

from __future__ import annotations

import pandas as pd

from ..analysis.study_tables import analyze_tables, failure_verdicts, metrics, PLOT_NAMES, plot_tables
from ..analysis.review.sequential import results_plan
from ..model.params import load_params
from ..execution.replay import replay_members
from ..store import StudyStore, display_path


class StudyFailed(RuntimeError):
    """Too many members of a scenario (or of the Sobol design) failed for its statistics to be
    trusted."""


#: A review's report draws each candidate's worst member (largest peak force after the burn-in),
#: up to this many: a drawn trajectory is a PNG of about 0.2 MB.
MAX_WORST_DRAWN = 4


def worst_to_draw(tables: dict[str, pd.DataFrame]) -> list[int]:
    """The realizations a design review's report draws: each candidate's worst by peak force."""
    worst = tables.get("worst_members")
    if worst is None or worst.empty or not (worst["candidate"].astype(str) != "").any():
        return []
    rows = worst[worst["criterion"] == "peak_contact_force_after_burn_in"]
    return [int(r) for r in rows["realization"].head(MAX_WORST_DRAWN)]


def run_analyze(study, study_file, log=print) -> dict[str, pd.DataFrame]:
    """The stage: verify, read, analyze, write; raise StudyFailed above the failure threshold."""
    store = StudyStore(study, study_file)
    with store.lock("bha analyze", log=log):
        design, meta = store.design.read()
        digest = meta["design_hash"]
        planner = results_plan(study, design)
        results = store.results.read(design, digest, planner)
        store.analysis.begin()
        # every repeat of every rare-event estimate of this design and code, verified (else: run
        # bha simulate)
        rare = {spec.name: store.rare_events.read_repeats(digest, spec)
                for spec in study.expanded_scenarios() if spec.rare_event is not None}
        base = load_params(study.bha_path)
        decided = planner.decided_for(results.frame) if planner is not None else None
        tables = analyze_tables(study, results.frame, base, design, rare, store.layout.study_file, decided)
        worst = worst_to_draw(tables)
        if worst:
            # the kernel replays them exactly (pipeline.execution.replay); the report draws them
            log(f"replaying {len(worst)} worst member{'s' if len(worst) != 1 else ''} for the report")
            tables["worst_trajectories"] = replay_members(study, design, worst, base)
        store.analysis.write(tables, {"design_hash": digest, "results_hash": results.digest})
        store.analysis.write_metrics(metrics(tables), plot_tables(tables), PLOT_NAMES)
    over = failure_verdicts(tables["failures"], study.analysis.max_failed_fraction)
    if over:
        raise StudyFailed(f"failed members (non-finite or penetrating the wall) above analysis.max_failed_fraction = "
                          f"{study.analysis.max_failed_fraction:.1%} in {len(over)} of {len(tables['failures'])} "
                          f"groups: {'; '.join(over[:5])}{' ...' if len(over) > 5 else ''}; see "
                          f"{display_path(store.layout.analysis_dir / 'failures.parquet')}")
    return tables
