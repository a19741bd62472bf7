"""Event rates per hour in the stationary part of a run, the burn-in that finds it, and rate comparisons.

What this module is for: a window probability (did the event happen anywhere in [0, T]?) depends
on the run length T and on the start-up transient, so the product reports *rates per hour after a
burn-in* instead. Each member runs from t = 0 to T, cut into K sub-windows at ``bounds``; the
kernel gives, per member and sub-window, the time of the first event state (``segment_first``, NaN
if none there), per-sub-window counts (impacts) and time shares, and per member the time up to
which it was observed (``end_time``: T, or its failure time, where it is censored). From those:

- :func:`first_event_after`, :func:`segment_hazard`: each member's first event after a burn-in
  b = bounds[k], and the table (:class:`HazardTable`) of events and member-seconds at risk in each
  sub-window after b, censored at failure (the piecewise-exponential table of Friedman 1982).
- :func:`poisson_rate_interval`: the exact Garwood (1936) chi-square interval of events / exposure.
- :func:`hazard_trend_p_value`: is the first-event hazard constant after b? Poisson
  likelihood-ratio tests, omnibus and log-linear trend, combined by Bonferroni.
- :func:`count_trend_p_value`: the same question for per-member counts or time shares, which are
  over-dispersed and correlated within a member: Hotelling-type Wald tests, members as replicates.
- :func:`auto_burn_in`: the earliest boundary after which a check passes with enough sub-windows
  left.
- :func:`exposure_probability`: P(event within an exposure of H hours) = 1 - exp(-rate H).
- :func:`rate_ratio_interval`: ratio of two rates with the exact conditional (binomial) interval;
  what it says is :func:`pipeline.analysis.intervals.verdict` against 1.

The rpm bands of a severity curve built from these rates are :mod:`pipeline.analysis.rates.bands`'.

Pure functions of numpy arrays: nothing is read or written, and nothing here draws a random number
(the tests draw theirs from ``numpy.random.default_rng(seed)`` with explicit seeds). Distributions,
the Clopper-Pearson interval and the G test come from scipy; the check of a confidence level is
:func:`pipeline.analysis.intervals.check_confidence`. The module is long because the rate, its
burn-in test and the comparisons share one validation of counts and exposures, and each function
states which variant of its method it implements and why.

One caution on ``segment_first``: the kernel records the first *state* in the event in each
sub-window, so a member already in contact (or in backward whirl) at b has its first event at
exactly b, with no time at risk. Such members count as events here, as the definition asks; for a
long-lasting event state they make the rate a mixture of the prevalence at b and the onset rate,
and 1 - exp(-rate H) is then only an approximation of P(event within H).

References
----------
Garwood, F. (1936). Fiducial limits for the Poisson distribution. Biometrika 28, 437-442.
Clopper, C. J. and Pearson, E. S. (1934). The use of confidence or fiducial limits illustrated in
the case of the binomial. Biometrika 26, 404-413.
Friedman, M. (1982). Piecewise exponential models for survival data with covariates. Annals of
Statistics 10, 101-113.
Breslow, N. E. and Day, N. E. (1987). Statistical Methods in Cancer Research, Vol. II: The Design
and Analysis of Cohort Studies. IARC Scientific Publications 82 (Poisson rates, rate ratios,
tests of trend).
Hotelling, H. (1931). The generalization of Student's ratio. Annals of Mathematical Statistics 2,
360-378.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np
from scipy import optimize, special, stats

from ..intervals import check_confidence, scalar

#: Seconds in an hour: exposures are member-seconds (the kernel's unit), rates are reported per hour.
SECONDS_PER_HOUR = 3600.0

#: Largest |slope| of the log-linear trend, per sub-window, that the fit explores. Adjacent
#: sub-windows then differ by a factor e^40 (about 2e17): when every event lies in the first or
#: the last sub-window the maximum is at infinity, and the profile log-likelihood at this bound is
#: within D (E_total / E_j) e^-40 of its supremum, far below any rounding that matters to a test.
_MAX_LOG_SLOPE = 40.0

#: Float64 rounding units of slack in the degeneracy checks of :func:`count_trend_p_value`: the
#: mean and the covariance of values of magnitude s computed in float64 carry errors of a few
#: ``eps * s`` (and ``(eps * s)**2``); 64 such units are still far below any real variability.
_ROUNDING_ULPS = 64.0

_EPS = float(np.finfo(np.float64).eps)

#: Bound on the distinct (successes, trials, confidence) Clopper-Pearson intervals kept in memory:
#: scipy's exact interval costs milliseconds (two beta quantiles found by root-finding), and a
#: study or a coverage check compares many pairs of counts that repeat.
_CLOPPER_PEARSON_CACHE_SIZE = 1 << 16


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


def _check_events(events, name: str) -> int:
    """``events`` as an int >= 0; an integer-valued float (a sum of a float array) is accepted."""
    events = scalar(events)
    if isinstance(events, (bool, np.bool_)):
        raise ValueError(f"{name} must be a whole number of events >= 0, got {events!r}")
    if isinstance(events, numbers.Integral):
        count = int(events)
    elif isinstance(events, numbers.Real) and float(events).is_integer():
        count = int(events)
    else:
        raise ValueError(f"{name} must be a whole number of events >= 0, got {events!r}")
    if count < 0:
        raise ValueError(f"{name} must be >= 0, got {count}")
    return count


def _check_exposure(exposure, name: str) -> float:
    """``exposure`` as a finite float > 0 (member-time at risk, in the caller's unit)."""
    exposure = scalar(exposure)
    if isinstance(exposure, (bool, np.bool_)) or not isinstance(exposure, numbers.Real):
        raise ValueError(f"{name} must be a finite number > 0 (time at risk), got {exposure!r}")
    exposure = float(exposure)
    if not (math.isfinite(exposure) and exposure > 0.0):
        raise ValueError(f"{name} must be a finite number > 0 (time at risk), got {exposure}")
    return exposure


def _check_start(start, n_windows: int) -> int:
    start = scalar(start)
    if isinstance(start, (bool, np.bool_)) or not isinstance(start, numbers.Integral):
        raise ValueError(f"start must be an integer sub-window index, got {start!r}")
    start = int(start)
    if not 0 <= start < n_windows:
        raise ValueError(f"start must be a sub-window index in 0..{n_windows - 1}, got {start}")
    return start


def _as_bounds(bounds) -> np.ndarray:
    bounds = np.asarray(bounds, dtype=float)
    if bounds.ndim != 1 or bounds.size < 2:
        raise ValueError(f"bounds must be 1-D with K + 1 >= 2 entries, got shape {bounds.shape}")
    if not np.isfinite(bounds).all() or not (np.diff(bounds) > 0).all():
        raise ValueError("bounds must be finite and strictly increasing (s)")
    return bounds


def _as_segment_first(segment_first) -> np.ndarray:
    segment_first = np.asarray(segment_first, dtype=float)
    if segment_first.ndim != 2 or segment_first.shape[1] < 1:
        raise ValueError(f"segment_first must be 2-D (members, sub-windows), got shape {segment_first.shape}")
    if np.isinf(segment_first).any():
        raise ValueError("segment_first must hold event times (s) or NaN (no event), found an infinity")
    return segment_first


# --------------------------------------------------------------------------------------------
# The rate and its exact interval
# --------------------------------------------------------------------------------------------


def poisson_rate_interval(events: int, exposure: float, confidence: float = 0.95) -> tuple[float, float]:
    """Exact two-sided (Garwood 1936) interval for a rate per unit exposure.

    With ``d`` events in exposure ``E`` and ``a = 1 - confidence``::

        low  = chi2.ppf(a / 2, 2 d) / (2 E)          (0 when d = 0)
        high = chi2.ppf(1 - a / 2, 2 d + 2) / (2 E)

    These are the Poisson mean's limits (the chi-square form of the Poisson-gamma identity)
    divided by E. Each tail holds at most a/2, so the coverage is at least the nominal level for a
    Poisson count; for events over a random, censored time at risk (first events of members) the
    count is not exactly Poisson but the coverage stays near nominal (measured in
    ``tests/analysis/test_hazard.py``).

    Parameters
    ----------
    events : int
        Events counted, >= 0 (an integer-valued float is accepted).
    exposure : float
        Time at risk, > 0 and finite, in the unit the rate is wanted per (hours for a rate per
        hour: member-seconds / :data:`SECONDS_PER_HOUR`).
    confidence : float, optional
        Two-sided confidence level in (0, 1).

    Returns
    -------
    (low, high) : tuple of float
        Rate per unit exposure.

    Raises
    ------
    ValueError
        ``events`` negative or not a whole number, ``exposure`` not a finite number > 0,
        ``confidence`` not in (0, 1); the message names the argument.
    """
    events = _check_events(events, "events")
    exposure = _check_exposure(exposure, "exposure")
    confidence = check_confidence(confidence)
    tail = (1.0 - confidence) / 2.0
    low = 0.0 if events == 0 else float(stats.chi2.ppf(tail, 2 * events)) / (2.0 * exposure)
    high = float(stats.chi2.ppf(1.0 - tail, 2 * events + 2)) / (2.0 * exposure)
    return low, high


def first_event_after(segment_first, start: int) -> np.ndarray:
    """Each member's first event time in sub-windows ``start`` .. K-1.

    Parameters
    ----------
    segment_first : array_like of float, shape (n_members, K)
        Time (s) of the first event state in each sub-window, NaN where there is none.
    start : int
        First sub-window looked at, 0 <= start < K.

    Returns
    -------
    numpy.ndarray of float, shape (n_members,)
        The earliest time in those sub-windows (s), NaN for a member with none there.
    """
    segment_first = _as_segment_first(segment_first)
    start = _check_start(start, segment_first.shape[1])
    later = segment_first[:, start:]
    # inf stands in for "none" so that min needs no all-NaN special case (nanmin would warn)
    earliest = np.where(np.isnan(later), np.inf, later).min(axis=1)
    return np.where(np.isinf(earliest), np.nan, earliest)


@dataclass(frozen=True)
class HazardTable:
    """First events and time at risk in each sub-window after a burn-in.

    Attributes
    ----------
    bounds : numpy.ndarray of float, shape (m + 1,)
        The sub-window bounds used (s): ``bounds[start]`` (the burn-in b) to T.
    events : numpy.ndarray of int, shape (m,)
        Members whose first event after b lies in each sub-window (and not after their failure).
    exposure : numpy.ndarray of float, shape (m,)
        Member-seconds at risk in each sub-window: each member from b until its first event after
        b or its end time, whichever is earlier.
    members : int
        Members at risk at b (those observed beyond b).
    """

    bounds: np.ndarray
    events: np.ndarray
    exposure: np.ndarray
    members: int

    @property
    def total_events(self) -> int:
        """First events after b, all sub-windows together."""
        return int(self.events.sum())

    @property
    def total_exposure(self) -> float:
        """Member-seconds at risk after b, all sub-windows together."""
        return float(self.exposure.sum())

    def rate_per_hour(self, confidence: float = 0.95) -> tuple[float, float, float]:
        """(rate, low, high): first-event hazard per hour after b with its Garwood interval
        (:func:`poisson_rate_interval`); all NaN when no member-time is at risk."""
        confidence = check_confidence(confidence)
        hours = self.total_exposure / SECONDS_PER_HOUR
        if not hours > 0.0:
            return math.nan, math.nan, math.nan
        low, high = poisson_rate_interval(self.total_events, hours, confidence)
        return self.total_events / hours, low, high


def segment_hazard(segment_first, bounds, end_time, start: int) -> HazardTable:
    """Events and member-seconds at risk in each sub-window after the burn-in ``bounds[start]``.

    Every member observed beyond b = ``bounds[start]`` is at risk from b. Its first event t1 at or
    after b (:func:`first_event_after`) ends its time at risk, and so does its end time; its
    exposure in sub-window j is the length of the overlap of [b_j, b_{j+1}) with
    [b, min(t1, end_time)]. The event counts, in the sub-window that holds t1 (t1 = T in the last),
    when t1 <= end_time: an event at the failure time is still an event; one after it (which the
    kernel does not record) would be censored. A member with end_time <= b contributes nothing
    and is not among ``members``.

    This is the piecewise-exponential table: its Poisson likelihood in a rate per sub-window is
    the censored-survival likelihood of the first event after b (Friedman 1982), so the rate
    events / exposure, its Garwood interval and the tests of :func:`hazard_trend_p_value` apply.

    Parameters
    ----------
    segment_first : array_like of float, shape (n_members, K)
        Time (s) of the first event state in each sub-window, NaN where none; a time must lie in
        its own sub-window.
    bounds : array_like of float, shape (K + 1,)
        Sub-window bounds (s), strictly increasing, 0 first and T last.
    end_time : array_like of float, shape (n_members,)
        Time (s) up to which each member was observed: T, or its failure time.
    start : int
        Index of the burn-in boundary, 0 <= start < K.

    Returns
    -------
    HazardTable
        With m = K - start sub-windows; its arrays are read-only.

    Raises
    ------
    ValueError
        Shapes that disagree, bounds not strictly increasing, a time outside its sub-window, a
        NaN end time, or ``start`` out of range.
    """
    bounds = _as_bounds(bounds)
    segment_first = _as_segment_first(segment_first)
    n_members, n_windows = segment_first.shape
    if n_windows != bounds.size - 1:
        raise ValueError(f"segment_first has {n_windows} sub-windows but bounds has {bounds.size} entries "
                         f"(K + 1 = {n_windows + 1} expected)")
    end_time = np.asarray(end_time, dtype=float)
    if end_time.shape != (n_members,):
        raise ValueError(f"end_time must have shape ({n_members},), got {end_time.shape}")
    if np.isnan(end_time).any():
        raise ValueError("end_time must be known for every member (s), found NaN")
    start = _check_start(start, n_windows)
    recorded = ~np.isnan(segment_first)
    outside = recorded & ((segment_first < bounds[:-1]) | (segment_first > bounds[1:]))
    if outside.any():
        member, window = np.argwhere(outside)[0]
        raise ValueError(f"segment_first[{member}, {window}] = {segment_first[member, window]} s lies outside "
                         f"its sub-window [{bounds[window]}, {bounds[window + 1]}]")

    used = bounds[start:]
    n_used = used.size - 1
    first = first_event_after(segment_first, start)
    at_risk = end_time > used[0]
    first, end = first[at_risk], end_time[at_risk]
    has_event = ~np.isnan(first) & (first <= end)
    stop = np.where(has_event, first, end)
    # overlap of [b_j, b_{j+1}) with [b, stop]; b_j >= b for every sub-window used
    overlap = np.minimum(used[None, 1:], stop[:, None]) - used[None, :-1]
    exposure = np.clip(overlap, 0.0, None).sum(axis=0)
    # the sub-window holding t1: b_j <= t1 < b_{j+1}, with t1 = T in the last
    window = np.clip(np.searchsorted(used, first[has_event], side="right") - 1, 0, n_used - 1)
    events = np.bincount(window, minlength=n_used).astype(np.int64)
    for array in (used, events, exposure):
        array.flags.writeable = False
    return HazardTable(bounds=used, events=events, exposure=exposure, members=int(at_risk.sum()))


# --------------------------------------------------------------------------------------------
# Is the hazard constant after the burn-in?
# --------------------------------------------------------------------------------------------


def _as_event_table(events, exposure) -> tuple[np.ndarray, np.ndarray]:
    events = np.asarray(events, dtype=float)
    exposure = np.asarray(exposure, dtype=float)
    if events.ndim != 1 or events.shape != exposure.shape:
        raise ValueError(f"events and exposure must be 1-D of one length, got shapes {events.shape} "
                         f"and {exposure.shape}")
    if not (np.isfinite(events).all() and (events >= 0).all() and (events == np.round(events)).all()):
        raise ValueError("events must hold whole numbers >= 0")
    if not (np.isfinite(exposure).all() and (exposure >= 0).all()):
        raise ValueError("exposure must hold finite times at risk >= 0")
    if (events[exposure == 0] > 0).any():
        raise ValueError("a sub-window with exposure 0 cannot hold an event")
    return events, exposure


def _trend_log_likelihood(slope: float, events: np.ndarray, log_exposure: np.ndarray, x: np.ndarray) -> float:
    """Profile log-likelihood of the slope of ``rate_j = exp(a + slope x_j)``, the intercept a
    maximised out (the multinomial likelihood of the counts given their total), up to a constant."""
    return float(slope * (events @ x) - events.sum() * special.logsumexp(log_exposure + slope * x))


def _trend_score(slope: float, events: np.ndarray, log_exposure: np.ndarray, x: np.ndarray) -> float:
    """Derivative of :func:`_trend_log_likelihood`: observed minus fitted sum of x, decreasing in slope."""
    weights = special.softmax(log_exposure + slope * x)
    return float(events @ x - events.sum() * (weights @ x))


def _log_linear_trend_p_value(events: np.ndarray, exposure: np.ndarray, x: np.ndarray) -> float:
    """Likelihood-ratio test (1 df) of ``rate_j = exp(a + b x_j)`` against b = 0."""
    log_exposure = np.log(exposure)
    x = x - x.mean()  # centred: the same fit, better conditioned exponentials
    # the profile log-likelihood is concave in the slope, so its score is decreasing and has at
    # most one root; with every event at one end of x the maximum is at infinity (the bound)
    if _trend_score(_MAX_LOG_SLOPE, events, log_exposure, x) >= 0.0:
        slope = _MAX_LOG_SLOPE
    elif _trend_score(-_MAX_LOG_SLOPE, events, log_exposure, x) <= 0.0:
        slope = -_MAX_LOG_SLOPE
    else:
        slope = optimize.brentq(_trend_score, -_MAX_LOG_SLOPE, _MAX_LOG_SLOPE,
                                args=(events, log_exposure, x), xtol=1e-12)
    statistic = 2.0 * (_trend_log_likelihood(slope, events, log_exposure, x)
                       - _trend_log_likelihood(0.0, events, log_exposure, x))
    # the chi-square(1) survival function, as stats.chi2.sf evaluates it (special.chdtrc) without
    # that wrapper's argument checks; max: rounding at the null
    return float(special.chdtrc(1, max(statistic, 0.0)))


def hazard_trend_p_value(events, exposure) -> float:
    """p-value of "the hazard is constant" against a piecewise-constant hazard that is not.

    Two likelihood-ratio tests for Poisson counts ``d_j`` with exposures ``E_j``, the
    sub-windows with zero exposure dropped:

    - omnibus: one rate per sub-window against a common rate, the G test
      ``2 sum d_j log(d_j / (E_j D / E))`` (``scipy.stats.power_divergence`` with
      ``lambda_="log-likelihood"``) on (number of sub-windows kept - 1) df;
    - trend: ``rate_j = exp(a + b j)`` (j the sub-window's index) against b = 0, on 1 df, the
      slope fitted exactly by solving the score equation (``scipy.optimize.brentq``). Against a
      slow monotone transient, the usual shape of a start-up, it is far more powerful than the
      omnibus test, which spreads its power over every pattern.

    The result is ``min(1, 2 min(p_omnibus, p_trend))`` (Bonferroni over the two tests). With two
    sub-windows kept the two tests coincide and the doubling is merely conservative. Both tests
    use the chi-square approximation of the likelihood ratio, adequate from a few events per
    sub-window on; with fewer it tends to be conservative.

    Parameters
    ----------
    events : array_like of int, shape (m,)
        Events in each sub-window (e.g. :attr:`HazardTable.events`).
    exposure : array_like of float, shape (m,)
        Time at risk in each sub-window, any unit (e.g. :attr:`HazardTable.exposure`, s).

    Returns
    -------
    float
        In [0, 1]; 1.0 with no event at all or fewer than two sub-windows with exposure.

    Raises
    ------
    ValueError
        Shapes that differ, a count that is not a whole number >= 0, a negative or non-finite
        exposure, or an event in a sub-window without exposure.
    """
    events, exposure = _as_event_table(events, exposure)
    kept = exposure > 0
    index = np.arange(events.size, dtype=float)[kept]
    events, exposure = events[kept], exposure[kept]
    total = events.sum()
    if total == 0 or events.size < 2:
        return 1.0
    expected = total * exposure / exposure.sum()
    p_omnibus = float(stats.power_divergence(events, expected, lambda_="log-likelihood").pvalue)
    p_trend = _log_linear_trend_p_value(events, exposure, index)
    return min(1.0, 2.0 * min(p_omnibus, p_trend))


def _hotelling_zero_mean_p_value(contrasts: np.ndarray) -> float | None:
    """p-value of Hotelling's one-sample test that the rows of ``contrasts`` (n, q) have mean 0.

    ``T2 = n ybar' S^-1 ybar`` with S the sample covariance (ddof 1), referred to
    ``(n - r) / (r (n - 1)) T2 ~ F(r, n - r)``, r the rank of S. Directions in which every member
    has the same contrast (zero variance) carry no sampling variability: the covariance is
    singular there, so they are dropped (the pseudo-inverse) when the common value is 0 (they say
    nothing against equal means) and decide the test (p = 0) when it is not (the means then differ
    in every member alike). None when n - r < 1: no degrees of freedom are left for the
    covariance.
    """
    n, q = contrasts.shape
    mean = contrasts.mean(axis=0)
    centred = contrasts - mean
    covariance = centred.T @ centred / (n - 1)
    eigenvalues, eigenvectors = np.linalg.eigh(covariance)
    scale = float(np.abs(contrasts).max(initial=0.0))
    floor = max(_ROUNDING_ULPS * q * _EPS * float(eigenvalues.max(initial=0.0)),
                (_ROUNDING_ULPS * _EPS * scale) ** 2)
    along = eigenvectors.T @ mean
    degenerate = eigenvalues <= floor
    if (np.abs(along[degenerate]) > _ROUNDING_ULPS * _EPS * scale * math.sqrt(q)).any():
        return 0.0
    rank = int((~degenerate).sum())
    if rank == 0:
        return 1.0
    if n - rank < 1:
        return None
    t2 = n * float(np.sum(along[~degenerate] ** 2 / eigenvalues[~degenerate]))
    f_statistic = (n - rank) / (rank * (n - 1)) * t2
    # F(rank, n - rank) survival function, as stats.f.sf evaluates it (special.fdtrc) without
    # that wrapper's argument checks (the stationarity test runs once per scenario and window)
    return float(special.fdtrc(rank, n - rank, f_statistic))


def count_trend_p_value(per_member) -> float:
    """p-value of "the mean of a per-member quantity is the same in every sub-window".

    For recurrent counts (impacts per second of each member in each sub-window) and time shares,
    a Poisson test is wrong: impacts come in bursts (over-dispersion) and a member that hits the
    wall often in one sub-window does so in the next (correlation within a member). Members are
    independent replicates, so the test works on each member's vector of sub-window values:

    - omnibus: Hotelling's one-sample T^2 test that the m - 1 successive differences
      ``x_{j+1} - x_j`` have mean 0, with the members' own covariance of those differences;
    - trend: the 1-df Wald test of the linear contrast ``sum_j (j - jbar) x_j`` (a t test on the
      members' contrasts), far more powerful against a slow monotone transient;

    combined by Bonferroni, ``min(1, 2 min(p_omnibus, p_trend))``. Each T^2 is referred to its F
    form, ``(n - r) / (r (n - 1)) T^2 ~ F(r, n - r)`` (r = m - 1 for the omnibus when the
    covariance has full rank, 1 for the trend, where it is the square of Student's t on n - 1 df),
    not to chi-square(r): the F law is exact for normal member vectors and accounts for the
    covariance being estimated, whereas the chi-square limit rejects too often with a few tens
    of members and several sub-windows; for large n the two agree.

    A singular covariance (every member with the same difference between two sub-windows, e.g.
    all zeros in both) is handled by dropping its zero-variance directions (see
    :func:`_hotelling_zero_mean_p_value`): all-equal input gives 1.0. With fewer members than
    sub-windows the omnibus test has no degrees of freedom left and the trend test alone decides
    (no Bonferroni factor).

    Parameters
    ----------
    per_member : array_like of float, shape (n_members, m)
        The quantity in each member (row) and sub-window (column), e.g. impacts per second or a
        time share. A row holding a NaN (a failed member) is dropped.

    Returns
    -------
    float
        In [0, 1].

    Raises
    ------
    ValueError
        Not 2-D, fewer than two sub-windows, an infinite value, or fewer than two complete rows.
    """
    values = np.asarray(per_member, dtype=float)
    if values.ndim != 2 or values.shape[1] < 2:
        raise ValueError(f"per_member must be 2-D (members, sub-windows >= 2), got shape {values.shape}")
    if np.isinf(values).any():
        raise ValueError("per_member must hold finite values or NaN (failed member), found an infinity")
    values = values[~np.isnan(values).any(axis=1)]
    n, m = values.shape
    if n < 2:
        raise ValueError(f"per_member needs at least 2 members without NaN to estimate a covariance, got {n}")
    successive = np.diff(values, axis=1)                       # (n, m - 1)
    slope = np.arange(m, dtype=float) - (m - 1) / 2.0          # the centred index j - jbar
    linear = (values @ slope)[:, None]                         # (n, 1)
    p_values = [p for p in (_hotelling_zero_mean_p_value(successive), _hotelling_zero_mean_p_value(linear))
                if p is not None]
    return min(1.0, len(p_values) * min(p_values))


# --------------------------------------------------------------------------------------------
# The burn-in
# --------------------------------------------------------------------------------------------


def auto_burn_in(p_value_at: Callable[[int], float], n_segments: int, min_segments: int = 4,
                 alpha: float = 0.05) -> int | None:
    """The earliest burn-in boundary after which the stationarity check passes.

    Tries k = 0, 1, ..., n_segments - min_segments in order and returns the first k with
    ``p_value_at(k) >= alpha`` (a NaN p-value does not pass). To require several checks at once
    (the hazard, the impact rate, the contact share), pass the smallest of their p-values: every
    check must then pass, which errs towards a later burn-in.

    Passing is not proof of stationarity: it says no transient was detected in the sub-windows
    left, and the test has less power the fewer sub-windows and events remain. Stopping at the
    first pass also tends to accept slightly early when the transient is small against the noise.

    Parameters
    ----------
    p_value_at : callable int -> float
        p-value of the check applied to sub-windows k .. K-1, for the hazard::

            def p_value_at(k):
                table = segment_hazard(segment_first, bounds, end_time, k)
                return hazard_trend_p_value(table.events, table.exposure)

        and for impacts ``lambda k: count_trend_p_value(impacts_per_second[:, k:])``.
    n_segments : int
        K, the number of sub-windows (the study's ``simulation.sub_windows``).
    min_segments : int, optional
        Fewest sub-windows that must remain after the burn-in, >= 2.
    alpha : float, optional
        Level of the check, in (0, 1).

    Returns
    -------
    int or None
        The index k of the boundary ``bounds[k]``; None when no k passes.

    Raises
    ------
    ValueError
        ``min_segments`` < 2, ``n_segments`` < ``min_segments`` (the message names
        ``sub_windows`` and the number needed), ``alpha`` not in (0, 1).
    """
    if isinstance(min_segments, bool) or not isinstance(min_segments, numbers.Integral) or min_segments < 2:
        raise ValueError(f"min_segments must be an integer >= 2 (a constant rate needs two sub-windows to "
                         f"test), got {min_segments!r}")
    if isinstance(n_segments, bool) or not isinstance(n_segments, numbers.Integral):
        raise ValueError(f"sub_windows (n_segments) must be an integer, got {n_segments!r}")
    if n_segments < min_segments:
        raise ValueError(f"sub_windows = {n_segments} is too few for the burn-in search: at least "
                         f"{min_segments} sub-windows are needed (min_segments = {min_segments} must remain "
                         f"after the burn-in); set simulation.sub_windows >= {min_segments}")
    alpha = float(alpha)
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must lie in (0, 1), got {alpha}")
    for start in range(int(n_segments) - int(min_segments) + 1):
        if float(p_value_at(start)) >= alpha:  # NaN >= alpha is False: an unknown p does not pass
            return start
    return None


# --------------------------------------------------------------------------------------------
# From a rate to a probability, and two rates compared
# --------------------------------------------------------------------------------------------


def exposure_probability(rate_per_hour, hours):
    """P(at least one event within an exposure of ``hours``) at a constant rate: ``1 - exp(-rate H)``.

    Computed as ``-expm1(-rate H)``, exact also for the small products of a rare event where
    ``1 - exp`` would lose every digit. Vectorised: arrays broadcast. A NaN rate gives NaN.

    Parameters
    ----------
    rate_per_hour : float or array_like of float
        Event rate per hour, >= 0 (or NaN: unknown).
    hours : float or array_like of float
        Exposure, hours, finite and > 0.

    Returns
    -------
    float or numpy.ndarray
        A float for scalar inputs, else an array of the broadcast shape.

    Raises
    ------
    ValueError
        ``hours`` (the exposure) not a number, NaN, infinite or <= 0; a negative rate.
    """
    if isinstance(hours, (bool, np.bool_, str, bytes)):
        raise ValueError(f"exposure (hours) must be a finite number > 0, got {hours!r}")
    try:
        hours_array = np.asarray(hours, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"exposure (hours) must be a finite number > 0, got {hours!r}") from None
    if not (np.isfinite(hours_array).all() and (hours_array > 0).all()):
        raise ValueError(f"exposure (hours) must be finite and > 0, got {hours!r}")
    if isinstance(rate_per_hour, (bool, np.bool_, str, bytes)):
        raise ValueError(f"rate_per_hour must be a number >= 0, got {rate_per_hour!r}")
    try:
        rate = np.asarray(rate_per_hour, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"rate_per_hour must be a number >= 0, got {rate_per_hour!r}") from None
    if (rate < 0).any():  # NaN compares False: an unknown rate passes through as NaN
        raise ValueError(f"rate_per_hour must be >= 0, got {rate_per_hour!r}")
    probability = -np.expm1(-rate * hours_array)
    return float(probability) if probability.ndim == 0 else probability


def rate_ratio_interval(events_a, exposure_a, events_b, exposure_b,
                        confidence: float = 0.95) -> tuple[float, float, float]:
    """Ratio of two rates, a over b, with the exact conditional (binomial) interval.

    Given the total n = d_a + d_b, d_a is Binomial(n, pi) with
    ``pi = rho E_a / (rho E_a + E_b)``, rho the rate ratio. The Clopper-Pearson interval of pi
    (``scipy.stats.binomtest(d_a, n).proportion_ci(confidence, method="exact")``) maps through
    ``rho = pi / (1 - pi) * E_b / E_a`` to an interval for rho whose coverage is at least the
    nominal level for independent Poisson counts (Breslow and Day 1987).

    With common random numbers the two designs' counts are positively correlated, so the
    variance of their difference is smaller than independence assumes: this interval is then
    conservative (wider than needed), never anti-conservative on that account.

    Parameters
    ----------
    events_a, events_b : int
        Events of design a (the candidate) and b (the baseline), >= 0.
    exposure_a, exposure_b : float
        Their times at risk, > 0, in one unit.
    confidence : float, optional
        Two-sided confidence level in (0, 1).

    Returns
    -------
    (ratio, low, high) : tuple of float
        ``(d_a / E_a) / (d_b / E_b)`` and its interval. With n = 0 the ratio is NaN and the interval
        (0, inf); low is 0 when d_a = 0, high is inf when d_b = 0 (the ratio is then inf).

    Raises
    ------
    ValueError
        A count not a whole number >= 0, an exposure not finite and > 0, or ``confidence`` not in
        (0, 1); the message names the argument.
    """
    events_a = _check_events(events_a, "events_a")
    exposure_a = _check_exposure(exposure_a, "exposure_a")
    events_b = _check_events(events_b, "events_b")
    exposure_b = _check_exposure(exposure_b, "exposure_b")
    confidence = check_confidence(confidence)
    total = events_a + events_b
    if total == 0:
        return math.nan, 0.0, math.inf
    ratio = math.inf if events_b == 0 else (events_a / exposure_a) / (events_b / exposure_b)
    pi_low, pi_high = _clopper_pearson(events_a, total, confidence)

    def to_ratio(pi: float) -> float:
        return math.inf if pi >= 1.0 else pi / (1.0 - pi) * exposure_b / exposure_a

    low = 0.0 if events_a == 0 else to_ratio(pi_low)
    high = math.inf if events_b == 0 else to_ratio(pi_high)
    return ratio, low, high


@lru_cache(maxsize=_CLOPPER_PEARSON_CACHE_SIZE)
def _clopper_pearson(successes: int, trials: int, confidence: float) -> tuple[float, float]:
    """Exact (Clopper-Pearson) interval (low, high) of ``successes`` in ``trials`` >= 1, from scipy."""
    ci = stats.binomtest(successes, trials).proportion_ci(confidence_level=confidence, method="exact")
    return float(ci.low), float(ci.high)
