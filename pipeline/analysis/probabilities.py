"""Ensemble statistics of the scenario runs: event probabilities with Wilson intervals, quantiles
of the continuous quantities, failure counts and the first-contact-time curve.

Every function takes the per-realization results table (one row per member, the columns of
docs/model.md section 7 plus ``kind``, ``scenario``, ``sample_index``, ``replicate``, ``status``) and
returns a new DataFrame. Failed members are never dropped silently: every table carries how
many there were. They enter no quantile; a probability counts them only where their outcome is
known (:func:`event_outcomes`): a member that failed by penetrating the wall is a contact in
every window that holds its failing state, so the contact events count it as a success; every
other failed member is left out of the trials.
"""

from __future__ import annotations

import warnings
from functools import lru_cache
from typing import Callable, Mapping, Sequence

import numpy as np
import pandas as pd
from scipy import stats

from .intervals import check_confidence
from ..reference.vocabulary import EVENTS as EVENT_WORDS
from ..reference.vocabulary import FAILURE_STATUSES as _FAILURES
from ..reference.vocabulary import Status

#: The status of a member whose quantities are valid.
STATUS_OK = Status.OK.value

#: The statuses of failed members, in the order the failure table reports them.
FAILURE_STATUSES = tuple(s.value for s in _FAILURES)

#: The status of a member that failed by going deeper than ``simulation.max_penetration`` into
#: the wall: whatever the integration did next, the collar was in contact there.
STATUS_PENETRATION = Status.PENETRATION.value


def _indicator(columns: tuple[str, ...]) -> Callable[[pd.DataFrame], pd.Series]:
    def event(results: pd.DataFrame) -> pd.Series:
        require_columns(results, list(columns), f"the event on {' and '.join(columns)}")
        happened = pd.Series(True, index=results.index)
        for name in columns:
            happened &= results[name].fillna(False).astype(bool)
        return happened

    event.__doc__ = f"Members with {' and '.join(f'``{c}``' for c in columns)} true."
    return event


#: Event name -> function of the results table returning one bool per member (row), built from
#: the definitions of :data:`pipeline.reference.vocabulary.EVENTS`. ``backward_whirl_in_contact`` is the
#: backward whirl that matters for drilling (on the wall during the analysis window); plain
#: ``backward_whirl`` also counts orbits that wind backwards about the centre off the wall.
EVENTS: dict[str, Callable[[pd.DataFrame], pd.Series]] = {
    name: _indicator(event.columns) for name, event in EVENT_WORDS.items()}

#: The events a penetration failure decides: the kernel folds the failing state (deeper than
#: the wall) into its accumulators, so a member's flag is true exactly when the flag's window
#: holds its failure; such a member counts as a success, one that failed before the window
#: opened is left out (its outcome in the window is unknown).
CONTACT_EVENTS = tuple(name for name, event in EVENT_WORDS.items() if event.decided_by_penetration)


def event_outcomes(results: pd.DataFrame, event: str) -> tuple[np.ndarray, np.ndarray]:
    """Which members a probability of ``event`` counts, and in which it happened.

    Returns
    -------
    counted, happened : bool arrays, one entry per row. ``counted``: ok members, and for the
    :data:`CONTACT_EVENTS` the penetration failures whose flag is true; ``happened`` is true
    only where ``counted`` is.
    """
    if event not in EVENTS:
        raise KeyError(f"unknown event '{event}'; known events: {list(EVENTS)}")
    ok = ok_mask(results)
    indicator = EVENTS[event](results).to_numpy(dtype=bool)
    counted = ok.copy()
    if event in CONTACT_EVENTS:
        counted |= status_is(results["status"], STATUS_PENETRATION) & indicator
    return counted, indicator & counted


#: Continuous quantities summarized by :func:`scenario_quantiles` unless told otherwise.
DEFAULT_QUANTITIES = ("r_max", "v_max", "contact_time_fraction", "mean_whirl_speed", "x_max", "y_max",
                      "peak_contact_force_after_burn_in", "impact_count_after_burn_in")

#: Probabilities of the quantiles reported by :func:`scenario_quantiles` unless told otherwise.
DEFAULT_QUANTILE_PROBABILITIES = (0.05, 0.25, 0.5, 0.75, 0.95)


def require_columns(results: pd.DataFrame, columns: Sequence[str], what: str) -> None:
    """Raise ``KeyError`` naming the missing columns when ``results`` lacks any of ``columns``."""
    missing = [c for c in columns if c not in results.columns]
    if missing:
        raise KeyError(f"{what} needs the result column(s) {missing}; the table has {list(results.columns)}")


def status_is(status: pd.Series, value: str) -> np.ndarray:
    """One bool per member: its status is ``value`` (a str or categorical column; a missing
    status is no status). A categorical compares its codes: no string is made per member (the
    analysis asks this of every table's members)."""
    if isinstance(status.dtype, pd.CategoricalDtype):
        return (status == value).to_numpy(dtype=bool)
    return (status.astype(str) == value).to_numpy()


def ok_mask(results: pd.DataFrame) -> np.ndarray:
    """True for members whose status is ``'ok'`` (works on str and categorical columns)."""
    require_columns(results, ["status"], "ok_mask")
    return status_is(results["status"], STATUS_OK)


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    Parameters
    ----------
    successes : number of members in which the event happened, 0 <= successes <= trials.
    trials : number of (ok) members.
    confidence : two-sided confidence level in (0, 1).

    Returns
    -------
    (low, high) : the interval's bounds, within [0, 1]; ``(nan, nan)`` when ``trials == 0``.
    """
    successes, trials = int(successes), int(trials)
    if trials < 0 or successes < 0 or successes > trials:
        raise ValueError(f"need 0 <= successes <= trials, got successes={successes}, trials={trials}")
    confidence = check_confidence(confidence)
    if trials == 0:
        return (float("nan"), float("nan"))
    return _wilson_bounds(successes, trials, float(confidence))


#: Bound on the distinct (successes, trials, confidence) Wilson intervals kept in memory: the
#: reproduction study's analysis asks for 5,987 intervals of 597 distinct counts, a sequential
#: study for a few thousand, so this is never the limit in practice.
WILSON_CACHE_SIZE = 1 << 16


@lru_cache(maxsize=WILSON_CACHE_SIZE)
def _wilson_bounds(successes: int, trials: int, confidence: float) -> tuple[float, float]:
    """scipy's Wilson interval of valid counts, once per distinct counts (``binomtest`` also
    computes a p-value, by a search over the binomial pmf: 1 ms a call)."""
    ci = stats.binomtest(successes, trials).proportion_ci(confidence_level=confidence, method="wilson")
    return (float(ci.low), float(ci.high))


def scenario_rows(results: pd.DataFrame) -> pd.DataFrame:
    """The rows with ``kind == 'scenario'``."""
    require_columns(results, ["kind", "scenario", "status"], "scenario statistics")
    return results[results["kind"].astype(str) == "scenario"]


def groups_in_order(frame: pd.DataFrame, key: str):
    """(name, sub-frame) pairs in order of first appearance, no empty categorical groups."""
    return frame.groupby(frame[key].astype(str), sort=False, observed=True)


def scenario_probabilities(
    results: pd.DataFrame,
    confidence: float = 0.95,
    target_half_width: float = 0.05,
    events: Mapping[str, Callable[[pd.DataFrame], pd.Series]] | None = None,
) -> pd.DataFrame:
    """Probability of each event in each scenario, over the members whose outcome is known.

    Parameters
    ----------
    results : per-realization results; only rows with ``kind == 'scenario'`` are used.
    confidence : level of the Wilson intervals.
    target_half_width : the half-width the study aims for; ``meets_target`` compares with it.
    events : event name -> bool function of the rows; default :data:`EVENTS`.

    Returns
    -------
    DataFrame with one row per (scenario, event) and columns ``scenario, event, successes,
    trials, estimate, ci_low, ci_high, half_width, meets_target, n_failed, failures_counted``:
    ``trials`` is the number of members counted (:func:`event_outcomes`: the ok members, and for
    the contact events the penetration failures in the window), ``estimate = successes /
    trials`` (NaN when none is counted), ``half_width = (ci_high - ci_low) / 2``, ``n_failed``
    the scenario's failed members and ``failures_counted`` how many of them the row counts (as
    contacts). Events given in ``events`` that are not in :data:`EVENTS` count ok members only.
    """
    events = EVENTS if events is None else events
    rows = []
    for scenario, group in groups_in_order(scenario_rows(results), "scenario"):
        ok = ok_mask(group)
        n_failed = int((~ok).sum())
        for event, indicator in events.items():
            if event in EVENTS and indicator is EVENTS[event]:
                counted, happened = event_outcomes(group, event)
            else:
                counted = ok
                happened = (indicator(group[ok]).reindex(group.index, fill_value=False).to_numpy(dtype=bool)
                            if ok.any() else np.zeros(len(group), dtype=bool))
            trials = int(counted.sum())
            successes = int(happened.sum())
            low, high = wilson_interval(successes, trials, confidence)
            half_width = (high - low) / 2.0
            rows.append({
                "scenario": scenario,
                "event": event,
                "successes": successes,
                "trials": trials,
                "estimate": successes / trials if trials else float("nan"),
                "ci_low": low,
                "ci_high": high,
                "half_width": half_width,
                "meets_target": bool(half_width <= target_half_width),
                "n_failed": n_failed,
                "failures_counted": int((counted & ~ok).sum()),
            })
    columns = ["scenario", "event", "successes", "trials", "estimate", "ci_low", "ci_high", "half_width",
               "meets_target", "n_failed", "failures_counted"]
    return pd.DataFrame(rows, columns=columns)


def quantile_column(probability: float) -> str:
    """Column name of a quantile: 0.05 -> 'q05', 0.5 -> 'q50', 0.975 -> 'q97_5'."""
    percent = probability * 100.0
    if abs(percent - round(percent)) < 1e-9:
        return f"q{int(round(percent)):02d}"
    return "q" + f"{percent:g}".replace(".", "_")


def scenario_quantiles(
    results: pd.DataFrame,
    quantities: Sequence[str] = DEFAULT_QUANTITIES,
    probabilities: Sequence[float] = DEFAULT_QUANTILE_PROBABILITIES,
) -> pd.DataFrame:
    """Mean and quantiles of continuous quantities per scenario, over ok members.

    NaN values of ok members (e.g. ``first_contact_time`` of a member that never touches) are
    left out; ``n`` says how many finite values each row rests on.

    Parameters
    ----------
    results : per-realization results; only rows with ``kind == 'scenario'`` are used.
    quantities : result columns to summarize (SI units as in the results).
    probabilities : quantile probabilities in [0, 1].

    Returns
    -------
    DataFrame with one row per (scenario, quantity) and columns ``scenario, quantity, n, mean``,
    one column per probability (``q05, q25, q50, q75, q95`` by default, see
    :func:`quantile_column`), then ``n_failed``. Rows with ``n == 0`` have NaN statistics.
    """
    require_columns(results, list(quantities), "scenario_quantiles")
    names = [quantile_column(p) for p in probabilities]
    rows = []
    for scenario, group in groups_in_order(scenario_rows(results), "scenario"):
        ok = ok_mask(group)
        for quantity in quantities:
            values = group.loc[ok, quantity].to_numpy(dtype=np.float64)
            values = values[np.isfinite(values)]
            row = {"scenario": scenario, "quantity": quantity, "n": int(values.size)}
            if values.size:
                row["mean"] = float(values.mean())
                row.update(zip(names, (float(q) for q in np.quantile(values, probabilities))))
            else:
                row["mean"] = float("nan")
                row.update({name: float("nan") for name in names})
            row["n_failed"] = int((~ok).sum())
            rows.append(row)
    return pd.DataFrame(rows, columns=["scenario", "quantity", "n", "mean", *names, "n_failed"])


def failure_counts(results: pd.DataFrame) -> pd.DataFrame:
    """How many members of each scenario (and of the sensitivity design) failed, and how.

    Parameters
    ----------
    results : per-realization results, scenario and sensitivity rows (the latter carry
        ``scenario == 'sensitivity'`` and are reported under that name).

    Returns
    -------
    DataFrame with columns ``scenario, n, ok, non_finite, penetration, failed_fraction``:
    ``n`` members, ``failed_fraction = (n - ok) / n``. A status other than the three known ones
    counts in ``n`` and in the failed fraction but in neither failure column.
    """
    require_columns(results, ["scenario", "status"], "failure_counts")
    rows = []
    for scenario, group in groups_in_order(results, "scenario"):
        status = group["status"].astype(str)
        n = int(len(group))
        ok = int((status == STATUS_OK).sum())
        row = {"scenario": scenario, "n": n, "ok": ok}
        row.update({name: int((status == name).sum()) for name in FAILURE_STATUSES})
        row["failed_fraction"] = (n - ok) / n if n else float("nan")
        rows.append(row)
    return pd.DataFrame(rows, columns=["scenario", "n", "ok", *FAILURE_STATUSES, "failed_fraction"])


def first_contact_curve(results: pd.DataFrame, t_end: float, scenario: str, confidence: float = 0.95) -> pd.DataFrame:
    """Probability that a member has touched the wall by time t, with a pointwise interval.

    The Kaplan-Meier estimate (``scipy.stats.ecdf``) of the first-contact time over the ok
    members of ``scenario``: a member with a finite ``first_contact_time <= t_end`` is an
    observed event, every other member (never touched, or touched after ``t_end``) is
    right-censored at ``t_end``. Since every censoring time is ``t_end`` the estimate equals the
    fraction of members that touched by t; the interval is scipy's Greenwood ('linear') interval.
    Where the estimate reaches 1 that interval is undefined: ``ci_high`` is then 1 and ``ci_low``
    holds the last defined lower bound (the CDF cannot decrease).

    When no ok member touches, the curve is 0 at ``t = 0`` and ``t = t_end``; its ``ci_high`` at
    ``t_end`` is the Wilson upper bound of 0 successes in the members' number (the Greenwood
    interval would be the empty interval [0, 0]).

    Parameters
    ----------
    results : per-realization results.
    t_end : end of the simulated interval, s.
    scenario : value of the ``scenario`` column to use.
    confidence : level of the pointwise interval.

    Returns
    -------
    DataFrame with columns ``t, probability, ci_low, ci_high, n_members, n_failed``: one row at
    ``t = 0``, one at each distinct first-contact time, one at ``t = t_end``; the curve is a right-
    continuous step function (``probability`` at t is P(first contact <= t)). ``n_members`` is the
    number of ok members the curve rests on, ``n_failed`` the number left out.
    """
    require_columns(results, ["scenario", "status", "first_contact_time"], "first_contact_curve")
    if not t_end > 0:
        raise ValueError(f"t_end must be positive, got {t_end}")
    group = results[results["scenario"].astype(str) == str(scenario)]
    ok = ok_mask(group)
    n_failed = int((~ok).sum())
    times = group.loc[ok, "first_contact_time"].to_numpy(dtype=np.float64)
    n_members = int(times.size)
    columns = ["t", "probability", "ci_low", "ci_high", "n_members", "n_failed"]
    if n_members == 0:
        nan = float("nan")
        return pd.DataFrame({"t": [0.0, float(t_end)], "probability": [nan, nan], "ci_low": [nan, nan],
                             "ci_high": [nan, nan], "n_members": 0, "n_failed": n_failed}, columns=columns)
    touched = np.isfinite(times) & (times <= t_end)
    if not touched.any():
        _, upper = wilson_interval(0, n_members, confidence)
        return pd.DataFrame({"t": [0.0, float(t_end)], "probability": [0.0, 0.0], "ci_low": [0.0, 0.0],
                             "ci_high": [0.0, upper], "n_members": n_members, "n_failed": n_failed},
                            columns=columns)
    data = stats.CensoredData(uncensored=times[touched], right=np.full(int((~touched).sum()), float(t_end)))
    cdf = stats.ecdf(data).cdf
    grid = np.unique(np.concatenate([[0.0], times[touched], [float(t_end)]]))
    with np.errstate(divide="ignore", invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # "undefined at some observations": handled below
        interval = cdf.confidence_interval(confidence_level=confidence)
        low = interval.low.evaluate(grid)
        high = interval.high.evaluate(grid)
    probability = cdf.evaluate(grid)
    undefined = ~np.isfinite(low) | ~np.isfinite(high)
    high = np.where(undefined, 1.0, high)
    low = pd.Series(np.where(undefined, np.nan, low)).ffill().fillna(0.0).to_numpy()
    return pd.DataFrame({"t": grid, "probability": probability, "ci_low": low, "ci_high": high,
                         "n_members": n_members, "n_failed": n_failed}, columns=columns)
