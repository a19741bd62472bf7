"""The spread of the subset-simulation estimate over seeds, for a scenario of
configs/rare-events.yaml: its mean against the brute force of benchmarks/rare_event_brute_force.py,
the empirical coefficient of variation against the one the estimator reports, and the plain
Monte Carlo realizations that the empirical c.o.v. would need (docs/guide/small-probabilities.md).

    python -m benchmarks.rare_event_seeds f-0.2 --seeds 10
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy import stats

from pipeline.execution.subset import equivalent_monte_carlo_samples, subset_simulation
from pipeline.model.params import MEDIUM_PRESETS, load_params, with_overrides
from pipeline.model.solver import simulate_ensemble
from pipeline.study.sampling import phase_count
from pipeline.study.load import load_study
from pipeline.execution.worker import run_settings


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="a case of configs/rare-events.yaml with a rare_event")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--study", default="configs/rare-events.yaml")
    args = parser.parse_args(argv)
    study = load_study(args.study)
    case = study.scenarios.cases[args.scenario]
    options = case.rare_event
    params = with_overrides(load_params(study.bha_path), {**MEDIUM_PRESETS[case.medium], **case.set})
    sim = study.simulation
    settings = run_settings(sim.model_dump(mode="json"))  # burn_in: auto as the simulate stage reads it
    column = "r_max_after_burn_in" if options.event == "contact_after_burn_in" else "r_max"

    def margins(z: np.ndarray) -> np.ndarray:
        phases = np.pi * stats.norm.cdf(z)
        q = simulate_ensemble([params] * len(z), list(phases), settings).quantities
        return params.derived.collar_clearance - q[column].to_numpy()

    dimension = phase_count(sim.t_end, params.excitation_collision_frequency)
    start, estimates, reported, spent = time.perf_counter(), [], [], []
    for seed in range(args.seeds):
        # seeds of their own: not the study's estimate, another draw of the same estimator
        result = subset_simulation(margins, dimension, samples_per_level=options.samples_per_level, p0=options.p0,
                                   seed=10_000 + seed, max_levels=options.max_levels)
        estimates.append(result.probability)
        reported.append(result.cov)
        spent.append(result.evaluations)
        print(f"seed {seed}: P = {result.probability:.3g}, c.o.v. {result.cov:.2f}, {len(result.levels)} levels, "
              f"{result.evaluations} realizations", flush=True)
    estimates = np.array(estimates)
    mean, spread = estimates.mean(), estimates.std(ddof=1) / estimates.mean()
    print(f"{args.scenario}: mean P = {mean:.3g} over {args.seeds} seeds (standard error {mean * spread / np.sqrt(args.seeds):.2g}); "
          f"c.o.v. over seeds {spread:.2f}, reported {np.mean(reported):.2f}; {np.mean(spent):.0f} realizations per "
          f"estimate against {equivalent_monte_carlo_samples(mean, spread):.3g} plain ones for the same c.o.v. "
          f"({equivalent_monte_carlo_samples(mean, spread) / np.mean(spent):.1f}x); {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
