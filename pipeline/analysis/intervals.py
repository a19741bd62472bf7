"""The rules the interval functions of the analysis share, each written once: the check of a
confidence level, the check of 0/1/NaN outcomes, and the verdict an interval of a comparison gives.

What this module is for: the rates (:mod:`pipeline.analysis.rates.hazard`), the paired
comparisons (:mod:`pipeline.analysis.review.paired`) and the precision stopping rule
(:mod:`pipeline.analysis.review.stopping_rule`) take a confidence level and 0/1/NaN outcomes, and
the rate ratios and the paired differences are both read as "safer", "riskier",
"indistinguishable" or "unknown":

- :func:`check_confidence`: a two-sided confidence level, a number in (0, 1).
- :func:`as_binary`: per-replicate outcomes, 1 (the event happened), 0 (it did not) or NaN (not a
  trial).
- :func:`verdict`: what an interval of a candidate against the baseline says, on either side of
  the value of no difference: 0 for a difference, 1 for a ratio.

Pure functions: nothing is read or written.
"""

from __future__ import annotations

import math
import numbers

import numpy as np


def scalar(value):
    """A 0-d numpy array as its Python scalar; anything else unchanged."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return value.item()
    return value


def check_confidence(confidence) -> float:
    """``confidence`` as a float in (0, 1); ValueError naming ``confidence`` otherwise (a bool, a
    string or NaN included)."""
    confidence = scalar(confidence)
    if isinstance(confidence, (bool, np.bool_)) or not isinstance(confidence, numbers.Real):
        raise ValueError(f"confidence must be a number in (0, 1), got {confidence!r}")
    confidence = float(confidence)
    if not 0.0 < confidence < 1.0:  # also refuses NaN
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    return confidence


def as_binary(values, name: str) -> np.ndarray:
    """``values`` as a 1-D float array whose entries are 0, 1 or NaN; ValueError otherwise."""
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {array.shape}")
    known = array[~np.isnan(array)]
    if not np.isin(known, (0.0, 1.0)).all():
        bad = np.unique(known[~np.isin(known, (0.0, 1.0))])[:5]
        raise ValueError(f"{name} must hold only 0, 1 or NaN (NaN: not a trial), found {bad.tolist()}")
    return array


def verdict(ci_low: float, ci_high: float, risk_increases_with: int = +1, null: float = 0.0) -> str:
    """What an interval comparing the candidate with the baseline says about the candidate's risk.

    Parameters
    ----------
    ci_low, ci_high : float
        The interval's bounds: of a difference ``candidate - baseline`` (e.g. from
        :func:`pipeline.analysis.review.paired.paired_difference_interval`) or of a ratio
        ``candidate / baseline`` (e.g. from :func:`pipeline.analysis.rates.hazard.rate_ratio_interval`).
    risk_increases_with : {+1, -1}, optional
        +1 when a larger value is riskier (a probability or a rate of a harmful event, a peak
        load); -1 when a larger value is safer (a margin, a clearance).
    null : float, optional
        The value of no difference between the two designs: 0 for a difference (the default),
        1 for a ratio.

    Returns
    -------
    str
        ``"safer"`` when the whole interval lies on the less-risky side of ``null`` (for a harmful
        event with +1: below it, the candidate is less likely to see it), ``"riskier"`` when it
        lies wholly on the other side, ``"indistinguishable"`` when it contains ``null`` (a bound
        equal to ``null`` counts as containing it), ``"unknown"`` when a bound is NaN.

    Raises
    ------
    ValueError
        ``risk_increases_with`` not +1 or -1, or ``ci_low > ci_high``.
    """
    if risk_increases_with not in (1, -1):
        raise ValueError(f"risk_increases_with must be +1 or -1, got {risk_increases_with}")
    ci_low, ci_high = float(ci_low), float(ci_high)
    if math.isnan(ci_low) or math.isnan(ci_high):
        return "unknown"
    if ci_low > ci_high:
        raise ValueError(f"ci_low must not exceed ci_high, got ({ci_low}, {ci_high})")
    # on the scale where larger is riskier (multiplying by +1 or -1 is exact)
    risk_low, risk_high = sorted((risk_increases_with * ci_low, risk_increases_with * ci_high))
    risk_null = risk_increases_with * null
    if risk_high < risk_null:
        return "safer"
    if risk_low > risk_null:
        return "riskier"
    return "indistinguishable"
