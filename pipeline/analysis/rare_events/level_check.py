"""Subset-simulation levels checked against the study's plain sample, where the plain sample can
see them.

What this is for: a subset-simulation estimate is a product of conditional level probabilities,
and its within-run c.o.v. can understate its error (correlated chains, a failure mode the chains
never reach). Each level j has a threshold b_j on the margin and an estimate P_j of
P(margin <= b_j). The study also simulates plain Monte Carlo members of the same scenario; their
margins give an independent estimate of the same P(margin <= b_j). Where the plain sample holds
enough members below b_j (:data:`MIN_PLAIN_EVENTS`), the two estimates are compared, each with
its interval (the level's lognormal interval of the cumulative c.o.v., Wilson's for the plain
share). A level *disagrees* when the two intervals do not overlap, and an estimate with a
disagreeing level is *flagged*: the report keeps it out of the headline.

Pure functions of arrays; nothing random is drawn here.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

from ..probabilities import wilson_interval

#: Plain members below a level's threshold for the level to be checked: with fewer, Wilson's
#: interval spans most of a decade (10 of 40,000: [1.4e-4, 4.6e-4]) and a count of 1 or 2 is noise
#: no reader can weigh.
MIN_PLAIN_EVENTS = 10

LEVEL_CHECK_COLUMNS = ["level_ci_low", "level_ci_high", "plain_below", "plain_trials", "plain_probability",
                       "plain_ci_low", "plain_ci_high", "checkable", "agrees"]


def lognormal_interval(probability: float, cov: float, confidence: float) -> tuple[float, float]:
    """[P / exp(z s), P exp(z s)], s^2 = ln(1 + cov^2): the interval subset simulation reports."""
    if not (probability > 0 and math.isfinite(cov)):
        return math.nan, math.nan
    z = stats.norm.ppf(0.5 + confidence / 2)
    spread = math.exp(z * math.sqrt(math.log1p(cov * cov)))
    return probability / spread, probability * spread


def check_levels(thresholds, probabilities, deltas, plain_margins, confidence: float = 0.95,
                 min_events: int = MIN_PLAIN_EVENTS) -> pd.DataFrame:
    """The check of every level against the plain sample.

    Parameters
    ----------
    thresholds : (L,) margin thresholds b_j, m (the last level's is 0 where the event was reached).
    probabilities : (L,) the cumulative estimates P_j of P(margin <= b_j).
    deltas : (L,) each level's own c.o.v.; the cumulative one is sqrt(sum_{i <= j} delta_i^2)
        (the levels taken as uncorrelated, as the estimator's own c.o.v. does).
    plain_margins : (n,) margins of the plain members, m (a member that failed by penetration:
        -inf, it touched; NaN members are left out).
    confidence : the level of both intervals.
    min_events : plain members below b_j for the level to be checkable.

    Returns
    -------
    DataFrame with :data:`LEVEL_CHECK_COLUMNS`, one row per level; ``agrees`` is None where the
    level is not checkable.
    """
    thresholds = np.asarray(thresholds, dtype=np.float64)
    probabilities = np.asarray(probabilities, dtype=np.float64)
    deltas = np.asarray(deltas, dtype=np.float64)
    if not (thresholds.shape == probabilities.shape == deltas.shape) or thresholds.ndim != 1:
        raise ValueError("thresholds, probabilities and deltas must be 1-D arrays of one length")
    margins = np.asarray(plain_margins, dtype=np.float64)
    margins = margins[~np.isnan(margins)]
    trials = int(margins.size)
    cumulative = np.sqrt(np.cumsum(np.where(np.isfinite(deltas), deltas, 0.0) ** 2))
    rows = []
    for b, p, cov in zip(thresholds, probabilities, cumulative):
        low, high = lognormal_interval(float(p), float(cov), confidence)
        below = int((margins <= b).sum())
        plain_low, plain_high = wilson_interval(below, trials, confidence) if trials else (math.nan, math.nan)
        checkable = below >= min_events
        agrees = None if not checkable else bool(low <= plain_high and plain_low <= high)
        rows.append({"level_ci_low": low, "level_ci_high": high, "plain_below": below, "plain_trials": trials,
                     "plain_probability": below / trials if trials else math.nan, "plain_ci_low": plain_low,
                     "plain_ci_high": plain_high, "checkable": checkable, "agrees": agrees})
    return pd.DataFrame(rows, columns=LEVEL_CHECK_COLUMNS)


def check_summary(check: pd.DataFrame) -> tuple[int, int, str]:
    """(levels checked, levels that disagree, a note in words)."""
    checked = check[check["checkable"]]
    disagree = checked[checked["agrees"].eq(False)]  # None (not checked) is not a disagreement
    if checked.empty:
        return 0, 0, f"no level has {MIN_PLAIN_EVENTS} plain members below its threshold: nothing to check against"
    if disagree.empty:
        return len(checked), 0, f"{len(checked)} of {len(check)} levels agree with the plain sample"
    levels = ", ".join(str(i) for i in disagree.index)
    return len(checked), len(disagree), (f"level {levels} disagrees with the plain sample beyond both intervals: "
                                         "the estimate is flagged and kept out of the headline")
