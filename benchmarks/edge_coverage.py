"""The edge rule on constructed rate curves with known crossings: how often the edge's interval
covers the true crossing, how wide it is, and what it costs.

What it is for: :mod:`pipeline.analysis.envelope.rate_envelope` reads an edge and its interval
from the lattice speeds around a crossing. Here the members' first onsets are drawn from a known
hazard, rate(rpm, t) = target exp(slope (rpm - crossing)) g(t), and the rule is replayed on them
exactly as the simulate and analyze stages replay it on a study's results: the design review's
lattice (30-60 rpm at 1 rpm), first looks of 16 members up to 64, members run to 1600 s (3200 and
6400 s where a rate has not settled, read at 800 or 400 s where most touch before the late half)
with 100 s sub-windows, edges refined to +-0.5 rpm with at most 256 members a speed, target 1 per
hour. ``g`` is 1 (a settled hazard) or a start-up ramp from 0 at 20 s to 1 at 800 s (a hazard
still rising for ten minutes, as at the design review's edges). The crossing of each seed is
drawn uniformly in [41, 42) rpm, so that it falls anywhere between two lattice speeds. One
``default_rng(seed)`` per seed and speed: a member's onset is the same at every horizon, as a
continued member's is.

Run: ``python -m benchmarks.edge_coverage [seeds]`` (default 100). Prints, per slope and ramp,
the seeds whose interval covers the crossing, whose half-width is at most 0.5 rpm, whose rule
found exactly one edge, and the median members and half-width.
"""

from __future__ import annotations

import sys
from functools import lru_cache

import numpy as np

from pipeline.analysis.envelope.rate_envelope import horizon_levels, search_rate_envelope
from pipeline.analysis.rates.settled import settled_rate

from .rate_power import first_matrix, onset_times

LATTICE = tuple(float(r) for r in range(30, 61))
TARGET = 1.0  # per hour
SUB_WINDOW = 100.0  # s
HORIZONS = horizon_levels(400.0, 6400.0)
FIRST_LEVEL = HORIZONS.index(1600.0)
STUDY = dict(batch=16, max_replicates=64, edge_resolution=0.5, edge_max_replicates=256)
#: The start-up ramps: g(t), the share of the settled hazard at t (s).
RAMPS = {
    "settled": lambda t: np.where(t < 20.0, 0.0, 1.0),
    "ramp to 800 s": lambda t: np.interp(t, [20.0, 800.0], [0.0, 1.0]),
}
SLOPES = (0.7, 1.0, 1.2)


def reader(seed: int, slope: float, crossing: float, ramp):
    """The rule's reader on constructed members: (rpm, horizon, n, confidence) -> settled rate."""

    @lru_cache(maxsize=None)
    def members(rpm: float) -> np.ndarray:
        rate = TARGET * np.exp(slope * (rpm - crossing))
        rng = np.random.default_rng([seed, int(round(rpm * 1000))])
        return onset_times(rng, STUDY["edge_max_replicates"], HORIZONS[-1], lambda t: rate * ramp(t))

    def read(rpm: float, horizon: float, n: int, confidence: float):
        bounds = np.arange(0.0, horizon + SUB_WINDOW / 2, SUB_WINDOW)
        return settled_rate(first_matrix(members(rpm)[:n], bounds), np.full(n, horizon), bounds, confidence)

    return read


def outcomes(slope: float, ramp: str, seeds: int = 100) -> dict:
    """Counts over seeds 0 .. seeds-1: covers, within (half-width <= resolution), one_edge; and
    the median members and half-width."""
    covers = within = one = 0
    members, widths = [], []
    for seed in range(seeds):
        crossing = 41.0 + np.random.default_rng([seed, 7]).random()
        envelope = search_rate_envelope(LATTICE, reader(seed, slope, crossing, RAMPS[ramp]), TARGET,
                                        STUDY["batch"], STUDY["max_replicates"], HORIZONS, STUDY["edge_resolution"],
                                        STUDY["edge_max_replicates"], first_level=FIRST_LEVEL)
        edges = [e for e in envelope.edges if e.fit is not None]
        one += len(envelope.edges) == 1
        edge = min(edges, key=lambda e: abs(e.edge_rpm - crossing)) if edges else None
        if edge is not None:
            covers += edge.edge_low <= crossing <= edge.edge_high
            within += edge.fit.half_width <= STUDY["edge_resolution"]
            widths.append(edge.fit.half_width)
        members.append(envelope.realizations)
    return {"covers": covers, "within": within, "one_edge": one, "members": float(np.median(members)),
            "half_width": float(np.median(widths)) if widths else float("nan")}


def main(argv: list[str]) -> int:
    seeds = int(argv[0]) if argv else 100
    print(f"{'slope':>5} {'hazard':<14} covers  +-0.5 rpm  one edge  median members  median half-width "
          f"(of {seeds} seeds)")
    for ramp in RAMPS:
        for slope in SLOPES:
            c = outcomes(slope, ramp, seeds)
            print(f"{slope:>5.1f} {ramp:<14} {c['covers']:>6}  {c['within']:>9}  {c['one_edge']:>8}  "
                  f"{c['members']:>14.0f}  {c['half_width']:>17.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
