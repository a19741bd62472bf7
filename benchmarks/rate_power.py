"""The onset-rate procedure on constructed hazards: how often it reads "not stationary", how often
its interval covers the rate the hazard settles at, and how often it misses it.

What it is for: the automatic burn-in and the stationarity test (``pipeline.analysis.rates``)
are only as good as their power against a hazard that is still moving. Here the first onsets are
drawn from a known hazard (inverse transform of its cumulative hazard; one ``default_rng(seed)``
per seed), cut into the study's sub-windows, and given to
:func:`pipeline.analysis.rates.tables.onset_rate` exactly as the analyze stage does.

- ``rising``: 1.4 per hour at 20 s rising linearly to 4.6 per hour at 620 s, flat after: the
  shape of the 44 rpm hazard of the long-run reference; the late rate is 4.6.
- ``constant``: 3 per hour throughout (the false alarms and the coverage of a stationary hazard).

Run: ``python -m benchmarks.rate_power [seeds]`` (default 100). Prints, per hazard, horizon T,
sub-windows K and members n, the counts of the three outcomes over the seeds.
"""

from __future__ import annotations

import sys

import numpy as np

from pipeline.analysis.rates.tables import onset_rate

SECONDS_PER_HOUR = 3600.0

#: The constructed hazards (rate per hour as a function of t in s) and the rate each settles at.
HAZARDS = {
    "rising": (lambda t: np.interp(t, [20.0, 620.0], [1.4, 4.6]), 4.6),
    "constant": (lambda t: np.full_like(np.asarray(t, dtype=float), 3.0), 3.0),
}


def first_onsets(rng: np.random.Generator, members: int, bounds: np.ndarray, rate_per_hour) -> np.ndarray:
    """(members, K): each member's first onset (s) in its sub-window of ``bounds``, NaN elsewhere,
    drawn from the hazard ``rate_per_hour(t)`` by inverting its cumulative hazard on a fine grid."""
    t_end = float(bounds[-1])
    grid = np.linspace(0.0, t_end, 20001)  # 0.06 s steps at T = 1200 s: far finer than a sub-window
    hazard = rate_per_hour(grid) / SECONDS_PER_HOUR
    cumulative = np.concatenate([[0.0], np.cumsum((hazard[1:] + hazard[:-1]) / 2 * np.diff(grid))])
    unit = rng.exponential(size=members)
    onset = np.where(unit <= cumulative[-1], np.interp(unit, cumulative, grid), np.nan)
    K = len(bounds) - 1
    first = np.full((members, K), np.nan)
    seen = np.isfinite(onset)
    column = np.clip(np.searchsorted(bounds, onset[seen], side="right") - 1, 0, K - 1)
    first[np.flatnonzero(seen), column] = onset[seen]
    return first


def outcomes(hazard: str, t_end: float, sub_windows: int, members: int, seeds: int = 100,
             confidence: float = 0.95) -> dict[str, int]:
    """{not_stationary, covers, misses}: the procedure's verdicts over ``seeds`` seeds (0, 1, ...)."""
    rate_per_hour, late = HAZARDS[hazard]
    bounds = np.arange(sub_windows + 1, dtype=np.float64) * (t_end / sub_windows)
    counts = {"not_stationary": 0, "covers": 0, "misses": 0}
    for seed in range(seeds):
        first = first_onsets(np.random.default_rng(seed), members, bounds, rate_per_hour)
        # the analyze stage's call: automatic burn-in from min(20 s, T/2), nobody censored
        row, _, _ = onset_rate(first, np.full(members, t_end), bounds, confidence, None, min(20.0, t_end / 2))
        if not (row["stationary"] and np.isfinite(row["rate_per_hour"])):
            counts["not_stationary"] += 1
        elif row["ci_low"] <= late <= row["ci_high"]:
            counts["covers"] += 1
        else:
            counts["misses"] += 1
    return counts


def main(argv: list[str]) -> int:
    seeds = int(argv[0]) if argv else 100
    print(f"{'hazard':<9} {'T (s)':>6} {'K':>3} {'n':>5}  not stationary  covers  misses  (of {seeds} seeds)")
    for hazard in HAZARDS:
        for t_end in (120.0, 600.0, 1200.0):
            for members in (512, 2048):
                c = outcomes(hazard, t_end, 12, members, seeds)
                print(f"{hazard:<9} {t_end:>6.0f} {12:>3} {members:>5}  {c['not_stationary']:>14}  "
                      f"{c['covers']:>6}  {c['misses']:>6}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
