"""Per-scenario summary of a study's generated scenarios: quantiles with an interval for the
median, and the scenario view that joins them with the study's one probability table.

Contract: :func:`point_summary` takes the per-realization results and the scenario table (one
row per scenario: ``scenario, group, role, medium, law, parameter, value, parameter2, value2,
dt, seed_name, replicates``) and returns one row per scenario with the scenario columns, the
member counts and the quantiles; it computes no probability. The probabilities are those of
:func:`pipeline.analysis.probabilities.scenario_probabilities`, computed once per study;
:func:`scenario_view` lays them beside the quantiles (``p_<event>``, ``p_<event>_low``,
``p_<event>_high``, ``p_<event>_successes``, ``p_<event>_trials``) for the crossings, the
envelope, the audit, the claims and the report, without recomputing them.

Units are those of the results (m, m/s, rad/s) and of the swept key (``value``).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

from ..reference.vocabulary import parameter
from .probabilities import EVENTS, ok_mask, require_columns

#: The events the scenario view carries (definitions: ``pipeline.reference.vocabulary.EVENTS``).
SUMMARY_EVENTS = ("contact_after_burn_in", "contact", "backward_whirl", "backward_whirl_in_contact")

#: Quantities whose q05, q50 (with interval) and q95 :func:`point_summary` reports.
SUMMARY_QUANTITIES = ("x_max", "y_max", "r_max", "v_max")

#: The columns of the scenario table (the analysis' ``scenarios`` table).
SCENARIO_COLUMNS = ("scenario", "group", "role", "medium", "law", "parameter", "value", "parameter2", "value2", "dt",
                    "stepping", "seed_name", "replicates")

POINT_SUMMARY_STAT_COLUMNS = (
    ["n", "n_failed"]
    + [f"{q}_{s}" for q in SUMMARY_QUANTITIES for s in ("q05", "q50", "q50_low", "q50_high", "q95")]
    + ["v_max_max", "mean_whirl_speed_q50", "mean_whirl_speed_q50_low", "mean_whirl_speed_q50_high",
       "backward_whirl_speed_q50", "backward_whirl_speed_q50_low", "backward_whirl_speed_q50_high",
       "n_backward_whirl_in_contact"]
)

#: Columns the scenario view adds per event of :data:`SUMMARY_EVENTS`.
VIEW_SUFFIXES = {"": "estimate", "_low": "ci_low", "_high": "ci_high", "_successes": "successes", "_trials": "trials"}


def median_interval(values: np.ndarray, confidence: float = 0.95) -> tuple[float, float, float]:
    """Median and its distribution-free (order-statistic) confidence interval.

    The interval is scipy's, ``quantile_test(x, q=median, p=0.5).confidence_interval(confidence)``:
    ``[X_(l), X_(n-l+1)]`` (1-based order statistics) with ``l`` the smallest k where
    ``F(k) >= (1 - confidence) / 2``, F the Binomial(n, 1/2) CDF. Where n is too small to reach
    ``confidence`` (n < 6 at 95 %) scipy leaves a bound NaN and the sample's extreme stands there.
    At a level where ``(1 - confidence) / 2`` equals F(l) exactly (only levels 1 - m / 2^(n-1),
    such as 0.375 at n = 4) scipy's upper bound is ``X_(n-l)``, one order statistic lower.

    Parameters
    ----------
    values : finite sample, any unit.
    confidence : two-sided level in (0, 1).

    Returns
    -------
    (median, low, high) in the unit of ``values``; all NaN for an empty sample.
    """
    x = np.sort(np.asarray(values, dtype=np.float64))  # which zero of -0.0, 0.0 np.median gives depends on the order
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (math.nan, math.nan, math.nan)
    median = float(np.median(x))
    interval = stats.quantile_test(x, q=median, p=0.5).confidence_interval(confidence)
    low = float(x[0]) if math.isnan(interval.low) else float(interval.low)
    high = float(x[-1]) if math.isnan(interval.high) else float(interval.high)
    return (median, low, high)


def _scenario_statistics(group: pd.DataFrame, confidence: float) -> dict:
    ok = ok_mask(group) if len(group) else np.zeros(0, dtype=bool)
    members = group[ok]
    n = int(len(members))
    row: dict = {"n": n, "n_failed": int((~ok).sum())}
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
    """One row per scenario: member counts and quantiles of the ok members.

    Parameters
    ----------
    results : per-realization results (one row per member) with columns ``scenario, status,
        backward_whirl, contacted_after_burn_in, x_max, y_max, r_max`` (m), ``v_max`` (m/s),
        ``mean_whirl_speed`` (rad/s); when a ``kind`` column is present only rows with ``kind ==
        'scenario'`` are used. Only ``status == 'ok'`` members enter a quantile.
    scenarios : one row per scenario, at least ``scenario``; every column is carried over.
    confidence : level of the median intervals.

    Returns
    -------
    DataFrame in the order of ``scenarios``: its columns, then

    - ``n`` (ok members), ``n_failed`` (members with another status);
    - for ``q`` in ``x_max, y_max, r_max`` (m) and ``v_max`` (m/s): ``q_q05, q_q50, q_q50_low,
      q_q50_high, q_q95`` (the ``_low/_high`` pair: distribution-free interval of the median,
      :func:`median_interval`);
    - ``v_max_max`` (m/s), ``mean_whirl_speed_q50`` with ``_low/_high`` (rad/s);
    - ``backward_whirl_speed_q50`` with ``_low/_high`` (rad/s): median ``mean_whirl_speed`` of the
      members with ``backward_whirl`` and ``contacted_after_burn_in`` (negative; NaN if none), and
      ``n_backward_whirl_in_contact``, how many members it rests on.

    A scenario without results has n = 0 and NaN statistics.
    """
    require_columns(scenarios, ["scenario"], "point_summary (scenario table)")
    require_columns(results, ["scenario", "status", "contacted_after_burn_in", "backward_whirl",
                              *SUMMARY_QUANTITIES, "mean_whirl_speed"], "point_summary")
    if "kind" in results.columns:
        results = results[results["kind"].astype(str) == "scenario"]
    names = results["scenario"].astype(str)
    by_name = {name: group for name, group in results.groupby(names, sort=False, observed=True)}
    rows = [_scenario_statistics(by_name.get(name, results.iloc[0:0]), confidence)
            for name in scenarios["scenario"].astype(str)]
    stats_frame = pd.DataFrame(rows, columns=POINT_SUMMARY_STAT_COLUMNS, index=scenarios.index)
    overlap = [c for c in stats_frame.columns if c in scenarios.columns]
    if overlap:
        raise ValueError(f"the scenario table already has the summary column(s) {overlap}")
    return pd.concat([scenarios, stats_frame], axis=1).reset_index(drop=True)


def scenario_view(points: pd.DataFrame, probabilities: pd.DataFrame) -> pd.DataFrame:
    """``points`` with the probabilities of :data:`SUMMARY_EVENTS` beside each scenario.

    Parameters
    ----------
    points : :func:`point_summary` table (or any table with a ``scenario`` column).
    probabilities : the study's probability table (``scenario, event, estimate, ci_low,
        ci_high, successes, trials``).

    Returns
    -------
    ``points`` (same rows, same order) plus ``p_<e>, p_<e>_low, p_<e>_high, p_<e>_successes,
    p_<e>_trials`` for each event e; NaN (and 0 trials) for a scenario the table lacks.
    """
    require_columns(points, ["scenario"], "scenario_view")
    require_columns(probabilities, ["scenario", "event", *VIEW_SUFFIXES.values()], "scenario_view")
    table = probabilities[probabilities["event"].astype(str).isin(SUMMARY_EVENTS)].copy()
    table["scenario"] = table["scenario"].astype(str)
    view = points.copy()
    names = view["scenario"].astype(str)
    for event in SUMMARY_EVENTS:
        rows = table[table["event"].astype(str) == event].drop_duplicates("scenario").set_index("scenario")
        for suffix, column in VIEW_SUFFIXES.items():
            values = names.map(rows[column]) if len(rows) else pd.Series(np.nan, index=view.index)
            if column in ("successes", "trials"):
                values = values.fillna(0).astype(np.int64)
            else:
                values = values.astype(np.float64)
            view[f"p_{event}{suffix}"] = values.to_numpy()
    return view


def rows_of_role(frame: pd.DataFrame, role: str, law: str | None = None, medium: str | None = None) -> pd.DataFrame:
    """The rows of a scenario table or view with ``role`` (and ``law``, ``medium``), by value."""
    if frame is None or not {"role"} <= set(frame.columns):
        return pd.DataFrame()
    rows = frame[frame["role"].astype(str) == str(role)]
    if law is not None:
        rows = rows[rows["law"].astype(str) == law]
    if medium is not None:
        rows = rows[rows["medium"].astype(str) == medium]
    if "value" in rows:
        rows = rows[np.isfinite(pd.to_numeric(rows["value"], errors="coerce").to_numpy(dtype=np.float64))]
        rows = rows.sort_values("value", kind="stable")
    return rows


def _missing(value) -> bool:
    try:
        return value is None or not math.isfinite(float(value))
    except (TypeError, ValueError):
        return True


def scenario_labels(scenarios: pd.DataFrame | None) -> dict[str, str]:
    """Short, readable labels of the scenarios of an analysis ``scenarios`` table.

    A named case keeps its name; a generated scenario (a sweep point, a grid cell, an audit step)
    is named by its medium, its point (``f = 0.2 Hz``, ``D_s = 306 mm``, ``45 rpm``) and its law
    when the study has both: ``air, f = 0.2 Hz, paper``; an audit step also by its case
    (``base, air, dt = 5e-05 s``). Labels two scenarios would share are replaced by the full names.
    The report shows the full name on hover.
    """
    if scenarios is None or "scenario" not in scenarios:
        return {}
    laws = set(scenarios["law"].astype(str)) if "law" in scenarios else set()
    labels = {}
    for row in scenarios.itertuples():
        name = str(row.scenario)
        if not str(getattr(row, "group", "")):
            labels[name] = name
            continue
        bits = [str(row.medium)]
        if str(row.group) == "audit":  # an audit case is named by the study: keep its name
            bits.insert(0, str(getattr(row, "seed_name", "")).split("/")[-1])
        for key, value in ((getattr(row, "parameter", ""), getattr(row, "value", None)),
                           (getattr(row, "parameter2", ""), getattr(row, "value2", None))):
            if key and not _missing(value):
                bits.append(parameter(key).point(value))
        if len(laws) > 1:
            bits.append(str(row.law))
        labels[name] = ", ".join(bit for bit in bits if bit)
    counts = pd.Series(list(labels.values())).value_counts()
    return {name: name if counts[label] > 1 else label for name, label in labels.items()}  # never ambiguous
