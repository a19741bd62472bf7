"""Rare-event estimates inside the simulate stage: subset simulation (pipeline/analysis/subset.py)
on the standard-normal image of a scenario's collision sequence, its limit state the kernel's
margin to the wall (:func:`pipeline.worker.compute_margins`), run through the simulate stage's
executor (and dask cluster) like the design's chunks. Every scenario runs ``rare_event.repeats``
independent repeats; the client writes each repeat's levels and estimate through the store
(``data/<name>/rare_events/``), and a rerun keeps every repeat the store verifies (same design,
code, estimator options and repeat). Pooling the repeats is the analysis' work
(:mod:`pipeline.analysis.rare_events`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .cluster import code_identity
from .sampling import DESIGN_COLUMNS
from .worker import MarginOutput, MarginTask, base_params_from_dict, compute_margins, member_params


def run_rare_events(study, store, design: pd.DataFrame, digest: str, execute, base: dict, simulation: dict,
                    chunk_size: int, log=print) -> int:
    """Subset simulation for every repeat of every scenario with a ``rare_event`` whose verified
    estimate the store does not hold; returns the number of realizations simulated.

    Each repeat's estimate is a pure function of the study seed, the scenario, its estimator
    options and the repeat index k: its level samples come from one SeedSequence of the
    realization seed of ``rare/<scenario>`` with replicate k, the limit state is the margin of
    the kernel run on phases pi Phi(z) (eq. 36 with U = Phi(Z)). A repeat is written as soon as
    it is done, so an interrupted run keeps the repeats it finished. Files of repeats or
    scenarios the study no longer has are removed.
    """
    from scipy import stats

    from .analysis.subset import subset_simulation
    from .sampling import phase_count, realization_seed
    from .study.schema import RARE_EVENT_MARGINS

    simulated = 0
    wanted = set()
    for spec in study.expanded_scenarios():
        if spec.rare_event is not None:
            wanted.update(store.rare_event_path(spec.name, k) for k in range(spec.rare_event.repeats))
    for path in store.remove_stale_rare_events(wanted):
        log(f"rare events: removed {path.name} (a repeat or scenario the study no longer has)")
    for spec in study.expanded_scenarios():
        if spec.rare_event is None:
            continue
        options = spec.rare_event.estimator_options()
        missing = [k for k in range(spec.rare_event.repeats)
                   if store.read_rare_event(digest, spec.name, options, k, refuse=False) is None]
        if not missing:
            continue
        rows = design[design["scenario"] == spec.name]
        row = rows.iloc[[0]]
        frequency = float(member_params(base_params_from_dict(base), row.iloc[0],
                                        [c for c in row.columns if c not in DESIGN_COLUMNS])
                          .excitation_collision_frequency)
        dimension = phase_count(simulation["t_end"], frequency)
        column = RARE_EVENT_MARGINS[spec.rare_event.event]
        calls = []

        def limit_state(z: np.ndarray) -> np.ndarray:
            phases = np.pi * stats.norm.cdf(z)  # U = Phi(Z) is uniform: phi = pi U (eq. 36)
            margins = np.full(len(z), np.nan)
            tasks = [MarginTask(first, min(first + chunk_size, len(z)) - 1, row, base, simulation,
                                phases[first:first + chunk_size], column, code_identity())
                     for first in range(0, len(z), chunk_size)]

            def accept(output: MarginOutput) -> None:
                margins[output.first:output.last + 1] = output.margins

            execute(tasks, accept, compute_margins)
            calls.append(len(z))
            return margins

        log(f"rare event of {spec.name}: subset simulation, {spec.rare_event.samples_per_level} samples per level, "
            f"p0 = {spec.rare_event.p0:g}, {dimension} phases, repeats {', '.join(map(str, missing))} "
            f"of {spec.rare_event.repeats}")
        for k in missing:
            seed = realization_seed(study.seed, "rare", spec.seed_name, -1, k)
            result = subset_simulation(limit_state, dimension, samples_per_level=spec.rare_event.samples_per_level,
                                       p0=spec.rare_event.p0, seed=seed, max_levels=spec.rare_event.max_levels)
            summary = {"probability": result.probability, "cov": result.cov, "ci_low": result.ci_low,
                       "ci_high": result.ci_high, "evaluations": int(result.evaluations),
                       "reached": bool(result.reached), "levels": len(result.levels), "bias_note": result.bias_note,
                       "dimension": int(dimension), "seed": int(seed)}
            store.write_rare_event(digest, spec.name, options, result.to_frame(), summary, k)
            log(f"rare event of {spec.name}, repeat {k}: P = {result.probability:.3g} (c.o.v. {result.cov:.2f}) "
                f"from {result.evaluations} realizations in {len(result.levels)} levels")
        simulated += int(sum(calls))
    return simulated
