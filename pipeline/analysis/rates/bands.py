"""The rpm bands of a severity curve: where a rate per hour against rpm, with its intervals, is not
known to stay at or below a target, and the intervals where it is.

What this module is for: a rate-target envelope (:mod:`pipeline.analysis.envelope.rate_curve`)
reads each lattice speed's interval of the rate against the target and reports the speeds to
avoid. :func:`unsafe_bands` gives the maximal runs of lattice points that are not known to be
safe (any number of them: a resonance gives one around each critical speed), with the safe
points just outside them; :func:`safe_intervals` gives the complement. No monotonicity is
assumed. Pure functions of numpy arrays: nothing is read or written.
"""

from __future__ import annotations

import math

import numpy as np


def _severity_points(rpm, ci_low, ci_high, target) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rpm, safe, unsafe) after validation: safe where ci_high <= target, unsafe where ci_low > target."""
    rpm = np.asarray(rpm, dtype=float)
    ci_low = np.asarray(ci_low, dtype=float)
    ci_high = np.asarray(ci_high, dtype=float)
    if rpm.ndim != 1 or rpm.size == 0 or ci_low.shape != rpm.shape or ci_high.shape != rpm.shape:
        raise ValueError(f"rpm, ci_low and ci_high must be 1-D of one non-zero length, got shapes "
                         f"{rpm.shape}, {ci_low.shape} and {ci_high.shape}")
    if not np.isfinite(rpm).all() or not (np.diff(rpm) > 0).all():
        raise ValueError("rpm must be finite and strictly increasing (a sorted lattice)")
    target = float(target)
    if not (math.isfinite(target) and target >= 0.0):
        raise ValueError(f"target must be a finite rate >= 0, got {target}")
    if (ci_low > ci_high).any():  # NaN compares False: an unknown bound is allowed (and not safe)
        raise ValueError("ci_low must not exceed ci_high at any rpm")
    # a rate at the target is acceptable, so safe needs only ci_high <= target; a NaN bound makes
    # the point neither safe nor unsafe (uncertain)
    return rpm, ci_high <= target, ci_low > target


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in ``mask`` as (first index, last index) pairs."""
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    change = np.flatnonzero(np.diff(padded))
    return [(int(first), int(last) - 1) for first, last in zip(change[0::2], change[1::2])]


def _bands(rpm: np.ndarray, mask: np.ndarray, certain: np.ndarray) -> list[dict]:
    bands = []
    for first, last in _runs(mask):
        bands.append(dict(
            low=float(rpm[first]), high=float(rpm[last]),
            low_bound=float(rpm[first - 1]) if first > 0 else None,
            high_bound=float(rpm[last + 1]) if last < rpm.size - 1 else None,
            open_low=first == 0, open_high=last == rpm.size - 1,
            certain=bool(certain[first:last + 1].all())))
    return bands


def unsafe_bands(rpm, ci_low, ci_high, target: float) -> list[dict]:
    """rpm bands where a severity curve is not known to stay at or below ``target``.

    Each lattice point is *safe* when its interval's upper bound is at or below the target
    (``ci_high <= target``), *unsafe* when its lower bound is above it (``ci_low > target``), and
    *uncertain* otherwise (the interval straddles the target, or a bound is NaN). A band is a
    maximal run of points that are not safe. No monotonicity is assumed: a curve may have any
    number of bands (a resonance gives one around each critical speed).

    Parameters
    ----------
    rpm : array_like of float, shape (p,)
        The lattice of rotary speeds, strictly increasing.
    ci_low, ci_high : array_like of float, shape (p,)
        Interval of the rate (per hour) at each rpm.
    target : float
        Largest acceptable rate per hour, >= 0.

    Returns
    -------
    list of dict
        One per band, in rpm order, with ``low`` and ``high`` (first and last rpm of the band),
        ``low_bound`` and ``high_bound`` (rpm of the safe point just below and just above, None
        at the lattice's end: the band's true edge lies between bound and band), ``open_low`` and
        ``open_high`` (the band touches the lattice's first or last point, so it may extend beyond
        the lattice), and ``certain`` (every point of the band is unsafe, none merely uncertain).

    Raises
    ------
    ValueError
        Shapes that differ or are empty, rpm not strictly increasing, ``ci_low > ci_high``
        somewhere, or a target that is not a finite number >= 0.
    """
    rpm, safe, unsafe = _severity_points(rpm, ci_low, ci_high, target)
    return _bands(rpm, ~safe, unsafe)


def safe_intervals(rpm, ci_low, ci_high, target: float) -> list[dict]:
    """rpm intervals where the severity curve is known to stay at or below ``target``.

    The complement of :func:`unsafe_bands`: maximal runs of safe points (``ci_high <= target``),
    as dicts with the same keys. ``low_bound`` and ``high_bound`` are the rpm of the not-safe
    point just outside the run (None at the lattice's end), and ``certain`` is always True (a
    point is called safe only when its whole interval is at or below the target); it is kept so
    that bands and intervals read alike.

    Parameters and Raises are those of :func:`unsafe_bands`.
    """
    rpm, safe, _ = _severity_points(rpm, ci_low, ci_high, target)
    return _bands(rpm, safe, safe)
