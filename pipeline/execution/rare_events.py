"""Rare-event estimates inside the simulate stage: subset simulation (pipeline/execution/subset.py)
on the standard-normal image of a scenario's collision sequence, its limit state the kernel's
margin to the wall (:func:`pipeline.execution.worker.compute_margins`), run through the simulate stage's
executor (and dask cluster) like the design's chunks. Every scenario runs ``rare_event.repeats``
independent repeats; the client writes each repeat's levels and estimate through the store
(``data/<name>/rare_events/``), and a rerun keeps every repeat the store verifies (same design,
code, estimator options and repeat). Pooling the repeats is the analysis' work
(:mod:`pipeline.analysis.rare_events.tables`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Generator

import numpy as np
import pandas as pd

from ..study.sampling import DESIGN_COLUMNS
from .worker import MarginOutput, MarginTask, base_params_from_dict, compute_margins, member_params


#: Subset simulations (repeats, of one scenario or several) that advance together: each chain
#: step of all of them is one batch of kernel runs, 16 x N p0 = 1,600 realizations with the
#: shipped options instead of N p0 = 100 per repeat. One repeat at a time keeps most workers
#: idle and pays a round trip to the workers per N p0 realizations.
#: Sixteen bound what an interrupted run loses (the repeats in flight) and the points held.
LOCKSTEP_SEARCHES = 16


@dataclass
class _Search:
    """One repeat's subset simulation in flight: its scenario's design row and settings, and the
    points it asks to evaluate next."""

    spec: object
    repeat: int
    seed: int
    row: pd.DataFrame
    column: str
    dimension: int  # phases per collision sequence
    steps: Generator
    asked: np.ndarray | None = None  # (n, d) standard normal points


def run_rare_events(study, files, design: pd.DataFrame, digest: str, execute, base: dict, simulation: dict,
                    chunk_size: int, log=print) -> int:
    """Subset simulation for every repeat of every scenario with a ``rare_event`` whose verified
    estimate ``files`` (the store's :class:`~pipeline.store.rare_events.RareEventFiles`) does not
    hold; returns the number of realizations simulated.

    Each repeat's estimate is a pure function of the study seed, the scenario, its estimator
    options and the repeat index k: its level samples come from one SeedSequence of the
    realization seed of ``rare/<scenario>`` with replicate k, the limit state is the margin of
    the kernel run on phases pi Phi(z) (eq. 36 with U = Phi(Z)), and a member's margin does not
    depend on the members run beside it. Up to :data:`LOCKSTEP_SEARCHES` repeats advance
    together, each step of theirs one call of ``execute``; a repeat is written as soon as it is
    done, so an interrupted run keeps the repeats it finished. Files of repeats or scenarios
    the study no longer has are removed.
    """
    from .subset import subset_search
    from ..study.sampling import phase_count, realization_seed
    from ..study.schema import RARE_EVENT_MARGINS

    wanted = set()
    for spec in study.expanded_scenarios():
        if spec.rare_event is not None:
            wanted.update(files.path(spec.name, k) for k in range(spec.rare_event.repeats))
    for path in files.remove_stale(wanted):
        log(f"rare events: removed {path.name} (a repeat or scenario the study no longer has)")
    pending: list[_Search] = []
    for spec in study.expanded_scenarios():
        if spec.rare_event is None:
            continue
        options = spec.rare_event.estimator_options()
        missing = [k for k in range(spec.rare_event.repeats)
                   if files.read(digest, spec.name, options, k, refuse=False) is None]
        if not missing:
            continue
        row = design[design["scenario"] == spec.name].iloc[[0]]
        frequency = float(member_params(base_params_from_dict(base), row.iloc[0],
                                        [c for c in row.columns if c not in DESIGN_COLUMNS])
                          .excitation_collision_frequency)
        dimension = phase_count(simulation["t_end"], frequency)
        log(f"rare event of {spec.name}: subset simulation, {spec.rare_event.samples_per_level} samples per level, "
            f"p0 = {spec.rare_event.p0:g}, {dimension} phases, repeats {', '.join(map(str, missing))} "
            f"of {spec.rare_event.repeats}")
        for k in missing:
            seed = realization_seed(study.seed, "rare", spec.seed_name, -1, k)
            steps = subset_search(dimension, samples_per_level=spec.rare_event.samples_per_level,
                                  p0=spec.rare_event.p0, seed=seed, max_levels=spec.rare_event.max_levels)
            pending.append(_Search(spec, k, int(seed), row, RARE_EVENT_MARGINS[spec.rare_event.event], int(dimension),
                                   steps))

    simulated = 0
    running: list[_Search] = []
    while pending or running:
        while pending and len(running) < LOCKSTEP_SEARCHES:
            search = pending.pop(0)
            search.asked, _ = next(search.steps)  # (points, their level)
            running.append(search)
        margins = _margins_of(running, execute, base, simulation, chunk_size)
        simulated += len(margins)
        offset, still = 0, []
        for search in running:
            count = len(search.asked)
            try:
                search.asked, _ = search.steps.send(margins[offset:offset + count])
                still.append(search)
            except StopIteration as done:
                _write(files, digest, search, done.value, log)
            offset += count
        running = still
    return simulated


def _margins_of(searches: list[_Search], execute, base: dict, simulation: dict, chunk_size: int) -> np.ndarray:
    """The margins of every point the searches ask for, in their order, from one call of
    ``execute``: each search's points in tasks of at most ``chunk_size`` members, each task's
    ``first`` and ``last`` its place among all of them."""
    from scipy import stats

    from .cluster import code_identity

    total = sum(len(search.asked) for search in searches)
    margins = np.full(total, np.nan)
    tasks, start = [], 0
    for search in searches:
        phases = np.pi * stats.norm.cdf(search.asked)  # U = Phi(Z) is uniform: phi = pi U (eq. 36)
        for first in range(0, len(phases), chunk_size):
            batch = phases[first:first + chunk_size]
            tasks.append(MarginTask(start + first, start + first + len(batch) - 1, search.row, base, simulation,
                                    batch, search.column, code_identity()))
        start += len(phases)

    def accept(output: MarginOutput) -> None:
        margins[output.first:output.last + 1] = output.margins

    execute(tasks, accept, compute_margins)
    return margins


def _write(files, digest: str, search: _Search, result, log) -> None:
    """Write one finished repeat's levels and estimate through the store's rare-event ``files``, and say so."""
    spec = search.spec
    summary = {"probability": result.probability, "cov": result.cov, "ci_low": result.ci_low,
               "ci_high": result.ci_high, "evaluations": int(result.evaluations),
               "reached": bool(result.reached), "levels": len(result.levels), "bias_note": result.bias_note,
               "dimension": search.dimension, "seed": search.seed}
    files.write(digest, spec.name, spec.rare_event.estimator_options(), result.to_frame(), summary, search.repeat)
    log(f"rare event of {spec.name}, repeat {search.repeat}: P = {result.probability:.3g} (c.o.v. "
        f"{result.cov:.2f}) from {result.evaluations} realizations in {len(result.levels)} levels")
