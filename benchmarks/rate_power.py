"""The onset-rate procedures on constructed hazards: how often they read "not stationary" (or
"not settled"), how often their interval covers the rate the hazard settles at, and how often
they miss it.

What it is for: a rate is only as good as its procedure's power against a hazard that is still
moving. Here the first onsets are drawn from a known hazard (inverse transform of its cumulative
hazard; one ``default_rng(seed)`` per seed), cut into the study's sub-windows, and given to the
analyze stage's own procedures:

1. :func:`pipeline.analysis.rates.tables.onset_rate`, the automatic burn-in (the earliest
   sub-window boundary the stationarity tests accept, by T/3) that the full runs of a study use:

   - ``rising``: 1.4 per hour at 20 s rising linearly to 4.6 per hour at 620 s, flat after: the
     shape of the 44 rpm hazard of the long-run reference; the late rate is 4.6;
   - ``constant``: 3 per hour throughout (the false alarms and the coverage of a stationary hazard).

2. :func:`pipeline.analysis.rates.precision.settled_precision`, the settled rule of the rate
   members (the design review's cases and envelope points): members run to 1600 s, the rate read
   over the late half and checked against the quarter before; while they disagree, twice the
   members once, then twice the horizon, up to 6400 s (:mod:`pipeline.analysis.rates.settled`), on
   the ramps of an edge:

   - ``rising to 800 s``: 0 at 20 s rising linearly to 1 per hour at 800 s, flat after (a hazard
     still rising for ten minutes after the start-up, as at the design review's edges);
   - ``falling to 250 s``: 10 per hour at 20 s falling linearly to 0.8 per hour at 250 s, flat
     after (a start-up overshoot that touches many collars early);
   - ``constant``: 1 per hour (the false alarm: the first check rejects a constant hazard);

   at the members that give 25, 50 and 100 onsets in the late half of 1600 s at the settled rate
   (the counts the design review's rates rest on), beside the automatic burn-in of 1 at 600 s on
   the same members.

Run: ``python -m benchmarks.rate_power [seeds]`` (default 100). Prints the two tables.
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
    drawn from the hazard ``rate_per_hour(t)`` (0.06 s grid steps at T = 1200 s)."""
    return first_matrix(onset_times(rng, members, float(bounds[-1]), rate_per_hour, grid_points=20001), bounds)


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


#: The ramps of the settled rule: rate per hour at t (s), and the rate each settles at.
SETTLE_HAZARDS = {
    "rising to 800 s": (lambda t: np.interp(t, [20.0, 800.0], [0.0, 1.0]), 1.0),
    "falling to 250 s": (lambda t: np.where(t < 20.0, 0.0, np.interp(t, [20.0, 250.0], [10.0, 0.8])), 0.8),
    "constant": (lambda t: np.full_like(np.asarray(t, dtype=float), 1.0), 1.0),
}
#: The settled rule as the design review runs it: 100 s sub-windows, members to 1600 s, read at
#: 400-6400 s (configs/design-review.yaml's simulation.min/rate/max_rate_horizon).
SUB_WINDOW = 100.0
SETTLE_HORIZONS = (400.0, 800.0, 1600.0, 3200.0, 6400.0)
SETTLE_FIRST = 2
#: The onsets the settled rate's late half holds at the first horizon, at the settled rate.
ONSETS = (25, 50, 100)


def onset_times(rng: np.random.Generator, members: int, t_max: float, rate_per_hour,
                grid_points: int = 40001) -> np.ndarray:
    """(members,) each member's first onset, s (NaN after ``t_max``), from the hazard
    ``rate_per_hour(t)`` by inverting its cumulative hazard on a grid of ``grid_points`` over
    [0, t_max] (0.16 s steps at 6400 s: far finer than a sub-window)."""
    grid = np.linspace(0.0, t_max, grid_points)
    hazard = rate_per_hour(grid) / SECONDS_PER_HOUR
    cumulative = np.concatenate([[0.0], np.cumsum((hazard[1:] + hazard[:-1]) / 2 * np.diff(grid))])
    unit = rng.exponential(size=members)
    return np.where(unit <= cumulative[-1], np.interp(unit, cumulative, grid), np.nan)


def first_matrix(onsets: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """(n, K): each onset in its sub-window of ``bounds``, NaN elsewhere and after T."""
    K = len(bounds) - 1
    first = np.full((len(onsets), K), np.nan)
    seen = np.isfinite(onsets) & (onsets <= bounds[-1])
    column = np.clip(np.searchsorted(bounds, onsets[seen], side="right") - 1, 0, K - 1)
    first[np.flatnonzero(seen), column] = onsets[seen]
    return first


def members_for(onsets: int, late_rate: float) -> int:
    """The members whose late half of the first horizon holds ``onsets`` onsets at ``late_rate``."""
    return int(round(onsets / (late_rate * SETTLE_HORIZONS[SETTLE_FIRST] / 2 / SECONDS_PER_HOUR)))


def settle_outcomes(hazard: str, onsets: int, seeds: int = 100, confidence: float = 0.95) -> dict:
    """Over seeds 0 .. seeds-1, the settled rule's outcomes ``covers``, ``misses`` (settled, the
    interval beside the settled rate), ``not_settled``, its first check's ``alarms`` and the mean
    final ``horizon``; and the automatic burn-in's at 600 s on the same members (``auto_*``)."""
    from pipeline.analysis.rates.precision import settled_precision
    from pipeline.analysis.rates.settled import settled_rate

    rate_per_hour, late = SETTLE_HAZARDS[hazard]
    n = members_for(onsets, late)
    counts = {"covers": 0, "misses": 0, "not_settled": 0, "alarms": 0, "auto_covers": 0, "auto_misses": 0,
              "auto_not_stationary": 0}
    horizons = []
    for seed in range(seeds):
        onset = onset_times(np.random.default_rng(seed), 4 * n, SETTLE_HORIZONS[-1], rate_per_hour)

        def read(event, horizon, members, onset=onset):  # this seed's onsets (called within its iteration)
            bounds = np.arange(0.0, horizon + SUB_WINDOW / 2, SUB_WINDOW)
            return settled_rate(first_matrix(onset[:members], bounds), np.full(members, horizon), bounds, confidence)

        first = read("contact", SETTLE_HORIZONS[SETTLE_FIRST], n)
        counts["alarms"] += not first.settled
        rule = settled_precision(read, ("contact",), (), 0.25, n, 4 * n, SETTLE_HORIZONS, SETTLE_FIRST)
        got = rule.readings["contact"]
        horizons.append(got.t_end_s)
        if not got.settled:
            counts["not_settled"] += 1
        elif got.ci_low <= late <= got.ci_high:
            counts["covers"] += 1
        else:
            counts["misses"] += 1
        bounds = np.arange(13, dtype=np.float64) * 50.0  # the full runs' 600 s in 12 sub-windows
        row, _, _ = onset_rate(first_matrix(onset[:n], bounds), np.full(n, 600.0), bounds, confidence, None, 20.0)
        if not (row["stationary"] and np.isfinite(row["rate_per_hour"])):
            counts["auto_not_stationary"] += 1
        elif row["ci_low"] <= late <= row["ci_high"]:
            counts["auto_covers"] += 1
        else:
            counts["auto_misses"] += 1
    return {**counts, "members": n, "horizon": float(np.mean(horizons))}


def main(argv: list[str]) -> int:
    seeds = int(argv[0]) if argv else 100
    print("1. the automatic burn-in (full runs)")
    print(f"{'hazard':<9} {'T (s)':>6} {'K':>3} {'n':>5}  not stationary  covers  misses  (of {seeds} seeds)")
    for hazard in HAZARDS:
        for t_end in (120.0, 600.0, 1200.0):
            for members in (512, 2048):
                c = outcomes(hazard, t_end, 12, members, seeds)
                print(f"{hazard:<9} {t_end:>6.0f} {12:>3} {members:>5}  {c['not_stationary']:>14}  "
                      f"{c['covers']:>6}  {c['misses']:>6}", flush=True)
    print()
    print("2. the settled rule (rate members), beside the automatic burn-in at 600 s on the same members")
    print(f"{'hazard':<17} {'onsets':>6} {'n':>5}  first check rejects  covers  misses  not settled  mean T (s)  "
          f"| 600 s auto: covers  misses  not stationary  (of {seeds} seeds)")
    for hazard in SETTLE_HAZARDS:
        for onsets in ONSETS:
            c = settle_outcomes(hazard, onsets, seeds)
            print(f"{hazard:<17} {onsets:>6} {c['members']:>5}  {c['alarms']:>19}  {c['covers']:>6}  "
                  f"{c['misses']:>6}  {c['not_settled']:>11}  {c['horizon']:>9.0f}  | {c['auto_covers']:>18}  "
                  f"{c['auto_misses']:>6}  {c['auto_not_stationary']:>14}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
