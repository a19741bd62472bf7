"""The settled onset rate: what a run reads once its start-up is over, and whether it needs a
longer horizon to say it.

What this module is for: near an edge of a safe range the first-contact hazard moves for many
minutes after the start-up (it rises at some speeds, falls at others). A burn-in chosen as the
earliest boundary that a stationarity test accepts is biased wherever onsets are few, because the
test then has no power and accepts inside the transient. Here the burn-in is not chosen by a
test. The rule, at a horizon T:

- the **rate** is read over the late half [T/2, T]: the onsets there among the members still free
  of the event at T/2, over their time at risk, with the exact Garwood interval
  (:func:`pipeline.analysis.rates.hazard.poisson_rate_interval`). A transient that is over by T/2
  biases it by nothing, however few the onsets;
- the **check** asks whether the late half disagrees with the quarter before it: the onsets in
  [T/4, T/2] of the members free at T/4 against those in [T/2, T] of the members free at T/2, by
  the exact conditional (binomial) test of two Poisson rates (Breslow and Day 1987), which keeps
  its level however few the onsets (a likelihood-ratio test over the 50 s sub-windows read a
  constant hazard "moving" in 8 % of 1000 seeds at 25 onsets; this test in 4-5 %). A hazard still
  moving after T/4 may still move after T/2;
- while the check rejects, the caller runs the same members longer (T doubled, continuing them)
  or, first, more members (the check's power grows with the onsets: :func:`next_step`).

The error is controlled by the share, not by the test's verdict: a transient that ends by
T/2 costs nothing, one that ends later is caught with the power the onsets give, and the
horizons double until it ends by T/2 or the longest horizon is reached
(``python -m benchmarks.rate_power`` measures the coverage on constructed ramps).

Pure functions of numpy arrays.

References
----------
Breslow, N. E. and Day, N. E. (1987). Statistical Methods in Cancer Research, Vol. II. IARC
Scientific Publications 82 (the comparison of two Poisson rates conditional on their total).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from . import hazard

#: Level of the check: a run reads "not settled" when the tests reject a constant hazard over
#: [T/4, T] at 5 %. A false alarm costs a longer horizon (or more members), not a verdict.
SETTLE_ALPHA = 0.05

#: The rate is read over [T (1 - ESTIMATE_SHARE), T], the check over [T (1 - CHECK_SHARE), T].
ESTIMATE_SHARE = 0.5
CHECK_SHARE = 0.75

#: The sub-window count of a horizon must be a multiple of this, so that T/4 and T/2 are
#: sub-window boundaries.
SUB_WINDOW_MULTIPLE = 4


@dataclass(frozen=True)
class SettledRate:
    """One reading of the settled rule at a horizon.

    Attributes
    ----------
    members : members free of the event at T/2 and observed beyond it.
    events : their onsets in [T/2, T].
    exposure_hours : their member-hours at risk in [T/2, T].
    rate_per_hour, ci_low, ci_high : events / exposure and its exact interval, 1/h (NaN without
        time at risk).
    burn_in_s : T/2, s.
    check_from_s : T/4, s.
    t_end_s : T, s.
    p_settled : p-value of the check, the late half against the quarter before (1 without onsets).
    settled : the check does not reject at :data:`SETTLE_ALPHA`.
    events_before : onsets in [T/4, T/2] among the members free at T/4.
    rate_before : their rate, 1/h (for the words of a note: "rose from ... to ...").
    all_before_burn_in : every member had its onset before T/2 (a certain event within any
        exposure: the rate is faster than the horizon resolves).
    """

    members: int
    events: int
    exposure_hours: float
    rate_per_hour: float
    ci_low: float
    ci_high: float
    burn_in_s: float
    check_from_s: float
    t_end_s: float
    p_settled: float
    settled: bool
    events_before: int
    rate_before: float
    all_before_burn_in: bool

    def trend_words(self) -> str:
        """How the hazard moved over the check window, in words ("rose from 0.41 to 1.3 per hour
        between [300, 600] s and [600, 1200] s")."""
        before, after = self.rate_before, self.rate_per_hour
        if not (math.isfinite(before) and math.isfinite(after)):
            return "moved"
        verb = "rose" if after > before else "fell" if after < before else "stayed"
        return (f"{verb} from {before:.3g} to {after:.3g} per hour between [{self.check_from_s:g}, "
                f"{self.burn_in_s:g}] s and [{self.burn_in_s:g}, {self.t_end_s:g}] s")


def _boundary(bounds: np.ndarray, share: float) -> int:
    """Index of the boundary at T (1 - share), which must be one."""
    K = len(bounds) - 1
    if K % SUB_WINDOW_MULTIPLE:
        raise ValueError(f"the settled rule needs a multiple of {SUB_WINDOW_MULTIPLE} sub-windows (T/4 and T/2 "
                         f"on their boundaries), got {K}")
    return int(round(K * (1.0 - share)))


def settled_rate(first: np.ndarray, end_time: np.ndarray, bounds: np.ndarray, confidence: float = 0.95,
                 alpha: float = SETTLE_ALPHA) -> SettledRate:
    """The settled rule at the horizon ``bounds[-1]``.

    Parameters
    ----------
    first : (n, K) array, each member's first occurrence of the event since t = 0 (s) in its
        sub-window, NaN elsewhere (:func:`pipeline.analysis.rates.tables.first_occurrence`).
    end_time : (n,) array, s: each member's observed end (T, or the time it failed: censored).
    bounds : (K + 1,) array, s: the sub-window boundaries from 0 to T, K a multiple of 4.
    confidence : level of the rate's interval.
    alpha : level of the check.
    """
    bounds = np.asarray(bounds, dtype=np.float64)
    first = np.asarray(first, dtype=np.float64)
    end_time = np.asarray(end_time, dtype=np.float64)
    half, quarter = _boundary(bounds, ESTIMATE_SHARE), _boundary(bounds, CHECK_SHARE)
    onset = hazard.first_event_after(first, 0) if len(first) else np.empty(0)

    def table(k: int) -> hazard.HazardTable:
        free = ~(onset < bounds[k])  # NaN (never) stays free
        return hazard.segment_hazard(first[free], bounds, end_time[free], k)

    late, early = table(half), table(quarter)
    hours = late.total_exposure / hazard.SECONDS_PER_HOUR
    if hours > 0:
        rate, low, high = late.rate_per_hour(confidence)
    else:
        rate = low = high = math.nan
    m = half - quarter  # the sub-windows of [T/4, T/2] in the early table
    events_before = int(early.events[:m].sum())
    before_hours = float(early.exposure[:m].sum()) / hazard.SECONDS_PER_HOUR
    before = events_before / before_hours if before_hours > 0 else math.nan
    p = disagreement_p_value(events_before, before_hours, late.total_events, hours)
    everyone_before = bool(len(first)) and bool((onset < bounds[half]).all()) and not hours > 0
    return SettledRate(members=late.members, events=late.total_events, exposure_hours=hours, rate_per_hour=rate,
                       ci_low=low, ci_high=high, burn_in_s=float(bounds[half]), check_from_s=float(bounds[quarter]),
                       t_end_s=float(bounds[-1]), p_settled=p, settled=bool(p >= alpha),
                       events_before=events_before, rate_before=before, all_before_burn_in=everyone_before)


def disagreement_p_value(events_a: int, exposure_a: float, events_b: int, exposure_b: float) -> float:
    """Two-sided p-value of "the two rates are equal" for Poisson counts ``events_a`` over
    ``exposure_a`` and ``events_b`` over ``exposure_b``: given the total, ``events_a`` is binomial
    with success probability exposure_a / (exposure_a + exposure_b) (``scipy.stats.binomtest``).
    1 without onsets or without time at risk on one side (nothing to compare)."""
    total = int(events_a) + int(events_b)
    if total == 0 or not (exposure_a > 0 and exposure_b > 0):
        return 1.0
    return float(stats.binomtest(int(events_a), total, exposure_a / (exposure_a + exposure_b)).pvalue)


#: What the next step of a rate that reads "not settled" is (:func:`next_step`).
MORE_MEMBERS, LONGER_HORIZON, GIVE_UP = "more members", "longer horizon", "not settled"

#: A rate whose members mostly touch before T/2 is read at a shorter horizon: the longest whose
#: late half holds at least this share of the member-time at risk of the best one
#: (:func:`longest_view`). For a constant hazard the late half's member-time,
#: n (exp(-rate T/2) - exp(-rate T)) / rate, is largest near T = 1.4 / rate and halves again by
#: about T = 3.6 / rate: the longest horizon that keeps half of it is still read, so a hazard is
#: read as late as its onsets allow.
MIN_SHARE_OF_EXPOSURE = 0.5


#: A longer horizon than :func:`longest_view`'s first choice is read instead when that choice has
#: not settled and the longer one has, provided its late half still holds this share of the best
#: member-time at risk (a hazard still rising at T/4..T/2 is read later, as long as members are
#: left to read it from).
MIN_SHARE_LATER = 0.1


def longest_view(read, level: int, members: int) -> tuple[int, SettledRate | None]:
    """(v, the reading at horizon level v) of a rate whose members ran to level ``level``: the
    longest level v <= ``level`` whose late half holds at least :data:`MIN_SHARE_OF_EXPOSURE` of
    the largest member-time at risk any level <= ``level`` gives (level 0 when none holds any);
    where that reading has not settled, the shortest longer level that has and still holds
    :data:`MIN_SHARE_LATER` of it. ``read(v)``: the reading of the same ``members`` viewed at
    level v (a member integrated further reads at a shorter horizon exactly as a run to it would),
    or None when they are not held; then (level, None)."""
    readings = []
    for v in range(level, -1, -1):
        got = read(v)
        if got is None:
            return level, None
        readings.append((v, got))
        if got.members == members:  # nobody touched before this late half: no shorter one holds more
            break
    best = max(got.exposure_hours for _, got in readings)
    chosen = readings[-1]
    for v, got in readings:  # longest first
        if best > 0 and got.exposure_hours >= MIN_SHARE_OF_EXPOSURE * best:
            chosen = (v, got)
            break
    if not chosen[1].settled:
        for v, got in reversed(readings):  # shortest first
            if v > chosen[0] and got.settled and got.exposure_hours >= MIN_SHARE_LATER * best:
                return v, got
    return chosen


def next_step(members: int, retried: bool, max_members: int, horizon: float, max_horizon: float,
              shorter: bool = False) -> str:
    """What a rate that reads "not settled" gets next.

    First more members (twice as many, once per horizon), because the check's power grows with
    the onsets and a false alarm at 5 % goes away with them; when the doubled sample still reads
    not settled, a longer horizon (T doubled, the same members continued); at the longest horizon,
    nothing more: the rate is reported as not settled. ``shorter``: the rate was read at a shorter
    horizon than the members ran to (:func:`longest_view`): a longer one holds fewer members at
    risk still, so only more members can help.
    """
    if (shorter or not retried) and 2 * members <= max_members:
        return MORE_MEMBERS
    if not shorter and 2 * horizon <= max_horizon * (1 + 1e-12):
        return LONGER_HORIZON
    return GIVE_UP
