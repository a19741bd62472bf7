"""Adaptive against fixed stepping where collars chatter on the wall (docs/model.md section 5.1):
paired differences of the contact statistics against fixed dt, for adaptive stepping at dt and
fixed stepping at dt/2, with common random numbers.

Run: ``python -m benchmarks.chatter_statistics [members]`` (default 512). Prints, per rpm, the
wall time of each run and per quantity the mean paired difference +- its standard error, and
the reference's mean and the medians.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from pipeline.model import RunSettings, load_params, simulate_ensemble
from pipeline.model.params import with_overrides
from pipeline.study.sampling import replicate_phases

QUANTITIES = ("contact_time_fraction_after_burn_in", "impact_count_after_burn_in", "r_max_after_burn_in",
              "v_max", "peak_contact_force_after_burn_in")


def main(members: int = 512) -> None:
    base = load_params("configs/bha.yaml")
    for rpm in (60.0, 75.0):  # collars on the wall about 35 % and 50 % of the window
        params = with_overrides(base, {"operation.rpm": rpm}, source="chatter benchmark")
        phases = replicate_phases(11, "bias", members, 60.0, params.excitation_collision_frequency)
        runs = {}
        for name, stepping, dt in (("fixed", "fixed", 1e-4), ("fixed/2", "fixed", 5e-5), ("adaptive", "adaptive", 1e-4)):
            start = time.perf_counter()
            settings = RunSettings(t_end=60.0, dt=dt, burn_in=20.0, stepping=stepping)
            runs[name] = simulate_ensemble(params, phases, settings, threads=2).quantities
            print(rpm, name, f"{time.perf_counter() - start:.1f} s", flush=True)
        reference = runs["fixed"]
        for column in QUANTITIES:
            for name in ("fixed/2", "adaptive"):
                d = (runs[name][column] - reference[column]).to_numpy()
                print(f"  {column:38s} {name:9s} {d.mean():+.4g} +- {d.std(ddof=1) / np.sqrt(members):.2g} "
                      f"(ref mean {reference[column].mean():.4g}, median {reference[column].median():.4g} "
                      f"vs {runs[name][column].median():.4g})")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 512)
