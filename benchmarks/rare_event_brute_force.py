"""Brute force for the rare-event verification study: plain Monte Carlo of P(contact after
burn-in) for a scenario of configs/rare-events.yaml with many more realizations than the study's
40,000, and the fraction below each subset-simulation level threshold, to check the estimator's
levels one by one (docs/guide/small-probabilities.md).

    python -m benchmarks.rare_event_brute_force rpm-42 --batches 10     # 200,000 realizations

Realizations are drawn with their own seed name (``brute-force/<scenario>``), independent of the
study's plain sample.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pandas as pd

from pipeline.analysis.probabilities import wilson_interval
from pipeline.model.params import MEDIUM_PRESETS, load_params, with_overrides
from pipeline.model.solver import simulate_ensemble
from pipeline.study.sampling import replicate_phases
from pipeline.study.load import load_study
from pipeline.execution.worker import run_settings

BATCH = 20000  # realizations per kernel call: one call holds a batch's states in memory


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="a case of configs/rare-events.yaml")
    parser.add_argument("--batches", type=int, default=10, help=f"batches of {BATCH} realizations")
    parser.add_argument("--study", default="configs/rare-events.yaml")
    args = parser.parse_args(argv)
    study = load_study(args.study)
    case = study.scenarios.cases[args.scenario]
    params = with_overrides(load_params(study.bha_path), {**MEDIUM_PRESETS[case.medium], **case.set})
    sim = study.simulation
    settings = run_settings(sim.model_dump(mode="json"))  # burn_in: auto as the simulate stage reads it
    start, margins, hits = time.perf_counter(), [], 0
    for batch in range(args.batches):
        phases = replicate_phases(study.seed + batch, f"brute-force/{args.scenario}", BATCH, sim.t_end,
                                  params.excitation_collision_frequency)
        q = simulate_ensemble([params] * BATCH, phases, settings).quantities
        hits += int(q.contacted_after_burn_in.sum())
        margins.append(params.derived.collar_clearance - q.r_max_after_burn_in.to_numpy())
    n = args.batches * BATCH
    low, high = wilson_interval(hits, n)
    print(f"{args.scenario}: {hits} of {n} realizations touched after burn-in: P = {hits / n:.3g} "
          f"[{low:.3g}, {high:.3g}] (Wilson 95 %), {time.perf_counter() - start:.0f} s")
    levels = pd.read_parquet(f"data/{study.name}/analysis/rare_event_levels.parquet")
    margin = np.concatenate(margins)
    for row in levels[levels.scenario == args.scenario].itertuples():
        print(f"  level {row.level}: threshold {row.threshold * 1e3:.3f} mm, subset P = {row.probability:.3g}, "
              f"brute force P(margin <= threshold) = {(margin <= row.threshold).mean():.3g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
