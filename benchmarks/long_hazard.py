"""The first-contact hazard beside an edge of the design review, read over successive windows of
one long run: how far past the rate members' horizons it keeps moving.

What it is for: the settled rule (pipeline/analysis/rates/settled.py) reads a rate over the late
half of a horizon once the quarter before agrees with it. A hazard that creeps by 15-40 % per
doubling of the horizon passes that check with tens of onsets. Here members of the design review
(its study seed, its envelope's collision sequences: replicate k of every speed and candidate
sees the same phases as there) run to ``--t-end`` seconds and stop at their first contact after
the burn-in, as the envelope's rate members do; the onsets are counted per window [T/2, T] of
each doubling of T, members free of contact at its start, and the edge where the contact rate
crosses 1 per hour is read from each window's rates (pipeline.analysis.envelope.edges.fit_edge).

Run: ``python -m benchmarks.long_hazard [--candidate paper-bha] [--wob 20000] [--rpm 40,41,42]
[--members 256] [--t-end 9600]`` (about 40 s of kernel at the defaults). Prints, per speed, the
onsets, member-hours and rate of each window, then the edge of each window.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from pipeline.analysis.envelope.edges import fit_edge
from pipeline.analysis.rates.settled import settled_rate
from pipeline.analysis.rates.tables import first_occurrence
from pipeline.model import RunSettings, load_params, simulate_ensemble
from pipeline.model.params import MEDIUM_PRESETS, with_overrides
from pipeline.model.solver import sub_window_column
from pipeline.study.load import load_study
from pipeline.study.sampling import phases_from_seed, realization_seed

STUDY = "configs/design-review.yaml"
SUB_WINDOW = 100.0  # s, the design review's
FIRST_WINDOW = 1200.0  # s: the windows are [T/2, T] for T = 1200, 2400, ... up to --t-end


def onsets(candidate: str, wob: float, rpm: float, members: int, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """((members, K) first contacts in sub-windows of 100 s, their bounds) of the design review's
    envelope members at one speed, run to ``t_end`` and stopping at their first contact."""
    study = load_study(STUDY)
    overrides = {**MEDIUM_PRESETS[study.envelope.medium], **study.candidate_overrides()[candidate],
                 **study.envelope.set, "operation.rpm": rpm, "operation.weight_on_bit": wob}
    params = with_overrides(load_params(study.bha_path), overrides, source="benchmarks.long_hazard")
    seeds = [realization_seed(study.seed, "envelope", f"envelope/wob={wob:g}", -1, r) for r in range(members)]
    phases = [phases_from_seed(seed, t_end, params.excitation_collision_frequency) for seed in seeds]
    K = int(round(t_end / SUB_WINDOW))
    settings = RunSettings(t_end=t_end, dt=study.simulation.dt, stepping="adaptive", max_step=study.simulation.max_step,
                           sub_windows=K, retire_at="contact")
    table = simulate_ensemble(params, phases, settings).quantities
    first = first_occurrence(np.stack([table[sub_window_column(k, "first_contact_time")].to_numpy(float)
                                       for k in range(K)], axis=1))
    return first, settings.sub_window_bounds


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.long_hazard")
    parser.add_argument("--candidate", default="paper-bha")
    parser.add_argument("--wob", type=float, default=20000.0)
    parser.add_argument("--rpm", default="40,41,42")
    parser.add_argument("--members", type=int, default=256)
    parser.add_argument("--t-end", type=float, default=9600.0)
    args = parser.parse_args(argv)
    speeds = [float(r) for r in args.rpm.split(",")]
    windows = []
    T = FIRST_WINDOW
    while T <= args.t_end:
        windows.append(T)
        T *= 2
    readings = {}
    for rpm in speeds:
        first, bounds = onsets(args.candidate, args.wob, rpm, args.members, args.t_end)
        for T in windows:
            K = int(round(T / SUB_WINDOW))
            got = settled_rate(first[:, :K], np.full(len(first), T), bounds[:K + 1])
            readings[(rpm, T)] = got
            print(f"{args.candidate} {args.wob / 1e3:g} kN {rpm:g} rpm, [{T / 2:g}, {T:g}] s: {got.events} onsets in "
                  f"{got.exposure_hours:.1f} member-hours, {got.rate_per_hour:.3g} per hour", flush=True)
    for T in windows:
        fit = fit_edge(speeds, [readings[(r, T)].events for r in speeds],
                       [readings[(r, T)].exposure_hours for r in speeds], 1.0)
        print(f"edge at 1 per hour over [{T / 2:g}, {T:g}] s: {fit.edge_rpm:.1f} [{fit.edge_low:.1f}, "
              f"{fit.edge_high:.1f}] rpm ({fit.basis})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
