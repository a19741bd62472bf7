"""Where a probability crosses a level along a swept parameter: the Monte Carlo version of the
paper's critical rotation speed and length (section 4, Figs. 10-11).

Contract: :func:`crossing` takes the rows of one series (one sweep, medium and law) of the
scenario view (:func:`pipeline.analysis.summary.scenario_view`) or, with ``results``, the
per-realization outcomes, fits a logistic curve by maximum likelihood and returns the crossing
with a bootstrap interval; :func:`crossings_table` does it for every series of the sweeps whose
role is a critical value of the paper. Pure functions of tables; the unit of a crossing is that
of the swept key (rpm, m). A crossing the fit puts outside the swept values is reported as
``'outside sweep'`` without a number (an extrapolation is not an estimate), and a bootstrap bound
out of all proportion to the sweep (a degenerate refit) as NaN with a note, never as a number.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pandas as pd
from scipy import optimize, special

from ...reference.paper import CRITICAL_VALUES, CROSSING_LEVEL, Role
from ..probabilities import EVENTS, event_outcomes, require_columns, wilson_interval

#: Ridge weight on the standardized logistic coefficients: keeps the fit finite on separable data
#: (a step from all-0 to all-1 between two grid points), negligible otherwise.
LOGISTIC_RIDGE = 1e-3

CROSSINGS_COLUMNS = ["role", "group", "medium", "law", "parameter", "estimate", "low", "high", "status", "paper_value",
                     "note"]

#: The status of a crossing the fitted curve puts outside the swept values: an extrapolation,
#: not an estimate (no number is reported; the note says on which side and where the curve went).
OUTSIDE_SWEEP = "outside sweep"

#: A bootstrap bound farther than this many sweep spans beyond either end of the sweep comes from
#: degenerate refits (a slope near 0 sends the crossing to infinity): it is reported as NaN (the
#: interval is unbounded on that side) with a note, never as a number.
BOUND_SPANS = 1.0

#: The sweeps whose crossings stand for the paper's critical values.
CRITICAL_ROLES = (Role.RPM_CRITICAL, Role.LENGTH_CRITICAL)


def _logistic_nll(theta: np.ndarray, z: np.ndarray, k: np.ndarray, n: np.ndarray) -> tuple[float, np.ndarray]:
    a, b = theta
    eta = a + b * z
    # -log L = sum k log(1 + e^-eta) + (n - k) log(1 + e^eta)
    value = float(np.sum(k * np.logaddexp(0.0, -eta) + (n - k) * np.logaddexp(0.0, eta)))
    # 1 / (1 + e^-eta), stable: the function stats.logistic.cdf evaluates, without that wrapper's
    # argument checks, which dominated the bootstrap's refits
    p = special.expit(eta)
    residual = n * p - k
    grad = np.array([residual.sum(), (residual * z).sum()])
    value += 0.5 * LOGISTIC_RIDGE * float(a * a + b * b)
    grad += LOGISTIC_RIDGE * theta
    return value, grad


def fit_logistic(z: np.ndarray, k: np.ndarray, n: np.ndarray) -> tuple[float, float]:
    """Maximum-likelihood (a, b) of P = 1/(1 + exp(-(a + b z))) to binomial counts.

    Parameters
    ----------
    z : (standardized) abscissa of each point.
    k : successes at each point.
    n : trials at each point (> 0).

    Returns
    -------
    (a, b); a tiny ridge (:data:`LOGISTIC_RIDGE`) keeps them finite on separable data.
    """
    z, k, n = (np.asarray(v, dtype=np.float64) for v in (z, k, n))
    pooled = (k.sum() + 0.5) / (n.sum() + 1.0)
    start = np.array([math.log(pooled / (1.0 - pooled)), 0.0])
    fit = optimize.minimize(_logistic_nll, start, args=(z, k, n), jac=True, method="BFGS",
                            options={"gtol": 1e-8, "maxiter": 500})
    return float(fit.x[0]), float(fit.x[1])


def _level_crossing(a: float, b: float, level: float, centre: float, scale: float) -> float:
    target = math.log(level / (1.0 - level))
    if b == 0.0:
        return math.copysign(math.inf, target - a) if target != a else centre
    return centre + scale * (target - a) / b


def _series_counts(summary_subset: pd.DataFrame, event: str, results: pd.DataFrame | None):
    """(x, k, n) per point of the series, points with no ok member left out, sorted by x."""
    require_columns(summary_subset, ["value"], "crossing")
    if results is None:
        require_columns(summary_subset, [f"p_{event}_successes", f"p_{event}_trials"], "crossing (counts from the view)")
        n = summary_subset[f"p_{event}_trials"].to_numpy(dtype=np.float64)
        k = summary_subset[f"p_{event}_successes"].to_numpy(dtype=np.float64)
        n = np.where(np.isfinite(n), n, 0.0)
        k = np.where(n > 0, np.nan_to_num(k), 0.0)
        x = summary_subset["value"].to_numpy(dtype=np.float64)
    else:
        require_columns(summary_subset, ["scenario"], "crossing (counts from the results)")
        require_columns(results, ["scenario", "status"], "crossing")
        if "kind" in results.columns:
            results = results[results["kind"].astype(str) == "scenario"]
        names = results["scenario"].astype(str).to_numpy()
        counted, indicator = event_outcomes(results, event)
        x, k, n = [], [], []
        for name, value in zip(summary_subset["scenario"].astype(str), summary_subset["value"]):
            members = (names == name) & counted
            x.append(float(value))
            n.append(float(members.sum()))
            k.append(float((indicator & members).sum()))
        x, k, n = (np.asarray(v, dtype=np.float64) for v in (x, k, n))
    keep = (n > 0) & np.isfinite(x)
    order = np.argsort(x[keep], kind="stable")
    return x[keep][order], k[keep][order], n[keep][order]


def _separation_gap(x: np.ndarray, k: np.ndarray, n: np.ndarray) -> tuple[float, float] | None:
    """(last value on one side, first on the other) when the outcomes split cleanly along x.

    True when every point below some value has k = 0 and every point from it on k = n, or the
    other way round (x sorted increasing); None otherwise.
    """
    none, every = k == 0, k == n
    for j in range(1, x.size):
        if x[j - 1] == x[j]:
            continue
        if (none[:j].all() and every[j:].all()) or (every[:j].all() and none[j:].all()):
            return float(x[j - 1]), float(x[j])
    return None


def crossing(
    summary_subset: pd.DataFrame,
    event: str = "contact_after_burn_in",
    level: float = CROSSING_LEVEL,
    results: pd.DataFrame | None = None,
    bootstrap: int = 200,
    seed: int = 0,
    confidence: float = 0.95,
) -> dict:
    """Where P(event) crosses ``level`` along ``value`` for one series (one group, medium, law).

    A logistic curve P = 1/(1 + exp(-(a + b z))), z = (x - mean)/sd the standardized ``value``,
    is fitted to the individual realizations by maximum likelihood (equivalently to the binomial
    counts per point); the crossing is x at P = ``level``. The interval is the bootstrap
    percentile interval: each replicate resamples the realizations of every point with
    replacement (for a yes/no outcome that is a Binomial(n_i, k_i/n_i) count) and refits.

    Parameters
    ----------
    summary_subset : rows of the scenario view for one series: ``value`` (the swept key's unit,
        e.g. rev/min or m), and ``p_<event>_successes`` and ``p_<event>_trials`` when ``results``
        is None, or ``scenario`` when it is given.
    event : a key of ``EVENTS``.
    level : probability level in (0, 1).
    results : per-realization results; when given the counts come from its members (as
        :func:`~pipeline.analysis.probabilities.event_outcomes` counts them), otherwise from the
        view's counts (the same numbers).
    bootstrap : number of bootstrap replicates (>= 1).
    seed : seed of the bootstrap's ``numpy.random.Generator``.
    confidence : level of the bootstrap interval and of the Wilson intervals that decide
        'never' and 'always'.

    Returns
    -------
    dict with ``estimate, low, high`` (unit of ``value``), ``status`` and ``note``:

    - ``'ok'``: the fitted crossing and its interval; when the outcomes split cleanly (every
      point below some value has no success, every point above only successes, or the other way
      round) the interval is the gap between the two neighbouring values, where the likelihood
      cannot place the crossing more precisely;
    - ``'never'``: P stays below ``level`` over the range (every Wilson upper bound < level):
      estimate and high NaN, low = the largest value (the crossing lies above the range);
    - ``'always'``: P is above ``level`` everywhere (every Wilson lower bound > level): estimate
      and low NaN, high = the smallest value (the crossing lies below the range);
    - ``'non-monotone'``: the bootstrap interval of the slope b contains 0 (no significant trend);
      estimate and interval reported anyway;
    - ``'outside sweep'`` (:data:`OUTSIDE_SWEEP`): the fitted curve crosses ``level`` outside the
      swept values [min, max] (neither 'never' nor 'always' holds, so the points do not decide it):
      an extrapolation, not an estimate; estimate, low and high NaN, the note says where;
    - ``'insufficient'``: fewer than two distinct values with ok members; all NaN.

    and ``note``: '' or why a number is missing. For 'ok' and 'non-monotone' a bootstrap bound
    that is not finite or lies beyond the sweep widened by :data:`BOUND_SPANS` times its span on
    each side (degenerate refits) is NaN, the interval unbounded on that side, and the note says so.
    """
    if event not in EVENTS:
        raise KeyError(f"unknown event {event!r}; known: {sorted(EVENTS)}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level}")
    if bootstrap < 1:
        raise ValueError(f"bootstrap must be at least 1, got {bootstrap}")
    x, k, n = _series_counts(summary_subset, event, results)
    nan = math.nan
    if np.unique(x).size < 2:
        return {"estimate": nan, "low": nan, "high": nan, "status": "insufficient", "note": ""}
    bounds = np.array([wilson_interval(int(ki), int(ni), confidence) for ki, ni in zip(k, n)])
    if np.all(bounds[:, 1] < level):
        return {"estimate": nan, "low": float(x.max()), "high": nan, "status": "never", "note": ""}
    if np.all(bounds[:, 0] > level):
        return {"estimate": nan, "low": nan, "high": float(x.min()), "status": "always", "note": ""}
    centre, scale = float(x.mean()), float(x.std())
    z = (x - centre) / scale
    a, b = fit_logistic(z, k, n)
    estimate = _level_crossing(a, b, level, centre, scale)
    gap = _separation_gap(x, k, n)
    if gap is not None:
        # no point has both outcomes: the likelihood only says the crossing lies in the gap
        # (the MLE slope is infinite and every bootstrap replicate reproduces the data)
        return {"estimate": float(min(max(estimate, gap[0]), gap[1])), "low": gap[0], "high": gap[1],
                "status": "ok", "note": ""}
    x_min, x_max = float(x.min()), float(x.max())
    if not x_min <= estimate <= x_max:  # also a NaN or infinite estimate
        return {"estimate": nan, "low": nan, "high": nan, "status": OUTSIDE_SWEEP,
                "note": _outside_note(estimate, x_min, x_max, level)}
    rng = np.random.default_rng(seed)
    boot_x = np.empty(bootstrap)
    boot_b = np.empty(bootstrap)
    p_hat = k / n
    for i in range(bootstrap):
        k_star = rng.binomial(n.astype(np.int64), p_hat).astype(np.float64)
        a_star, b_star = fit_logistic(z, k_star, n)
        boot_b[i] = b_star
        boot_x[i] = _level_crossing(a_star, b_star, level, centre, scale)
    alpha = 1.0 - confidence
    notes = []
    failed = np.isnan(boot_x)  # a refit that gave no number: left out, and said
    if failed.any():
        notes.append(f"{int(failed.sum())} of {bootstrap} bootstrap refits gave no crossing and were left out")
    # an infinite replicate (slope 0) stands at a huge finite value so that the percentiles
    # interpolate; a bound that lands out there is caught just below
    finite_max = np.finfo(np.float64).max / 4
    kept = np.clip(np.nan_to_num(boot_x[~failed], posinf=finite_max, neginf=-finite_max), -finite_max, finite_max)
    low, high = (np.quantile(kept, [alpha / 2.0, 1.0 - alpha / 2.0]) if kept.size else (nan, nan))
    b_low, b_high = np.quantile(boot_b[~failed] if kept.size else boot_b, [alpha / 2.0, 1.0 - alpha / 2.0])
    status = "non-monotone" if b_low <= 0.0 <= b_high else "ok"
    span = x_max - x_min
    reach = (x_min - BOUND_SPANS * span, x_max + BOUND_SPANS * span)
    absurd = [(side, value) for side, value in (("low", low), ("high", high))
              if not (math.isfinite(value) and reach[0] <= value <= reach[1])]
    if absurd:
        shown = ", ".join(f"{side} {value:.3g}" if math.isfinite(value) and abs(value) < finite_max
                          else f"{side} {'infinite' if kept.size else 'undefined'}" for side, value in absurd)
        notes.append(f"bootstrap bound(s) {shown} lie beyond the sweep [{x_min:g}, {x_max:g}] widened by "
                     f"{BOUND_SPANS:g} span(s) on each side (degenerate refits): reported as NaN, the interval is "
                     f"unbounded there")
        low = nan if any(side == "low" for side, _ in absurd) else low
        high = nan if any(side == "high" for side, _ in absurd) else high
    return {"estimate": float(estimate), "low": float(low), "high": float(high), "status": status,
            "note": "; ".join(notes)}


def _outside_note(estimate: float, x_min: float, x_max: float, level: float) -> str:
    """Why an 'outside sweep' crossing has no number."""
    if not math.isfinite(estimate):  # a slope of exactly 0
        return f"the fitted curve is flat and crosses {level:g} nowhere: no crossing within the swept values " \
               f"[{x_min:g}, {x_max:g}]"
    side = "below" if estimate < x_min else "above"
    return (f"the fitted curve crosses {level:g} {side} the sweep (extrapolated to {estimate:.3g}), outside the "
            f"swept values [{x_min:g}, {x_max:g}]: an extrapolation, not an estimate")


def crossings_table(
    view: pd.DataFrame,
    results: pd.DataFrame | None = None,
    roles: Sequence[Role] = CRITICAL_ROLES,
    event: str = "contact_after_burn_in",
    level: float = CROSSING_LEVEL,
    bootstrap: int = 200,
    seed: int = 0,
    confidence: float = 0.95,
) -> pd.DataFrame:
    """:func:`crossing` for every (medium, law) series of the sweeps with one of ``roles``.

    Parameters
    ----------
    view : the scenario view (columns ``role, group, medium, law, parameter, value`` and the
        counts of ``event``).
    results : per-realization results, passed to :func:`crossing` (None: counts from the view).
    roles : the sweep roles to evaluate; a role absent from the view gives no row.
    event, level, bootstrap, seed, confidence : as in :func:`crossing`.

    Returns
    -------
    DataFrame with columns ``role, group, medium, law, parameter, estimate, low, high, status,
    paper_value, note``: one row per series, ``estimate, low, high`` in the unit of ``value``,
    ``status`` and ``note`` as :func:`crossing` gives them (``'outside sweep'``: no number),
    ``paper_value`` the paper's critical value (:data:`pipeline.reference.paper.CRITICAL_VALUES`), NaN
    where it gives none.
    """
    require_columns(view, ["role", "group", "medium", "law", "parameter", "value"], "crossings_table")
    rows = []
    for role in roles:
        series = view[view["role"].astype(str) == str(role)]
        for (medium, law), subset in series.groupby([series["medium"].astype(str), series["law"].astype(str)],
                                                    sort=False):
            result = crossing(subset, event=event, level=level, results=results, bootstrap=bootstrap, seed=seed,
                              confidence=confidence)
            parameters = [p for p in subset["parameter"].astype(str).unique() if p]
            groups = [g for g in subset["group"].astype(str).unique() if g]
            rows.append({"role": str(role), "group": ", ".join(groups), "medium": medium, "law": law,
                         "parameter": ", ".join(parameters), **result,
                         "paper_value": CRITICAL_VALUES.get((Role(role), medium), math.nan)})
    return pd.DataFrame(rows, columns=CROSSINGS_COLUMNS)
