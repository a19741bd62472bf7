"""The edge of a safe range: the speed at which an onset rate crosses its target, with an interval,
from the lattice points around the crossing.

What this module is for: an edge read as "the last lattice speed classified safe" moves by a
lattice step when the seed changes, and a point whose interval straddles the target decides it by
its estimate. Near an edge the log-rate is close to linear in rpm over a few rpm (the rate grows
about 2-3x per rpm there), so the points around the crossing are pooled in one model:

    onsets_i ~ Poisson(E_i * target * exp(slope * (rpm_i - edge)))

(a Poisson regression of the onsets with the member-hours at risk E_i as offset, parametrized by
the crossing itself; ``slope`` > 0 for a rising edge, < 0 for a falling one). The point estimate
is the maximum-likelihood edge, the interval the profile-likelihood one: every edge whose
deviance 2 (l(max) - max_slope l(edge, slope)) stays within the chi-square(1) quantile
(Venzon and Moolgavkar 1988). The slope is held to the edge's side (a rising edge never borrows a
falling slope) and to at most :data:`MAX_SLOPE` per rpm, which leaves a step between two points
possible. Where the straight line does not fit the points (its deviance against the saturated
model, chi-square with points - 2 degrees of freedom, at 5 %), the edge is read from the two
points beside the crossing alone: the log-rate interpolated between them, the least a curve
between two lattice speeds can assume.

On curves whose log-rate is linear with slopes of 0.7-1.2 per rpm, sampled the way the design
review samples, the interval covers the true crossing in at least 93 of 100 seeds and is at most
+-0.5 rpm in at least 90 of 100 (``python -m benchmarks.edge_coverage``;
tests/analysis/test_edge_coverage.py).

Pure functions of numpy arrays.

References
----------
Venzon, D. J. and Moolgavkar, S. H. (1988). A method for computing profile-likelihood-based
confidence intervals. Applied Statistics 37, 87-94.
McCullagh, P. and Nelder, J. A. (1989). Generalized Linear Models, 2nd ed. Chapman and Hall
(Poisson regression with an offset; the deviance as a test of fit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from ..intervals import check_confidence

RISING, FALLING = "rising", "falling"

#: Largest |slope| of the log-rate the fit explores, per rpm: e^20 between two speeds 1 rpm apart
#: is a step for every purpose (the steepest edges measured are 2-3 per rpm), and a bound keeps
#: the profile finite where the onsets sit on one side only.
MAX_SLOPE = 20.0

#: Level of the test of fit of the straight log-rate line over the points of a window.
LACK_OF_FIT_ALPHA = 0.05

#: Spacing of the grid on which the profile deviance is evaluated before its crossings are
#: interpolated, rpm: far below the 0.1 rpm to which an edge is reported.
GRID_STEP = 0.002

#: Newton iterations of the inner fit of the slope at a fixed edge (it is concave in the slope,
#: so a bounded Newton from the middle converges in well under this many).
_NEWTON_STEPS = 60

BASIS_LINE = "log-linear"
BASIS_PAIR = "two points"

@dataclass(frozen=True)
class EdgeFit:
    """An edge and its interval.

    Attributes
    ----------
    side : :data:`RISING` (the rate rises through the target as rpm rises) or :data:`FALLING`.
    edge_rpm : the maximum-likelihood crossing, rpm.
    edge_low, edge_high : its interval at ``confidence``, rpm; where the deviance stays within
        the quantile up to the end of the points, that end (and ``open_low`` / ``open_high``).
    slope_per_rpm : the fitted slope of the log-rate, 1/rpm (at the edge estimate).
    rpm : the speeds the fit used.
    events : onsets in them, in all.
    exposure_hours : member-hours at risk in them, in all.
    lack_of_fit_p : p-value of the straight line against the points (NaN with two points).
    basis : :data:`BASIS_LINE` or :data:`BASIS_PAIR` (the line did not fit: the two points
        beside the crossing).
    """

    side: str
    edge_rpm: float
    edge_low: float
    edge_high: float
    open_low: bool
    open_high: bool
    slope_per_rpm: float
    rpm: tuple[float, ...]
    events: int
    exposure_hours: float
    lack_of_fit_p: float
    basis: str

    @property
    def half_width(self) -> float:
        """Half the interval's width, rpm (inf when it is open)."""
        if self.open_low or self.open_high:
            return math.inf
        return (self.edge_high - self.edge_low) / 2.0


def _inputs(rpm, events, exposure_hours, target):
    rpm = np.asarray(rpm, dtype=np.float64)
    events = np.asarray(events, dtype=np.float64)
    exposure = np.asarray(exposure_hours, dtype=np.float64)
    if rpm.ndim != 1 or rpm.size < 2 or events.shape != rpm.shape or exposure.shape != rpm.shape:
        raise ValueError(f"an edge needs at least two points with one rpm, onset count and exposure each, got shapes "
                         f"{rpm.shape}, {events.shape}, {exposure.shape}")
    if not (np.isfinite(rpm).all() and (np.diff(rpm) > 0).all()):
        raise ValueError("the rpm of an edge's points must be finite and increasing")
    if not (np.isfinite(events).all() and (events >= 0).all() and (events == np.round(events)).all()):
        raise ValueError("onset counts must be whole numbers >= 0")
    if not (np.isfinite(exposure).all() and (exposure > 0).all()):
        raise ValueError("every point of an edge needs a finite time at risk > 0 (member-hours)")
    target = float(target)
    if not (math.isfinite(target) and target > 0):
        raise ValueError(f"the target must be a rate per hour > 0, got {target}")
    return rpm, events, exposure, target


def _profile(edges: np.ndarray, rpm: np.ndarray, events: np.ndarray, exposure: np.ndarray,
             target: float) -> tuple[np.ndarray, np.ndarray]:
    """(log-likelihood maximized over the slope in [0, MAX_SLOPE], that slope) at each edge of
    ``edges``, for a rising edge (a falling one is passed mirrored: rpm -> -rpm), up to a constant.

    For a fixed edge the log-likelihood sum d x s - target sum E exp(s x), x = rpm - edge, is
    concave in the slope s, so its score decreases and a bounded Newton iteration (bisection
    where a step leaves the bracket) finds the maximum, vectorized over the edges."""
    x = rpm[None, :] - edges[:, None]  # (G, m)
    dx = events @ x.T  # (G,): sum d_i x_i
    low = np.zeros(len(edges))
    high = np.full(len(edges), MAX_SLOPE)

    def score(s):
        return dx - target * (exposure[None, :] * x * np.exp(s[:, None] * x)).sum(axis=1)

    # the bracket's ends where the maximum lies on them
    at_low = score(low) <= 0.0
    at_high = score(high) >= 0.0
    s = np.where(at_low, 0.0, np.where(at_high, MAX_SLOPE, MAX_SLOPE / 8.0))
    free = ~(at_low | at_high)
    for _ in range(_NEWTON_STEPS):
        if not free.any():
            break
        e = np.exp(s[:, None] * x)
        g = dx - target * (exposure[None, :] * x * e).sum(axis=1)
        h = -target * (exposure[None, :] * x * x * e).sum(axis=1)
        low = np.where(free & (g > 0), s, low)
        high = np.where(free & (g <= 0), s, high)
        step = np.where(h < 0, -g / np.where(h < 0, h, -1.0), 0.0)
        proposal = s + step
        outside = (proposal <= low) | (proposal >= high) | ~np.isfinite(proposal)
        proposal = np.where(outside, 0.5 * (low + high), proposal)
        converged = free & (np.abs(proposal - s) <= 1e-10 * (1.0 + np.abs(s)))
        s = np.where(free, proposal, s)
        free &= ~converged
    log_mu = np.log(target) + np.log(exposure)[None, :] + s[:, None] * x
    loglik = (events[None, :] * log_mu - np.exp(log_mu)).sum(axis=1)
    return loglik, s


def _saturated(events: np.ndarray) -> float:
    """The saturated model's log-likelihood (mu = d), with the same constant as :func:`_profile`."""
    positive = events > 0
    return float((events[positive] * np.log(events[positive]) - events[positive]).sum())


def fit_edge(rpm, events, exposure_hours, target: float, side: str = RISING,
             confidence: float = 0.95) -> EdgeFit:
    """The crossing of ``target`` by the log-linear rate through the points, with its
    profile-likelihood interval; the two points beside the crossing alone where the line does
    not fit (module docstring).

    Parameters
    ----------
    rpm : (m,) increasing speeds, rpm, m >= 2.
    events : (m,) onsets at each.
    exposure_hours : (m,) member-hours at risk at each, > 0.
    target : the rate per hour whose crossing is sought.
    side : :data:`RISING` or :data:`FALLING`.
    confidence : level of the interval.
    """
    rpm, events, exposure, target = _inputs(rpm, events, exposure_hours, target)
    if side not in (RISING, FALLING):
        raise ValueError(f"side must be {RISING!r} or {FALLING!r}, got {side!r}")
    confidence = check_confidence(confidence)
    fit = _fit(rpm, events, exposure, target, side, confidence)
    if len(rpm) >= 3 and fit.lack_of_fit_p < LACK_OF_FIT_ALPHA:
        pair = _pair_beside(rpm, events / exposure, target, side, fit.edge_rpm)
        two = _fit(rpm[pair], events[pair], exposure[pair], target, side, confidence)
        return EdgeFit(two.side, two.edge_rpm, two.edge_low, two.edge_high, two.open_low, two.open_high,
                       two.slope_per_rpm, two.rpm, two.events, two.exposure_hours, fit.lack_of_fit_p, BASIS_PAIR)
    return fit


def _pair_beside(rpm: np.ndarray, rates: np.ndarray, target: float, side: str, edge: float) -> np.ndarray:
    """The indices of the two neighbouring points whose rates cross the target the way ``side``
    says (below, then above for a rising edge), the pair nearest ``edge`` (the line's estimate)
    when several do; where none does (noise), the pair whose span holds ``edge``."""
    below = rates <= target if side == RISING else rates > target
    crossing = np.flatnonzero(below[:-1] & ~below[1:])
    if len(crossing):
        lower = int(crossing[np.argmin(np.abs((rpm[crossing] + rpm[crossing + 1]) / 2 - edge))])
        return np.array([lower, lower + 1])
    upper = int(np.clip(np.searchsorted(rpm, edge, side="right"), 1, len(rpm) - 1))
    return np.array([upper - 1, upper])


def _fit(rpm: np.ndarray, events: np.ndarray, exposure: np.ndarray, target: float, side: str,
         confidence: float) -> EdgeFit:
    mirror = -1.0 if side == FALLING else 1.0
    x = mirror * rpm  # a falling edge is a rising one in -rpm
    low_end, high_end = (x.min(), x.max())
    grid = np.linspace(low_end, high_end, max(3, int(math.ceil((high_end - low_end) / GRID_STEP)) + 1))
    loglik, slopes = _profile(grid, x, events, exposure, target)
    best = int(np.argmax(loglik))
    deviance = 2.0 * (loglik[best] - loglik)
    quantile = float(stats.chi2.ppf(confidence, 1))
    inside = deviance <= quantile
    # the interval: the run of grid points within the quantile that holds the maximum, its ends
    # interpolated linearly between the grid points on either side of the quantile
    first = best
    while first > 0 and inside[first - 1]:
        first -= 1
    last = best
    while last < len(grid) - 1 and inside[last + 1]:
        last += 1

    def crossing(i_in: int, i_out: int) -> float:
        d_in, d_out = deviance[i_in], deviance[i_out]
        w = (quantile - d_in) / (d_out - d_in) if d_out != d_in else 0.0
        return float(grid[i_in] + w * (grid[i_out] - grid[i_in]))

    open_low, open_high = first == 0, last == len(grid) - 1
    low = float(grid[0]) if open_low else crossing(first, first - 1)
    high = float(grid[-1]) if open_high else crossing(last, last + 1)
    edge = float(grid[best])
    lack = math.nan
    if len(rpm) >= 3:  # the line's deviance against the saturated model, points - 2 degrees of freedom
        g2 = max(2.0 * (_saturated(events) - float(loglik[best])), 0.0)
        lack = float(stats.chi2.sf(g2, len(rpm) - 2))
    if mirror < 0:  # back to rpm: the ends swap
        edge, low, high, open_low, open_high = -edge, -high, -low, open_high, open_low
    return EdgeFit(side, edge, low, high, bool(open_low), bool(open_high), float(mirror * slopes[best]),
                   tuple(float(r) for r in rpm), int(events.sum()), float(exposure.sum()), lack, BASIS_LINE)
