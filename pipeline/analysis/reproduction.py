"""Reproduction of the paper's single-trajectory studies as Monte Carlo studies, and where they agree.

The paper (sections 3-5) draws its conclusions from one trajectory per case. The reproduction study
runs every case as an ensemble of realizations with independent collision sequences; this module
turns the per-realization results into what the paper's statements can be checked against:

- :func:`point_summary`: one row per scenario, event probabilities with Wilson intervals and
  quantiles (with a distribution-free interval for the median) of the displacements and speeds.
- :func:`crossing`, :func:`crossings_table`: where P(event) crosses a level along a swept
  parameter (logistic fit by maximum likelihood, bootstrap interval); the Monte Carlo version of
  the critical rotation speed and length of Figs. 10-11.
- :func:`operating_envelope`: the largest rotation speed at each weight on bit that keeps
  P(event) at or below a target, by the estimate and by either bound of its interval.
- :func:`timestep_audit`: how the reported quantities move when dt is halved (common random
  numbers), and whether they have converged.
- :data:`CLAIMS`, :func:`claims_table`: one definition per quantitative or directional claim of
  the paper and a verdict computed from the numbers (``agrees``, ``disagrees``, ``inconclusive``,
  ``not testable``), never typed by hand.

Everything is a pure function of DataFrames: no file I/O, no plotting. Units are SI as in the
results (m, m/s, rad/s, s, N) except ``value`` of the rotation-speed studies (rev/min) and the
text of ``measured`` (mm, kN, rpm, where that is how the paper states the number). Failed members
(``status != 'ok'``) never enter a statistic; ``n_failed`` counts them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np
import pandas as pd
from scipy import optimize, stats

from .probabilities import EVENTS, event_outcomes, ok_mask, require_columns, wilson_interval

#: The events whose probabilities :func:`point_summary` reports (definitions: ``EVENTS``).
SUMMARY_EVENTS = ("contact_after_burn_in", "contact", "backward_whirl", "backward_whirl_in_contact")

#: Quantities whose q05, q50 (with interval) and q95 :func:`point_summary` reports.
SUMMARY_QUANTITIES = ("x_max", "y_max", "r_max", "v_max")

#: The columns of the scenario table that :func:`point_summary` carries over (others are kept too).
SCENARIO_COLUMNS = ("scenario", "group", "medium", "law", "parameter", "value", "parameter2", "value2", "dt",
                    "seed_name", "replicates")

#: Verdicts of a claim.
VERDICTS = ("agrees", "disagrees", "inconclusive", "not testable")

#: The paper's critical values (section 4, Figs. 10-11): (group, medium) -> value in the unit of
#: the group's ``value`` (rev/min for 'rpm_sweep', m for 'length_sweep').
PAPER_CRITICAL_VALUES: dict[tuple[str, str], float] = {
    ("rpm_sweep", "air"): 50.5,
    ("rpm_sweep", "mud"): 67.5,
    ("length_sweep", "air"): 22.2,
    ("length_sweep", "mud"): 23.3,
}

#: A single trajectory "contacts" when P(contact after burn-in) > this and "does not" when < this.
CONTACT_LEVEL = 0.5

#: Two medians differ only when their intervals are separated *and* they differ by more than this
#: fraction of the larger one: displacements saturate at the wall clearance, where micrometres of
#: Hertz penetration would otherwise decide a comparison.
MEDIAN_RESOLUTION = 0.01

#: The paper's backward whirl speed, rad/s (negative: backward, MODEL.md section 1), and the
#: relative tolerance of the claim.
PAPER_BACKWARD_WHIRL_SPEED = -13.0
BACKWARD_WHIRL_TOLERANCE = 0.10

#: The paper's bound on the lateral speed in mud, m/s (section 3.1.2).
PAPER_MUD_SPEED_BOUND = 0.2

#: Ridge weight on the standardized logistic coefficients: keeps the fit finite on separable data
#: (a step from all-0 to all-1 between two grid points), negligible otherwise.
LOGISTIC_RIDGE = 1e-3

POINT_SUMMARY_STAT_COLUMNS = (
    ["n", "n_failed"]
    + [f"p_{e}{s}" for e in SUMMARY_EVENTS for s in ("", "_low", "_high", "_trials")]
    + [f"{q}_{s}" for q in SUMMARY_QUANTITIES for s in ("q05", "q50", "q50_low", "q50_high", "q95")]
    + ["v_max_max", "mean_whirl_speed_q50", "mean_whirl_speed_q50_low", "mean_whirl_speed_q50_high",
       "backward_whirl_speed_q50", "backward_whirl_speed_q50_low", "backward_whirl_speed_q50_high",
       "n_backward_whirl_in_contact"]
)
CROSSINGS_COLUMNS = ["group", "medium", "law", "parameter", "estimate", "low", "high", "status", "paper_value"]
ENVELOPE_COLUMNS = ["weight_on_bit", "rpm_estimate", "rpm_conservative", "rpm_optimistic", "target", "note"]
AUDIT_COLUMNS = ["case", "law", "medium", "dt", "quantity", "value", "change", "converged"]
CLAIMS_COLUMNS = ["claim_id", "section", "statement", "law", "measured", "verdict"]

#: Quantities of the time-step audit: summary column -> kind ('probability' or 'median').
AUDIT_QUANTITIES = {
    "p_contact_after_burn_in": "probability",
    "p_contact": "probability",
    "p_backward_whirl": "probability",
    "p_backward_whirl_in_contact": "probability",
    "r_max_q50": "median",
    "v_max_q50": "median",
    "mean_whirl_speed_q50": "median",
}

EVENT_LABELS = {
    "contact_after_burn_in": "P(contact after burn-in)",
    "contact": "P(contact)",
    "backward_whirl": "P(backward whirl)",
    "backward_whirl_in_contact": "P(backward whirl in contact)",
}


# --------------------------------------------------------------------------------------------
# Point summary
# --------------------------------------------------------------------------------------------

def median_interval(values: np.ndarray, confidence: float = 0.95) -> tuple[float, float, float]:
    """Median and its distribution-free (order-statistic) confidence interval.

    The interval is ``[X_(l), X_(n-l+1)]`` (1-based order statistics) with ``l`` the largest
    index whose coverage ``1 - 2 F(l - 1)``, F the Binomial(n, 1/2) CDF, is at least
    ``confidence``; for n too small to reach it (n < 6 at 95 %) it is the sample range.

    Parameters
    ----------
    values : finite sample, any unit.
    confidence : two-sided level in (0, 1).

    Returns
    -------
    (median, low, high) in the unit of ``values``; all NaN for an empty sample.
    """
    x = np.sort(np.asarray(values, dtype=np.float64))
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        return (math.nan, math.nan, math.nan)
    alpha = 1.0 - confidence
    l = int(stats.binom.ppf(alpha / 2.0, n, 0.5))  # smallest l with F(l) >= alpha/2, so F(l-1) < alpha/2
    l = min(max(l, 1), (n + 1) // 2)
    return (float(np.median(x)), float(x[l - 1]), float(x[n - l]))


def _scenario_statistics(group: pd.DataFrame, confidence: float) -> dict:
    ok = ok_mask(group) if len(group) else np.zeros(0, dtype=bool)
    members = group[ok]
    n = int(len(members))
    row: dict = {"n": n, "n_failed": int((~ok).sum())}
    for event in SUMMARY_EVENTS:
        counted, happened = event_outcomes(group, event) if len(group) else (ok, ok)
        trials, k = int(counted.sum()), int(happened.sum())
        low, high = wilson_interval(k, trials, confidence)
        row[f"p_{event}"] = k / trials if trials else math.nan
        row[f"p_{event}_low"] = low
        row[f"p_{event}_high"] = high
        row[f"p_{event}_trials"] = trials
    for quantity in SUMMARY_QUANTITIES:
        values = members[quantity].to_numpy(dtype=np.float64) if n else np.empty(0)
        values = values[np.isfinite(values)]
        median, low, high = median_interval(values, confidence)
        q05, q95 = (np.quantile(values, [0.05, 0.95]) if values.size else (math.nan, math.nan))
        row.update({f"{quantity}_q05": float(q05), f"{quantity}_q50": median, f"{quantity}_q50_low": low,
                    f"{quantity}_q50_high": high, f"{quantity}_q95": float(q95)})
    speeds = members["v_max"].to_numpy(dtype=np.float64) if n else np.empty(0)
    speeds = speeds[np.isfinite(speeds)]
    row["v_max_max"] = float(speeds.max()) if speeds.size else math.nan
    whirl = members["mean_whirl_speed"].to_numpy(dtype=np.float64) if n else np.empty(0)
    row["mean_whirl_speed_q50"], row["mean_whirl_speed_q50_low"], row["mean_whirl_speed_q50_high"] = \
        median_interval(whirl, confidence)
    if n:
        backward = EVENTS["backward_whirl_in_contact"](members).to_numpy()
        backward_speeds = members.loc[backward, "mean_whirl_speed"].to_numpy(dtype=np.float64)
    else:
        backward_speeds = np.empty(0)
    row["backward_whirl_speed_q50"], row["backward_whirl_speed_q50_low"], row["backward_whirl_speed_q50_high"] = \
        median_interval(backward_speeds, confidence)
    row["n_backward_whirl_in_contact"] = int(np.isfinite(backward_speeds).sum())
    return row


def point_summary(results: pd.DataFrame, scenarios: pd.DataFrame, confidence: float = 0.95) -> pd.DataFrame:
    """One row per scenario: event probabilities with Wilson intervals and quantiles.

    Parameters
    ----------
    results : per-realization results (one row per member) with columns ``scenario, status,
        contacted, contacted_after_burn_in, backward_whirl, x_max, y_max, r_max`` (m), ``v_max``
        (m/s), ``mean_whirl_speed`` (rad/s); when a ``kind`` column is present only rows with
        ``kind == 'scenario'`` are used. Only ``status == 'ok'`` members enter a quantile; the
        probabilities count members as :func:`~pipeline.analysis.probabilities.event_outcomes`
        says (penetration failures are contacts).
    scenarios : one row per scenario, at least ``scenario``; every column is carried over
        (``group, medium, law, parameter, value, parameter2, value2, dt, seed_name, replicates``).
    confidence : level of every interval.

    Returns
    -------
    DataFrame in the order of ``scenarios``: its columns, then

    - ``n`` (ok members), ``n_failed`` (members with another status);
    - for each event ``e`` of :data:`SUMMARY_EVENTS` (``contact_after_burn_in, contact,
      backward_whirl, backward_whirl_in_contact``, definitions in ``EVENTS``): ``p_e`` (successes
      / trials, NaN when there are none), ``p_e_low``, ``p_e_high`` (Wilson), ``p_e_trials``;
    - for ``q`` in ``x_max, y_max, r_max`` (m) and ``v_max`` (m/s): ``q_q05, q_q50, q_q50_low,
      q_q50_high, q_q95`` (the ``_low/_high`` pair: distribution-free interval of the median,
      :func:`median_interval`);
    - ``v_max_max`` (m/s), ``mean_whirl_speed_q50`` with ``_low/_high`` (rad/s);
    - ``backward_whirl_speed_q50`` with ``_low/_high`` (rad/s): median ``mean_whirl_speed`` of the
      members with ``backward_whirl`` and ``contacted_after_burn_in`` (negative; NaN if none), and
      ``n_backward_whirl_in_contact``, how many members it rests on.

    NaN values of ok members are left out of the quantiles. A scenario without results has n = 0
    and NaN statistics.
    """
    require_columns(scenarios, ["scenario"], "point_summary (scenario table)")
    require_columns(results, ["scenario", "status", "contacted", "contacted_after_burn_in", "backward_whirl",
                              *SUMMARY_QUANTITIES, "mean_whirl_speed"], "point_summary")
    if "kind" in results.columns:
        results = results[results["kind"].astype(str) == "scenario"]
    names = results["scenario"].astype(str)
    by_name = {name: group for name, group in results.groupby(names, sort=False, observed=True)}
    rows = []
    for name in scenarios["scenario"].astype(str):
        rows.append(_scenario_statistics(by_name.get(name, results.iloc[0:0]), confidence))
    stats_frame = pd.DataFrame(rows, columns=POINT_SUMMARY_STAT_COLUMNS, index=scenarios.index)
    overlap = [c for c in stats_frame.columns if c in scenarios.columns]
    if overlap:
        raise ValueError(f"the scenario table already has the summary column(s) {overlap}")
    return pd.concat([scenarios, stats_frame], axis=1).reset_index(drop=True)


# --------------------------------------------------------------------------------------------
# Crossing of a probability level along a swept parameter
# --------------------------------------------------------------------------------------------

def _logistic_nll(theta: np.ndarray, z: np.ndarray, k: np.ndarray, n: np.ndarray) -> tuple[float, np.ndarray]:
    a, b = theta
    eta = a + b * z
    # -log L = sum k log(1 + e^-eta) + (n - k) log(1 + e^eta)
    value = float(np.sum(k * np.logaddexp(0.0, -eta) + (n - k) * np.logaddexp(0.0, eta)))
    p = stats.logistic.cdf(eta)  # 1 / (1 + e^-eta), stable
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
        trials = f"p_{event}_trials" if f"p_{event}_trials" in summary_subset else "n"
        require_columns(summary_subset, [f"p_{event}", trials], "crossing (counts from the summary)")
        n = summary_subset[trials].to_numpy(dtype=np.float64)
        p = summary_subset[f"p_{event}"].to_numpy(dtype=np.float64)
        n = np.where(np.isfinite(n), n, 0.0)
        k = np.where(n > 0, np.rint(np.nan_to_num(p) * n), 0.0)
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
    level: float = 0.5,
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
    summary_subset : rows of :func:`point_summary` for one series: ``value`` (the swept key's
        unit, e.g. rev/min or m), and ``n`` and ``p_<event>`` when ``results`` is None, or
        ``scenario`` when it is given.
    event : a key of ``EVENTS``.
    level : probability level in (0, 1).
    results : per-realization results; when given the counts come from its ok members, otherwise
        from the summary as ``round(p_<event> * n)`` successes in ``n`` trials (same likelihood).
    bootstrap : number of bootstrap replicates (>= 1).
    seed : seed of the bootstrap's ``numpy.random.Generator``.
    confidence : level of the bootstrap interval and of the Wilson intervals that decide
        'never' and 'always'.

    Returns
    -------
    dict with ``estimate, low, high`` (unit of ``value``) and ``status``:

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
    - ``'insufficient'``: fewer than two distinct values with ok members; all NaN.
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
        return {"estimate": nan, "low": nan, "high": nan, "status": "insufficient"}
    bounds = np.array([wilson_interval(int(ki), int(ni), confidence) for ki, ni in zip(k, n)])
    if np.all(bounds[:, 1] < level):
        return {"estimate": nan, "low": float(x.max()), "high": nan, "status": "never"}
    if np.all(bounds[:, 0] > level):
        return {"estimate": nan, "low": nan, "high": float(x.min()), "status": "always"}
    centre, scale = float(x.mean()), float(x.std())
    z = (x - centre) / scale
    a, b = fit_logistic(z, k, n)
    estimate = _level_crossing(a, b, level, centre, scale)
    gap = _separation_gap(x, k, n)
    if gap is not None:
        # no point has both outcomes: the likelihood only says the crossing lies in the gap
        # (the MLE slope is infinite and every bootstrap replicate reproduces the data)
        return {"estimate": float(min(max(estimate, gap[0]), gap[1])), "low": gap[0], "high": gap[1],
                "status": "ok"}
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
    finite_max = np.finfo(np.float64).max / 4
    boot_x = np.clip(np.nan_to_num(boot_x, nan=0.0, posinf=finite_max, neginf=-finite_max), -finite_max, finite_max)
    low, high = np.quantile(boot_x, [alpha / 2.0, 1.0 - alpha / 2.0])
    b_low, b_high = np.quantile(boot_b, [alpha / 2.0, 1.0 - alpha / 2.0])
    status = "non-monotone" if b_low <= 0.0 <= b_high else "ok"
    return {"estimate": float(estimate), "low": float(low), "high": float(high), "status": status}


def crossings_table(
    summary: pd.DataFrame,
    results: pd.DataFrame | None = None,
    groups: Sequence[str] = ("rpm_sweep", "length_sweep"),
    event: str = "contact_after_burn_in",
    level: float = 0.5,
    bootstrap: int = 200,
    seed: int = 0,
    confidence: float = 0.95,
) -> pd.DataFrame:
    """:func:`crossing` for every (group, medium, law) series of the sweep groups.

    Parameters
    ----------
    summary : :func:`point_summary` table (columns ``group, medium, law, parameter, value`` and
        the counts of ``event``).
    results : per-realization results, passed to :func:`crossing` (None: counts from the summary).
    groups : the sweep groups to evaluate; a group absent from the summary gives no row.
    event, level, bootstrap, seed, confidence : as in :func:`crossing`.

    Returns
    -------
    DataFrame with columns ``group, medium, law, parameter, estimate, low, high, status,
    paper_value``: one row per series, ``estimate, low, high`` in the unit of ``value``,
    ``paper_value`` the paper's critical value (:data:`PAPER_CRITICAL_VALUES`: rpm_sweep air 50.5
    and mud 67.5 rev/min, length_sweep air 22.2 and mud 23.3 m), NaN where it gives none.
    """
    require_columns(summary, ["group", "medium", "law", "parameter", "value"], "crossings_table")
    rows = []
    for group in groups:
        series = summary[summary["group"].astype(str) == group]
        for (medium, law), subset in series.groupby([series["medium"].astype(str), series["law"].astype(str)],
                                                    sort=False):
            result = crossing(subset, event=event, level=level, results=results, bootstrap=bootstrap, seed=seed,
                              confidence=confidence)
            parameters = [p for p in subset["parameter"].astype(str).unique() if p]
            rows.append({"group": group, "medium": medium, "law": law, "parameter": ", ".join(parameters),
                         **result, "paper_value": PAPER_CRITICAL_VALUES.get((group, medium), math.nan)})
    return pd.DataFrame(rows, columns=CROSSINGS_COLUMNS)


# --------------------------------------------------------------------------------------------
# Operating envelope
# --------------------------------------------------------------------------------------------

def _prefix_limit(rpm: np.ndarray, meets: np.ndarray) -> float:
    """The largest rpm such that it and every lower rpm meet the target (NaN if the lowest fails)."""
    failing = np.flatnonzero(~meets)
    if failing.size == 0:
        return float(rpm[-1])
    if failing[0] == 0:
        return math.nan
    return float(rpm[failing[0] - 1])


def operating_envelope(
    summary_regime: pd.DataFrame,
    target: float = 0.1,
    event: str = "contact_after_burn_in",
) -> pd.DataFrame:
    """Largest rotation speed at each weight on bit that keeps P(event) at or below ``target``.

    For each weight on bit the grid's rotation speeds are taken in increasing order; the limit is
    the largest rpm such that it and every lower rpm on the grid meet the criterion:

    - ``rpm_estimate``: ``p_<event> <= target``;
    - ``rpm_conservative``: the Wilson upper bound ``p_<event>_high <= target``;
    - ``rpm_optimistic``: the Wilson lower bound ``p_<event>_low <= target``.

    A point with no ok member (NaN probability) fails every criterion.

    Parameters
    ----------
    summary_regime : :func:`point_summary` rows of one rpm x weight-on-bit grid (one medium and
        law): ``parameter = 'operation.rpm'`` with ``value`` in rev/min and ``parameter2 =
        'operation.weight_on_bit'`` with ``value2`` in N (or the two axes the other way round).
        When a ``group`` column is present only its 'regime' rows are used.
    target : the largest acceptable probability, in [0, 1].
    event : a key of ``EVENTS`` reported by the summary.

    Returns
    -------
    DataFrame with columns ``weight_on_bit`` (N), ``rpm_estimate, rpm_conservative,
    rpm_optimistic`` (rev/min; NaN where even the lowest rpm fails), ``target`` and ``note`` (why
    a limit is NaN, or that a limit is the grid's highest rpm, so the true one may lie above);
    one row per weight on bit, increasing.

    Raises
    ------
    ValueError : when the axes are not rpm and weight on bit, or an (rpm, weight on bit) point
        appears twice (several media or laws: pass one series at a time).
    """
    if not 0.0 <= target <= 1.0:
        raise ValueError(f"target must lie in [0, 1], got {target}")
    frame = summary_regime
    if "group" in frame.columns:
        frame = frame[frame["group"].astype(str) == "regime"]
    columns = [f"p_{event}", f"p_{event}_low", f"p_{event}_high"]
    require_columns(frame, ["parameter", "value", "parameter2", "value2", *columns], "operating_envelope")
    if frame.empty:
        return pd.DataFrame(columns=ENVELOPE_COLUMNS)
    axes = set(zip(frame["parameter"].astype(str), frame["parameter2"].astype(str)))
    if axes == {("operation.rpm", "operation.weight_on_bit")}:
        rpm, wob = frame["value"], frame["value2"]
    elif axes == {("operation.weight_on_bit", "operation.rpm")}:
        rpm, wob = frame["value2"], frame["value"]
    else:
        raise ValueError("operating_envelope needs the axes operation.rpm x operation.weight_on_bit, "
                         f"got {sorted(axes)}")
    grid = pd.DataFrame({"rpm": rpm.to_numpy(dtype=np.float64), "wob": wob.to_numpy(dtype=np.float64),
                         "p": frame[columns[0]].to_numpy(dtype=np.float64),
                         "low": frame[columns[1]].to_numpy(dtype=np.float64),
                         "high": frame[columns[2]].to_numpy(dtype=np.float64)})
    if grid.duplicated(["rpm", "wob"]).any():
        raise ValueError("operating_envelope got an (rpm, weight on bit) point twice: "
                         "pass one medium and law at a time")
    label = EVENT_LABELS.get(event, f"P({event})")
    rows = []
    for wob_value, points in grid.sort_values(["wob", "rpm"]).groupby("wob", sort=True):
        speeds = points["rpm"].to_numpy()
        limits = {}
        notes = []
        for name, column, what in (("estimate", "p", label), ("conservative", "high", "the upper bound of " + label),
                                   ("optimistic", "low", "the lower bound of " + label)):
            values = points[column].to_numpy()
            limit = _prefix_limit(speeds, values <= target)
            limits[name] = limit
            if math.isnan(limit):
                shown = "unknown (no ok member)" if math.isnan(values[0]) else f"{values[0]:.3g} > {target:g}"
                notes.append(f"{name}: even the lowest rpm ({speeds[0]:g}) fails, {what} is {shown}")
            elif limit == speeds[-1]:
                notes.append(f"{name}: every rpm on the grid meets the target (limit >= {speeds[-1]:g})")
        rows.append({"weight_on_bit": float(wob_value), "rpm_estimate": limits["estimate"],
                     "rpm_conservative": limits["conservative"], "rpm_optimistic": limits["optimistic"],
                     "target": float(target), "note": "; ".join(notes)})
    return pd.DataFrame(rows, columns=ENVELOPE_COLUMNS)


# --------------------------------------------------------------------------------------------
# Time-step audit
# --------------------------------------------------------------------------------------------

def timestep_audit(summary: pd.DataFrame, results: pd.DataFrame | None = None,
                   confidence: float = 0.95) -> pd.DataFrame:
    """How the reported quantities change with the time step (group 'audit').

    Scenarios sharing a ``seed_name`` use the same collision sequences (common random numbers),
    so the difference between time steps is the discretization's, not sampling noise.

    Parameters
    ----------
    summary : :func:`point_summary` table (its 'audit' rows are used), or, when ``results`` is
        given, the scenario table alone (``scenario, group, law, medium, dt, seed_name``).
    results : per-realization results; used only when ``summary`` lacks the statistics, which
        are then computed for the audit rows by :func:`point_summary`.
    confidence : level of the Wilson intervals computed from ``results``.

    Returns
    -------
    Long DataFrame with columns ``case`` (the seed_name), ``law, medium, dt`` (s, descending
    within a case), ``quantity`` (a summary column: ``p_contact_after_burn_in, p_contact,
    p_backward_whirl, p_backward_whirl_in_contact, r_max_q50`` (m), ``v_max_q50`` (m/s),
    ``mean_whirl_speed_q50`` (rad/s)), ``value``, ``change`` (value minus the value at the finest
    dt of the case) and ``converged``: for a probability ``|change| <= max(0.02, half-width of its
    Wilson interval at this dt)``, for a median ``|change| <= 1 %`` of the finest value (exactly 0
    when that is 0); False when a value is NaN. The finest dt is converged by definition unless NaN.
    """
    statistics = [*AUDIT_QUANTITIES, *(f"{q}_{b}" for q, k in AUDIT_QUANTITIES.items() if k == "probability"
                                       for b in ("low", "high"))]
    if results is not None and not set(statistics) <= set(summary.columns):
        require_columns(summary, ["group"], "timestep_audit")
        audit_rows = summary[summary["group"].astype(str) == "audit"]
        scenario_columns = [c for c in audit_rows.columns if c not in POINT_SUMMARY_STAT_COLUMNS]
        summary = point_summary(results, audit_rows[scenario_columns], confidence=confidence)
    require_columns(summary, ["group", "law", "medium", "dt", "seed_name", *AUDIT_QUANTITIES], "timestep_audit")
    audit = summary[summary["group"].astype(str) == "audit"]
    rows = []
    keys = [audit["seed_name"].astype(str), audit["law"].astype(str), audit["medium"].astype(str)]
    for (case, law, medium), rows_case in audit.groupby(keys, sort=False):
        rows_case = rows_case.sort_values("dt", ascending=False, kind="stable")
        finest = rows_case.iloc[-1]
        for _, row in rows_case.iterrows():
            for quantity, kind in AUDIT_QUANTITIES.items():
                value = float(row[quantity])
                reference = float(finest[quantity])
                change = value - reference
                if not (math.isfinite(value) and math.isfinite(reference)):
                    converged = False
                elif kind == "probability":
                    half_width = (float(row[f"{quantity}_high"]) - float(row[f"{quantity}_low"])) / 2.0
                    converged = abs(change) <= max(0.02, half_width if math.isfinite(half_width) else 0.0) + 1e-12
                else:
                    tolerance = 0.01 * abs(reference) * (1 + 1e-12)
                    converged = (change == 0.0) if reference == 0.0 else abs(change) <= tolerance
                rows.append({"case": case, "law": law, "medium": medium, "dt": float(row["dt"]), "quantity": quantity,
                             "value": value, "change": change, "converged": bool(converged)})
    return pd.DataFrame(rows, columns=AUDIT_COLUMNS)


# --------------------------------------------------------------------------------------------
# Claims
# --------------------------------------------------------------------------------------------

Crossings = Mapping[tuple[str, str, str], Mapping] | pd.DataFrame
Evaluator = Callable[[pd.DataFrame, Crossings, str], tuple[str, str]]


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and how to check it.

    Attributes
    ----------
    claim_id : short identifier.
    section : where the paper makes it (section, figure).
    statement : the paper's words (quote or close paraphrase).
    evaluate : function of (summary, crossings, law) returning (measured, verdict): ``summary``
        the :func:`point_summary` table, ``crossings`` a dict (group, medium, law) -> crossing
        dict or the :func:`crossings_table` frame, ``law`` the restoring law to read.
    """

    claim_id: str
    section: str
    statement: str
    evaluate: Evaluator


def combine_verdicts(verdicts: Iterable[str]) -> str:
    """One verdict for a claim made of several parts.

    'disagrees' if any part disagrees; 'agrees' if every part agrees; 'not testable' if no part
    could be tested; 'inconclusive' otherwise (a part inconclusive or not testable).
    """
    verdicts = list(verdicts)
    if not verdicts or all(v == "not testable" for v in verdicts):
        return "not testable"
    if "disagrees" in verdicts:
        return "disagrees"
    if all(v == "agrees" for v in verdicts):
        return "agrees"
    return "inconclusive"


def compare_intervals(a: tuple[float, float, float], b: tuple[float, float, float], resolution: float = 0.0) -> str:
    """Verdict of the claim "A is larger than B" from (estimate, low, high) triples.

    'agrees' when A's interval lies above B's (and the estimates differ by more than
    ``resolution`` times the larger magnitude), 'disagrees' when it lies below (same proviso),
    'inconclusive' when they overlap, 'not testable' when a number is missing.
    """
    if any(not math.isfinite(v) for v in (*a, *b)):
        return "not testable"
    gap = abs(a[0] - b[0]) > resolution * max(abs(a[0]), abs(b[0]))
    if a[1] > b[2] and gap:
        return "agrees"
    if a[2] < b[1] and gap:
        return "disagrees"
    return "inconclusive"


def _select(summary: pd.DataFrame, law: str, group: str, medium: str | None = None) -> pd.DataFrame:
    if summary is None or not {"group", "law"} <= set(summary.columns):
        return pd.DataFrame()
    rows = summary[(summary["group"].astype(str) == group) & (summary["law"].astype(str) == law)]
    if medium is not None:
        rows = rows[rows["medium"].astype(str) == medium]
    rows = rows[np.isfinite(rows["value"].to_numpy(dtype=np.float64))]
    return rows.sort_values("value", kind="stable")


def _at(rows: pd.DataFrame, value: float) -> pd.Series | None:
    if rows.empty:
        return None
    match = rows[np.isclose(rows["value"].to_numpy(dtype=np.float64), value, rtol=1e-9, atol=1e-12)]
    if match.empty or not match["n"].iloc[0] > 0:
        return None
    return match.iloc[0]


def _triple(row: pd.Series, column: str) -> tuple[float, float, float]:
    """(estimate, low, high) of a probability ``p_<e>`` or a median ``<q>_q50`` column."""
    def get(name):
        value = row.get(name, math.nan)
        return math.nan if value is None or pd.isna(value) else float(value)
    return get(column), get(f"{column}_low"), get(f"{column}_high")


def _fmt(triple: tuple[float, float, float], scale: float = 1.0, digits: int = 2, unit: str = "") -> str:
    if not math.isfinite(triple[0]):
        return "n/a"
    estimate, low, high = (v * scale for v in triple)
    text = f"{estimate:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"
    return text + (f" {unit}" if unit else "")


#: How the measured text names a value of each group, and the median quantities' display units.
_VALUE_LABELS: dict[str, Callable[[float], str]] = {
    "frequency": lambda v: f"f = {v:g} Hz",
    "stabilizer": lambda v: f"D_s = {v * 1e3:g} mm",
    "rpm": lambda v: f"{v:g} rpm",
    "rpm_sweep": lambda v: f"{v:g} rpm",
    "wob": lambda v: f"WOB = {v / 1e3:g} kN",
    "length": lambda v: f"L = {v:g} m",
    "length_sweep": lambda v: f"L = {v:g} m",
}
_QUANTITY_DISPLAY = {"r_max": ("median r_max", 1e3, 1, "mm"), "v_max": ("median v_max", 1.0, 3, "m/s"),
                     "x_max": ("median x_max", 1e3, 1, "mm"), "y_max": ("median y_max", 1e3, 1, "mm")}
_UNITS = {"rpm_sweep": "rpm", "length_sweep": "m"}


def _label(group: str, value: float) -> str:
    return _VALUE_LABELS.get(group, lambda v: f"{v:g}")(value)


def _measure(row: pd.Series, quantity: str) -> tuple[tuple[float, float, float], str, float]:
    """(triple, formatted text, resolution) of an event probability or a median quantity."""
    if quantity in _QUANTITY_DISPLAY:
        name, scale, digits, unit = _QUANTITY_DISPLAY[quantity]
        triple = _triple(row, f"{quantity}_q50")
        return triple, f"{name} {_fmt(triple, scale, digits, unit)}", MEDIAN_RESOLUTION
    triple = _triple(row, f"p_{quantity}")
    return triple, f"{EVENT_LABELS[quantity]} {_fmt(triple)}", 0.0


def _nothing_happened(a: tuple, b: tuple, quantity: str) -> bool:
    return quantity in EVENT_LABELS and a[0] == 0.0 and b[0] == 0.0


def _pair_text(label_a: str, text_a: str, label_b: str, text_b: str) -> str:
    """'<name> <label_a> <numbers a> vs <label_b> <numbers b>' from two _measure texts."""
    name_a, numbers_a = _split_measure(text_a)
    _, numbers_b = _split_measure(text_b)
    return f"{name_a} {label_a} {numbers_a} vs {label_b} {numbers_b}"


def _split_measure(text: str) -> tuple[str, str]:
    for name in [*EVENT_LABELS.values(), *(d[0] for d in _QUANTITY_DISPLAY.values())]:
        if text.startswith(name + " "):
            return name, text[len(name) + 1:]
    return "", text


def _media_comparison(quantity: str) -> Evaluator:
    def evaluate(summary, crossings, law):
        air, mud = _select(summary, law, "frequency", "air"), _select(summary, law, "frequency", "mud")
        parts, verdicts = [], []
        for value in (air["value"] if not air.empty else []):
            a_row, m_row = _at(air, value), _at(mud, value)
            if a_row is None or m_row is None:
                continue
            a, a_text, resolution = _measure(a_row, quantity)
            m, m_text, _ = _measure(m_row, quantity)
            verdicts.append("not testable" if _nothing_happened(a, m, quantity)
                            else compare_intervals(a, m, resolution))
            parts.append(_pair_text("air", a_text, "mud", m_text) + f" at {_label('frequency', value)}")
        if not parts:
            return "no collision frequency run in both air and mud", "not testable"
        return "; ".join(parts), combine_verdicts(verdicts)
    return evaluate


def _value_comparison(group: str, medium: str, quantity: str, larger: float, smaller: float) -> Evaluator:
    """The quantity at value ``larger`` exceeds that at value ``smaller`` (same group and medium)."""
    def evaluate(summary, crossings, law):
        rows = _select(summary, law, group, medium)
        a_row, b_row = _at(rows, larger), _at(rows, smaller)
        if a_row is None or b_row is None:
            missing = [_label(group, v) for v, r in ((larger, a_row), (smaller, b_row)) if r is None]
            return f"no {medium} run in group '{group}' at {', '.join(missing)}", "not testable"
        a, a_text, resolution = _measure(a_row, quantity)
        b, b_text, _ = _measure(b_row, quantity)
        verdict = "not testable" if _nothing_happened(a, b, quantity) else compare_intervals(a, b, resolution)
        text = _pair_text(_label(group, larger), a_text, _label(group, smaller), b_text) + f" ({medium})"
        return text, verdict
    return evaluate


def _level_verdict(triple: tuple[float, float, float], above: bool, level: float = CONTACT_LEVEL) -> str:
    """Does the probability lie above (``above``) or below ``level``, by its interval?"""
    estimate, low, high = triple
    if not all(math.isfinite(v) for v in triple):
        return "not testable"
    if (low > level) if above else (high < level):
        return "agrees"
    if (high < level) if above else (low > level):
        return "disagrees"
    return "inconclusive"


def _contact_pattern(group: str, contact: Sequence[float], no_contact: Sequence[float],
                     medium: str = "air") -> Evaluator:
    """P(contact after burn-in) > 0.5 at the ``contact`` values and < 0.5 at the others."""
    def evaluate(summary, crossings, law):
        rows = _select(summary, law, group, medium)
        parts, verdicts = [], []
        for value, expect_contact in [*((v, True) for v in contact), *((v, False) for v in no_contact)]:
            row = _at(rows, value)
            if row is None:
                parts.append(f"{_label(group, value)}: not run")
                verdicts.append("not testable")
                continue
            triple = _triple(row, "p_contact_after_burn_in")
            verdicts.append(_level_verdict(triple, above=expect_contact))
            parts.append(f"{_label(group, value)}: {_fmt(triple)}")
        expected = "; ".join(f"{'contact' if c else 'none'} at {', '.join(_label(group, v) for v in values)}"
                             for c, values in ((True, contact), (False, no_contact)) if values)
        text = f"P(contact after burn-in) ({medium}; paper: {expected}; read as > / < {CONTACT_LEVEL:g}): " + \
            "; ".join(parts)
        return text, combine_verdicts(verdicts)
    return evaluate


def _trend(group: str, increasing: bool, quantity: str = "r_max", medium: str = "air") -> Evaluator:
    """The median quantity rises (``increasing``) or falls with ``value`` across the group.

    Agrees when the medians at the smallest and largest value differ in the claimed direction
    (intervals separated, :func:`compare_intervals`) and no pair of neighbouring values differs
    significantly the other way; disagrees when the ends differ the other way or a neighbouring
    pair does; inconclusive otherwise.
    """
    def evaluate(summary, crossings, law):
        rows = _select(summary, law, group, medium)
        rows = rows[rows["n"] > 0] if not rows.empty else rows
        if len(rows) < 2:
            return f"fewer than two {medium} runs in group '{group}'", "not testable"
        triples = [_triple(r, f"{quantity}_q50") for _, r in rows.iterrows()]
        values = rows["value"].to_numpy(dtype=np.float64)
        oriented = (lambda hi, lo: compare_intervals(hi, lo, MEDIAN_RESOLUTION)) if increasing else \
            (lambda hi, lo: compare_intervals(lo, hi, MEDIAN_RESOLUTION))
        ends = oriented(triples[-1], triples[0])
        reversals = [oriented(triples[i + 1], triples[i]) == "disagrees" for i in range(len(triples) - 1)]
        if ends == "disagrees" or any(reversals):
            verdict = "disagrees"
        else:
            verdict = ends
        name, scale, digits, unit = _QUANTITY_DISPLAY[quantity]
        parts = [f"{_label(group, v)}: {_fmt(t, scale, digits, unit)}" for v, t in zip(values, triples)]
        return f"{name} ({medium}) " + "; ".join(parts), verdict
    return evaluate


def _crossing_map(crossings: Crossings | None) -> dict[tuple[str, str, str], dict]:
    if crossings is None:
        return {}
    if isinstance(crossings, pd.DataFrame):
        return {(str(r["group"]), str(r["medium"]), str(r["law"])): r.to_dict() for _, r in crossings.iterrows()}
    return {tuple(str(k) for k in key): dict(value) for key, value in crossings.items()}


def _crossing_text(c: Mapping, group: str, medium: str) -> str:
    unit = _UNITS.get(group, "")
    status = c.get("status")
    if status == "never":
        return f"{medium}: P(contact after burn-in) < {CONTACT_LEVEL:g} over the whole sweep (crossing above " \
               f"{c['low']:g} {unit})"
    if status == "always":
        return f"{medium}: P(contact after burn-in) > {CONTACT_LEVEL:g} over the whole sweep (crossing below " \
               f"{c['high']:g} {unit})"
    if status == "insufficient":
        return f"{medium}: fewer than two points with members"
    extra = ", slope not significant" if status == "non-monotone" else ""
    return f"{medium}: P(contact after burn-in) = {CONTACT_LEVEL:g} at {c['estimate']:.1f} [{c['low']:.1f}, " \
           f"{c['high']:.1f}] {unit}{extra}"


def _crossing_interval(c: Mapping) -> tuple[float, float, float] | None:
    status = c.get("status")
    if status in ("ok", "non-monotone"):
        return float(c["estimate"]), float(c["low"]), float(c["high"])
    if status == "never":
        return math.inf, float(c["low"]), math.inf
    if status == "always":
        return -math.inf, -math.inf, float(c["high"])
    return None


def _critical_value(group: str, medium: str) -> Evaluator:
    """The paper's critical value lies within the crossing's interval."""
    paper = PAPER_CRITICAL_VALUES[(group, medium)]
    unit = _UNITS[group]

    def evaluate(summary, crossings, law):
        c = _crossing_map(crossings).get((group, medium, law))
        if c is None:
            return f"no {medium} crossing for group '{group}'", "not testable"
        text = _crossing_text(c, group, medium) + f" vs paper {paper:g} {unit}"
        status = c.get("status")
        if status == "insufficient":
            return text, "not testable"
        if status == "never":  # the crossing lies above the sweep
            return text, "inconclusive" if paper > c["low"] else "disagrees"
        if status == "always":  # below the sweep
            return text, "inconclusive" if paper < c["high"] else "disagrees"
        if not (math.isfinite(c["low"]) and math.isfinite(c["high"])):
            return text, "not testable"
        inside = c["low"] <= paper <= c["high"]
        if status == "non-monotone":
            return text, "inconclusive"
        return text, "agrees" if inside else "disagrees"
    return evaluate


def _crossing_order(group: str) -> Evaluator:
    """The mud crossing lies above the air crossing (intervals decide)."""
    def evaluate(summary, crossings, law):
        table = _crossing_map(crossings)
        air, mud = table.get((group, "air", law)), table.get((group, "mud", law))
        if air is None or mud is None:
            return f"crossings of group '{group}' missing for {'air' if air is None else 'mud'}", "not testable"
        text = _crossing_text(air, group, "air") + "; " + _crossing_text(mud, group, "mud")
        a, m = _crossing_interval(air), _crossing_interval(mud)
        if a is None or m is None:
            return text, "not testable"
        if "non-monotone" in (air.get("status"), mud.get("status")):
            return text, "inconclusive"
        if air.get("status") == mud.get("status") and air.get("status") in ("never", "always"):
            return text, "inconclusive"
        if m[1] > a[2]:
            return text, "agrees"
        if m[2] < a[1]:
            return text, "disagrees"
        return text, "inconclusive"
    return evaluate


def _backward_whirl_speed(summary, crossings, law):
    """Median backward whirl speed in contact within 10 % of -13 rad/s, every air frequency."""
    rows = _select(summary, law, "frequency", "air")
    if rows.empty:
        return "no air run in group 'frequency'", "not testable"
    lo = PAPER_BACKWARD_WHIRL_SPEED * (1 + BACKWARD_WHIRL_TOLERANCE)  # -14.3
    hi = PAPER_BACKWARD_WHIRL_SPEED * (1 - BACKWARD_WHIRL_TOLERANCE)  # -11.7
    parts, verdicts = [], []
    for _, row in rows.iterrows():
        triple = _triple(row, "backward_whirl_speed_q50")
        if not math.isfinite(triple[0]):
            parts.append(f"{_label('frequency', row['value'])}: no member whirls backward in contact")
            verdicts.append("not testable")
            continue
        estimate, low, high = triple
        if not (math.isfinite(low) and math.isfinite(high)):
            low = high = estimate
        if lo <= low and high <= hi:
            verdicts.append("agrees")
        elif high < lo or low > hi:
            verdicts.append("disagrees")
        else:
            verdicts.append("inconclusive")
        parts.append(f"{_fmt(triple, unit='rad/s')} at {_label('frequency', row['value'])}")
    text = f"median backward whirl speed in contact (air, paper {PAPER_BACKWARD_WHIRL_SPEED:g} rad/s +- " \
           f"{BACKWARD_WHIRL_TOLERANCE:.0%}): " + "; ".join(parts)
    return text, combine_verdicts(verdicts)


def _mud_level(event: str, above: bool, what: str) -> Evaluator:
    """In mud, P(event) lies below (or above) 0.5 at every collision frequency."""
    def evaluate(summary, crossings, law):
        rows = _select(summary, law, "frequency", "mud")
        rows = rows[rows["n"] > 0] if not rows.empty else rows
        if rows.empty:
            return "no mud run in group 'frequency'", "not testable"
        parts, verdicts = [], []
        for _, row in rows.iterrows():
            triple = _triple(row, f"p_{event}")
            verdicts.append(_level_verdict(triple, above=above))
            part = f"{_fmt(triple)} at {_label('frequency', row['value'])}"
            if event == "contact_after_burn_in":
                part += f" (over the whole run {_fmt(_triple(row, 'p_contact'))})"
            parts.append(part)
        return f"{EVENT_LABELS[event]} in mud ({what}): " + "; ".join(parts), combine_verdicts(verdicts)
    return evaluate


def _mud_speed(summary, crossings, law):
    """v_max in mud: agrees when its q95 < 0.2 m/s, disagrees when its median > 0.2 m/s."""
    rows = _select(summary, law, "frequency", "mud")
    rows = rows[rows["n"] > 0] if not rows.empty else rows
    if rows.empty:
        return "no mud run in group 'frequency'", "not testable"
    bound = PAPER_MUD_SPEED_BOUND
    parts, verdicts = [], []
    for _, row in rows.iterrows():
        q50, q95, top = (float(row[c]) for c in ("v_max_q50", "v_max_q95", "v_max_max"))
        if not math.isfinite(q95):
            verdicts.append("not testable")
        elif q95 < bound:
            verdicts.append("agrees")
        elif q50 > bound:
            verdicts.append("disagrees")
        else:
            verdicts.append("inconclusive")
        parts.append(f"q95 {q95:.3f} m/s (median {q50:.3f}, max {top:.3f}) at {_label('frequency', row['value'])}")
    return f"v_max in mud vs paper {bound:g} m/s: " + "; ".join(parts), combine_verdicts(verdicts)


CLAIMS: list[Claim] = [
    Claim("air_mud_contact", "3.1.2; 5 (1)",
          "\"the collision between drill collar and sidewall will be happened in air drilling\"; \"the collision "
          "between drill collar and sidewall is more likely to occur\" [in air than in mud]",
          _media_comparison("contact_after_burn_in")),
    Claim("air_mud_displacement", "3.1.2; 5 (1), Figs. 4-5",
          "\"lateral displacement and velocity in air drilling are greater than that in mud drilling\" "
          "(displacement, per collision frequency)", _media_comparison("r_max")),
    Claim("air_mud_velocity", "3.1.2, Figs. 4-5",
          "\"The lateral velocity of drill collar in the mud drilling is much smaller than air drilling process\"",
          _media_comparison("v_max")),
    Claim("frequency_displacement_air", "3.1.1, Fig. 4(a); 5 (2)",
          "\"With the increase of collision frequency ... the lateral displacement of drill collar is more severe\" "
          "(air, f = 5 Hz vs 0.2 Hz)", _value_comparison("frequency", "air", "r_max", 5.0, 0.2)),
    Claim("frequency_velocity_air", "3.1.1, Fig. 4(b)-(c)",
          "\"in the case of low frequency collision, the maximum lateral velocity is decreased comparing with "
          "frequent frequency collision\" (air, f = 5 Hz vs 0.2 Hz)",
          _value_comparison("frequency", "air", "v_max", 5.0, 0.2)),
    Claim("frequency_displacement_mud", "3.1.2, Fig. 5(a)",
          "\"the lateral displacement of drill collar is increased with the increase of collision frequency\" "
          "(mud, f = 5 Hz vs 0.2 Hz)", _value_comparison("frequency", "mud", "r_max", 5.0, 0.2)),
    Claim("frequency_velocity_mud", "3.1.2, Fig. 5(b)-(c)",
          "\"the velocities in two directions are both increased with the collision frequency\" (mud, f = 5 Hz vs "
          "0.2 Hz)", _value_comparison("frequency", "mud", "v_max", 5.0, 0.2)),
    Claim("low_frequency_backward_whirl", "3.1.1, Fig. 4(d)",
          "\"the lower collision frequency is more likely to induce the backward whirling of drill collar\" "
          "(air, f = 0.2 Hz vs 5 Hz)",
          _value_comparison("frequency", "air", "backward_whirl_in_contact", 0.2, 5.0)),
    Claim("backward_whirl_speed", "3.1.1, Fig. 4(d); 5 (1)",
          "\"the backward whirling speed is maintained around 13 rad/s, which is three times of the rotation speed "
          "of BHA\" (theta_dot < 0 is backward: -13 rad/s, within 10 %)", _backward_whirl_speed),
    Claim("air_mud_backward_whirl", "3.1.2",
          "\"the backward whirling of drill collar is more likely to occur in air drilling process\"",
          _media_comparison("backward_whirl_in_contact")),
    Claim("mud_forward_whirl", "3.1.2, Fig. 5(d)",
          "\"the average whirling speed is always positive, i.e., the drill collar is always forward whirling\" "
          "[in mud]", _mud_level("backward_whirl", above=False, what=f"paper: forward, read as < {CONTACT_LEVEL:g}")),
    Claim("mud_no_contact", "3.1.2, Fig. 5(a)",
          "\"the maximum lateral displacement is less than the clearance between drill collar and sidewall ... the "
          "contact between drill collar and sidewall is disappeared\" [in mud]",
          _mud_level("contact_after_burn_in", above=False, what=f"paper: no contact, read as < {CONTACT_LEVEL:g}")),
    Claim("mud_speed_bound", "3.1.2, Fig. 5(b)-(c)",
          "\"the lateral velocity is no more than 0.2 m/s\" [in mud]", _mud_speed),
    Claim("stabilizer_contact", "3.2, Fig. 6",
          "306 mm: \"drill collar always contacts the sidewall\"; 307 mm: \"the collision between drill collar and "
          "sidewall is occurred\"; 309 mm: \"the displacements ... are always less than the clearance\"; 310 mm: "
          "trajectory \"mainly concentrated in near the center of borehole\"",
          _contact_pattern("stabilizer", contact=(0.306, 0.307), no_contact=(0.309, 0.310))),
    Claim("stabilizer_trend", "3.2; 5 (3)",
          "\"the larger the diameter of stabilizer, the smaller the lateral vibration of drill collar\"",
          _trend("stabilizer", increasing=False)),
    Claim("rpm_contact", "3.3, Fig. 7",
          "35 r/min: \"the drill collar is not contact with the sidewall\"; 50 r/min: \"the drill collar is always in "
          "contact with sidewall\"", _contact_pattern("rpm", contact=(50.0,), no_contact=(35.0,))),
    Claim("rpm_trend", "3.3; 5 (3)", "\"increasing rotation speed can promote the lateral vibration of drill collar\"",
          _trend("rpm", increasing=True)),
    Claim("wob_contact", "3.4, Fig. 8",
          "10 kN: \"there is no collision between drill collar and sidewall\"; 25 kN: \"the drill collar is always in "
          "contact with sidewall\"", _contact_pattern("wob", contact=(25000.0,), no_contact=(10000.0,))),
    Claim("wob_trend", "3.4; 5 (3)",
          "\"with the rising of WOB, the lateral displacement of drill collar is increased\"",
          _trend("wob", increasing=True)),
    Claim("length_contact", "3.5, Fig. 9",
          "12 and 16.5 m: the trajectory \"is always limited in the red circle\"; 25.5 m: \"drill collar is rotated "
          "and contacted with the sidewall all the time\"",
          _contact_pattern("length", contact=(25.5,), no_contact=(12.0, 16.5))),
    Claim("length_trend", "3.5; 5 (3)",
          "\"the longer the length of drill collar, the greater the lateral displacement\"",
          _trend("length", increasing=True)),
    Claim("rpm_critical_air", "4.1, Fig. 10",
          "\"When the rotation speed is arrived in 50.5 r/min, the maximum lateral displacement in air drilling is "
          "approached to the value of clearance\" (read: P(contact after burn-in) crosses 0.5 at 50.5 rpm)",
          _critical_value("rpm_sweep", "air")),
    Claim("rpm_critical_mud", "4.1, Fig. 10",
          "\"The critical rotation speed between II and III regions is 67.5 r/min\" (compared with the mud crossing)",
          _critical_value("rpm_sweep", "mud")),
    Claim("rpm_mud_above_air", "4.1, Fig. 10",
          "\"the rotation speed of BHA making drill collar contacted with sidewall in mud drilling is larger than air "
          "drilling\"", _crossing_order("rpm_sweep")),
    Claim("length_critical_air", "4.2, Fig. 11",
          "\"When the length of drill collar is arrived in 22.2 m, the maximum lateral displacement is increased to "
          "0.0413 m in air drilling, in this situation, the drill collar is in contact with sidewall\"",
          _critical_value("length_sweep", "air")),
    Claim("length_critical_mud", "4.2, Fig. 11",
          "\"The critical length of drill collar between II and III regions is 23.3 m\" (compared with the mud "
          "crossing)", _critical_value("length_sweep", "mud")),
    Claim("length_mud_above_air", "4.2, Fig. 11",
          "\"the length of drill collar making drill collar arrived in the maximum lateral displacement in air "
          "drilling is shorter than mud drilling\"", _crossing_order("length_sweep")),
]


def claims_table(
    summary: pd.DataFrame,
    crossings: Crossings | None,
    laws: Sequence[str] = ("bending", "paper"),
    claims: Sequence[Claim] | None = None,
) -> pd.DataFrame:
    """Every claim evaluated for every restoring law.

    Parameters
    ----------
    summary : :func:`point_summary` table of the reproduction study.
    crossings : :func:`crossings_table` frame, or a dict (group, medium, law) -> :func:`crossing`
        result; None when no sweep was run (the critical-value claims are then 'not testable').
    laws : restoring laws to evaluate ('bending', 'paper').
    claims : the claims; default :data:`CLAIMS`.

    The critical-value claims read ``crossings`` as crossings of P(contact after burn-in) at
    level 0.5 (the defaults of :func:`crossings_table`).

    Returns
    -------
    DataFrame with columns ``claim_id, section, statement, law, measured, verdict``: one row per
    claim and law, claim-major; ``verdict`` one of :data:`VERDICTS`, computed by the claim.
    """
    claims = CLAIMS if claims is None else claims
    rows = []
    for claim in claims:
        for law in laws:
            measured, verdict = claim.evaluate(summary, crossings, str(law))
            if verdict not in VERDICTS:
                raise ValueError(f"claim {claim.claim_id} returned the verdict {verdict!r}")
            rows.append({"claim_id": claim.claim_id, "section": claim.section, "statement": claim.statement,
                         "law": str(law), "measured": measured, "verdict": verdict})
    return pd.DataFrame(rows, columns=CLAIMS_COLUMNS)
