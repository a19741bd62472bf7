"""Paired comparison of a candidate design with a baseline.

What this module is for: replicate ``k`` of the candidate and replicate ``k`` of the baseline are
driven by the same random input (common random numbers), so their outcomes are correlated and
the difference of the two is known far better than two independent runs would give. Here are
the statistics that use this pairing:

- :func:`paired_difference_interval`: difference of two event probabilities on paired 0/1
  outcomes, Newcombe's (1998) hybrid score interval "method 10" with the correlation correction;
  :func:`independent_difference_interval` is the same interval without the pairing (phi = 0),
  for comparing widths.
- :func:`paired_median_difference`: difference of the medians of a paired continuous quantity,
  percentile-bootstrap interval resampling whole pairs.

What an interval says ("safer", "riskier", "indistinguishable" or "unknown") is
:func:`pipeline.analysis.intervals.verdict`; when a run has enough replicates is
:mod:`pipeline.analysis.review.stopping_rule`'s.

Pure functions of numpy arrays: nothing is read or written, and randomness enters only through
``numpy.random.default_rng(seed)`` with an explicit seed. Every Wilson interval comes from
``scipy.stats.binomtest(k, n).proportion_ci(method="wilson")``, and the 0/1/NaN outcomes and the
confidence level are checked by :mod:`pipeline.analysis.intervals`. Each function states in its
docstring which variant of its method it implements and why.

References
----------
Newcombe, R. G. (1998). Improved confidence intervals for the difference between binomial
proportions based on paired data. Statistics in Medicine 17, 2635-2650.
Newcombe, R. G. (1998). Interval estimation for the difference between independent proportions:
comparison of eleven methods. Statistics in Medicine 17, 873-890.
Fagerland, M. W., Lydersen, S. and Laake, P. (2017). Statistical Analysis of Contingency Tables,
chapter 8 (the paired 2x2 table). Chapman & Hall/CRC.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from ..intervals import as_binary, check_confidence
from ..probabilities import wilson_interval

#: Fewest complete pairs for which :func:`paired_median_difference` reports an interval. Below
#: about ten pairs the bootstrap distribution of a median takes only a handful of distinct
#: values (the order statistics near the middle), and the percentile interval covers far less
#: often than its nominal level.
MIN_PAIRS_FOR_BOOTSTRAP = 10

#: A bootstrap distribution whose spread is within this many float64 rounding units of the
#: data's magnitude is degenerate: the spread is arithmetic noise of ``median - median``, not
#: sampling variability.
_ROUNDING_ULPS = 64



# --------------------------------------------------------------------------------------------
# Pairs and the Wilson interval
# --------------------------------------------------------------------------------------------


def _as_paired(candidate, baseline, convert) -> tuple[np.ndarray, np.ndarray]:
    """Both arrays converted, of equal length, with every pair holding a NaN dropped."""
    candidate = convert(candidate, "candidate")
    baseline = convert(baseline, "baseline")
    if candidate.shape != baseline.shape:
        raise ValueError(
            f"candidate and baseline must hold the same replicates (equal lengths), "
            f"got {candidate.size} and {baseline.size}")
    complete = ~(np.isnan(candidate) | np.isnan(baseline))
    return candidate[complete], baseline[complete]


def _wilson(successes: int, trials: int, confidence: float) -> tuple[float, float]:
    """Wilson score interval (low, high) of ``successes`` in ``trials`` >= 1, from scipy (kept
    once per distinct counts: :func:`pipeline.analysis.probabilities.wilson_interval`)."""
    return wilson_interval(successes, trials, confidence)


# --------------------------------------------------------------------------------------------
# Difference of two event probabilities
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PairedDifference:
    """Difference of two event probabilities measured on the same replicates.

    Attributes
    ----------
    p_candidate, p_baseline : float
        Fraction of the complete pairs in which the event happened, for each design.
    difference : float
        ``p_candidate - p_baseline`` (probability, in [-1, 1]).
    ci_low, ci_high : float
        Newcombe's method-10 interval for the difference.
    n_pairs : int
        Pairs with both outcomes known (NaN in either drops the pair).
    discordant_candidate_only : int
        Pairs with the event in the candidate only (the "b" cell of the paired 2x2 table).
    discordant_baseline_only : int
        Pairs with the event in the baseline only (the "c" cell).
    """

    p_candidate: float
    p_baseline: float
    difference: float
    ci_low: float
    ci_high: float
    n_pairs: int
    discordant_candidate_only: int
    discordant_baseline_only: int


@dataclass(frozen=True)
class IndependentDifference:
    """Difference of two event probabilities estimated from independent samples.

    Attributes
    ----------
    p_candidate, p_baseline : float
        Observed fractions of successes.
    difference : float
        ``p_candidate - p_baseline``.
    ci_low, ci_high : float
        Newcombe's method-10 interval for two independent proportions.
    n_candidate, n_baseline : int
        Trials (non-NaN entries) in each sample.
    """

    p_candidate: float
    p_baseline: float
    difference: float
    ci_low: float
    ci_high: float
    n_candidate: int
    n_baseline: int


def _hybrid_score_interval(successes_candidate: int, trials_candidate: int,
                           successes_baseline: int, trials_baseline: int,
                           phi: float, confidence: float) -> tuple[float, float]:
    """Newcombe's square-and-add interval from the two Wilson intervals and their correlation.

    With ``d1 = p1 - l1``, ``e1 = u1 - p1`` (distances from the candidate's estimate to its
    Wilson bounds) and ``d2``, ``e2`` the same for the baseline::

        low  = (p1 - p2) - sqrt(d1**2 - 2 phi d1 e2 + e2**2)
        high = (p1 - p2) + sqrt(e1**2 - 2 phi e1 d2 + d2**2)

    Because |phi| <= 1 the bounds stay within [l1 - u2, u1 - l2], hence within [-1, 1].
    """
    p1 = successes_candidate / trials_candidate
    p2 = successes_baseline / trials_baseline
    l1, u1 = _wilson(successes_candidate, trials_candidate, confidence)
    l2, u2 = _wilson(successes_baseline, trials_baseline, confidence)
    below_1, above_1 = p1 - l1, u1 - p1
    below_2, above_2 = p2 - l2, u2 - p2
    # max(., 0): the radicand is >= (d - e)**2 >= 0 exactly; this only absorbs rounding
    down = math.sqrt(max(below_1**2 - 2.0 * phi * below_1 * above_2 + above_2**2, 0.0))
    up = math.sqrt(max(above_1**2 - 2.0 * phi * above_1 * below_2 + below_2**2, 0.0))
    difference = p1 - p2
    return difference - down, difference + up


def _phi(both: int, candidate_only: int, baseline_only: int, neither: int,
         continuity_corrected: bool) -> float:
    """Correlation of the two outcomes over the pairs (phi coefficient of the 2x2 table).

    ``phi = (AD - BC) / sqrt(efgh)`` with A = both, B = candidate only, C = baseline only,
    D = neither and e, f, g, h the four marginal totals; 0 when a marginal total is 0 (one
    design's outcome is constant and the correlation is undefined). With
    ``continuity_corrected``, Newcombe's rule: a positive ``AD - BC`` is reduced by N/2 and
    floored at 0; a negative one is kept.
    """
    n = both + candidate_only + baseline_only + neither
    margins = ((both + candidate_only) * (baseline_only + neither)
               * (both + baseline_only) * (candidate_only + neither))
    if margins == 0:
        return 0.0
    covariance = both * neither - candidate_only * baseline_only
    if continuity_corrected and covariance > 0:
        covariance = max(covariance - n / 2.0, 0.0)
    return covariance / math.sqrt(margins)


def paired_difference_interval(candidate, baseline, confidence: float = 0.95, *,
                               phi_continuity_correction: bool = False) -> PairedDifference:
    """Interval for ``P(event | candidate) - P(event | baseline)`` from paired replicates.

    Newcombe's (1998, paired data) method 10: the hybrid score ("square-and-add") interval built
    from the two single-proportion Wilson intervals, with the correlation phi of the two
    outcomes over the pairs narrowing it (see :func:`_hybrid_score_interval`). The Wilson
    intervals come from ``scipy.stats.binomtest(k, n).proportion_ci(method="wilson")``.

    By default phi is the **uncorrected** phi coefficient ``(AD - BC) / sqrt(efgh)`` of the 2x2
    table of pairs (0 when a marginal total is 0). Newcombe's paper, Fagerland et al. (2017)
    and the published worked examples use the continuity-corrected phi instead (a positive
    ``AD - BC`` reduced by N/2, floored at 0), which gives a slightly wider interval; pass
    ``phi_continuity_correction=True`` for that version.

    Warning: when discordant pairs are few (nearly identical designs, a handful of replicates
    whose outcome differs) the plain phi is close to 1 and the interval collapses; it is
    exactly ``[0, 0]`` when every pair agrees and the estimate is 1/2. In 2000 simulated
    studies of 400 pairs with 0.4 % of pairs turned from non-event to event (p near 1/2) its
    coverage was 0.80, against 1.00 with the corrected phi (``tests/analysis/test_paired.py``).
    With tens of discordant pairs both versions cover about 0.95.

    Parameters
    ----------
    candidate, baseline : array_like of float, shape (n_replicates,)
        Outcome of each replicate: 1 the event happened, 0 it did not, NaN the replicate is
        not a trial for that design. Entry ``k`` of both arrays is replicate ``k``, which saw
        the same random input in both designs. A pair with a NaN in either is dropped.
    confidence : float, optional
        Two-sided confidence level in (0, 1).
    phi_continuity_correction : bool, optional, keyword only
        Use Newcombe's continuity-corrected phi (see above) instead of the plain one.

    Returns
    -------
    PairedDifference
        All NaN (with ``n_pairs == 0``) when no pair is complete.

    Raises
    ------
    ValueError
        Arrays of different lengths or not 1-D, a value other than 0, 1 or NaN, or
        ``confidence`` outside (0, 1).
    """
    confidence = check_confidence(confidence)
    candidate, baseline = _as_paired(candidate, baseline, as_binary)
    n_pairs = int(candidate.size)
    candidate_event = candidate == 1.0
    baseline_event = baseline == 1.0
    both = int(np.sum(candidate_event & baseline_event))
    candidate_only = int(np.sum(candidate_event & ~baseline_event))
    baseline_only = int(np.sum(~candidate_event & baseline_event))
    neither = n_pairs - both - candidate_only - baseline_only
    if n_pairs == 0:
        nan = math.nan
        return PairedDifference(nan, nan, nan, nan, nan, 0, 0, 0)
    phi = _phi(both, candidate_only, baseline_only, neither, phi_continuity_correction)
    low, high = _hybrid_score_interval(both + candidate_only, n_pairs, both + baseline_only, n_pairs,
                                       phi, confidence)
    p_candidate = (both + candidate_only) / n_pairs
    p_baseline = (both + baseline_only) / n_pairs
    return PairedDifference(
        p_candidate=p_candidate, p_baseline=p_baseline, difference=p_candidate - p_baseline,
        ci_low=low, ci_high=high, n_pairs=n_pairs,
        discordant_candidate_only=candidate_only, discordant_baseline_only=baseline_only)


def independent_difference_interval(candidate, baseline, confidence: float = 0.95) -> IndependentDifference:
    """Interval for ``p_candidate - p_baseline`` treating the two samples as independent.

    Newcombe's (1998, independent proportions) method 10: the paired formula of
    :func:`paired_difference_interval` with phi = 0. On paired replicates it ignores the
    common random numbers and is the width one would get from two separate runs; it is here
    to show how much the pairing gains.

    Parameters
    ----------
    candidate, baseline : array_like of float, shapes (n_candidate,) and (n_baseline,)
        0/1 outcomes, NaN meaning "not a trial" (dropped from that sample alone). The two
        lengths may differ.
    confidence : float, optional
        Two-sided confidence level in (0, 1).

    Returns
    -------
    IndependentDifference
        All NaN when either sample has no trial.

    Raises
    ------
    ValueError
        A value other than 0, 1 or NaN, an array that is not 1-D, or ``confidence`` outside
        (0, 1).
    """
    confidence = check_confidence(confidence)
    candidate = as_binary(candidate, "candidate")
    baseline = as_binary(baseline, "baseline")
    candidate = candidate[~np.isnan(candidate)]
    baseline = baseline[~np.isnan(baseline)]
    n_candidate, n_baseline = int(candidate.size), int(baseline.size)
    if n_candidate == 0 or n_baseline == 0:
        nan = math.nan
        return IndependentDifference(nan, nan, nan, nan, nan, n_candidate, n_baseline)
    k_candidate, k_baseline = int(candidate.sum()), int(baseline.sum())
    low, high = _hybrid_score_interval(k_candidate, n_candidate, k_baseline, n_baseline, 0.0, confidence)
    p_candidate, p_baseline = k_candidate / n_candidate, k_baseline / n_baseline
    return IndependentDifference(
        p_candidate=p_candidate, p_baseline=p_baseline, difference=p_candidate - p_baseline,
        ci_low=low, ci_high=high, n_candidate=n_candidate, n_baseline=n_baseline)


# --------------------------------------------------------------------------------------------
# Difference of two medians
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MedianDifference:
    """Difference of the medians of a paired continuous quantity.

    Attributes
    ----------
    median_candidate, median_baseline : float
        Sample medians over the complete pairs, in the quantity's own unit.
    difference : float
        ``median_candidate - median_baseline``, same unit.
    ci_low, ci_high : float
        Percentile-bootstrap interval for the difference; NaN when there are too few pairs
        or the bootstrap distribution is degenerate.
    n_pairs : int
        Pairs with both values known.
    """

    median_candidate: float
    median_baseline: float
    difference: float
    ci_low: float
    ci_high: float
    n_pairs: int


def _as_float(values, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {array.shape}")
    if np.isinf(array).any():
        raise ValueError(f"{name} must hold finite values or NaN (missing), found an infinity")
    return array


def _median_difference(candidate, baseline, axis=-1):
    """The bootstrap statistic, vectorized along ``axis`` as scipy.stats.bootstrap requires."""
    return np.median(candidate, axis=axis) - np.median(baseline, axis=axis)


def paired_median_difference(candidate, baseline, confidence: float = 0.95, n_resamples: int = 2000,
                             seed: int = 0) -> MedianDifference:
    """Estimate and interval for ``median(candidate) - median(baseline)`` on paired samples.

    The interval is ``scipy.stats.bootstrap`` resampling whole pairs (``paired=True``, so the
    correlation the common random numbers create is kept) with the **percentile** method.
    Percentile rather than BCa: BCa's acceleration is a jackknife estimate, and the jackknife
    is inconsistent for a median (a non-smooth statistic: leaving one value out moves it to
    one of only two neighbouring order statistics), so BCa adds no reliable correction while
    costing ``n_pairs`` extra evaluations and failing outright on tied data; the percentile
    interval respects monotone transformations and covers well for a median difference at the
    sample sizes of a Monte Carlo study (tested in ``tests/analysis/test_paired.py``).

    The interval is NaN (the estimate is still reported) when
    - fewer than :data:`MIN_PAIRS_FOR_BOOTSTRAP` pairs are complete: the bootstrap
      distribution of a median of so few values has a handful of atoms and undercovers;
    - the bootstrap distribution is degenerate (every resample gives the same difference up to
      rounding: both samples constant, medians pinned by ties, or every pair differing by the
      same amount): a zero-width interval would claim a certainty the data do not have.

    Parameters
    ----------
    candidate, baseline : array_like of float, shape (n_replicates,)
        The quantity in replicate ``k`` of each design (any unit, the same for both); NaN
        means missing, and a pair with a NaN in either is dropped.
    confidence : float, optional
        Two-sided confidence level in (0, 1).
    n_resamples : int, optional
        Bootstrap resamples, >= 1.
    seed : int, optional
        Seed of ``numpy.random.default_rng``, so the interval is reproducible.

    Returns
    -------
    MedianDifference

    Raises
    ------
    ValueError
        Arrays of different lengths or not 1-D, an infinite value, ``confidence`` outside
        (0, 1) or ``n_resamples < 1``.
    """
    confidence = check_confidence(confidence)
    if int(n_resamples) != n_resamples or n_resamples < 1:
        raise ValueError(f"n_resamples must be a positive integer, got {n_resamples}")
    candidate, baseline = _as_paired(candidate, baseline, _as_float)
    n_pairs = int(candidate.size)
    if n_pairs == 0:
        nan = math.nan
        return MedianDifference(nan, nan, nan, nan, nan, 0)
    median_candidate = float(np.median(candidate))
    median_baseline = float(np.median(baseline))
    low = high = math.nan
    both_constant = np.ptp(candidate) == 0 and np.ptp(baseline) == 0
    if n_pairs >= MIN_PAIRS_FOR_BOOTSTRAP and not both_constant:
        result = stats.bootstrap((candidate, baseline), _median_difference, paired=True, vectorized=True,
                                 confidence_level=confidence, n_resamples=int(n_resamples),
                                 method="percentile", random_state=np.random.default_rng(seed))
        magnitude = max(float(np.max(np.abs(candidate))), float(np.max(np.abs(baseline))))
        rounding = _ROUNDING_ULPS * np.finfo(float).eps * magnitude
        if np.ptp(result.bootstrap_distribution) > rounding:
            low, high = float(result.confidence_interval.low), float(result.confidence_interval.high)
    return MedianDifference(
        median_candidate=median_candidate, median_baseline=median_baseline,
        difference=median_candidate - median_baseline, ci_low=low, ci_high=high, n_pairs=n_pairs)
