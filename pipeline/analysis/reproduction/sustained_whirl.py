"""The sustained-whirl table: per scenario, who enters sustained backward whirl, when, and how fast
it whirls while on the wall, laid beside the scenario view.

What this module is for: the paper's "backward whirl maintained around 13 rad/s" is read a second
time (:mod:`pipeline.analysis.reproduction.claims`) on the members that whirl backward for good,
not on the mean whirl speed over the whole window of every member in contact. Its numbers come
from the per-realization results, the kernel's ``sustained_backward_whirl_time`` (the onset of
the first backward-whirling run that touched the wall and lasted
``pipeline.model.kernel.SUSTAINED_BACKWARD_WHIRL``) and ``contact_whirl_speed``:

- :func:`sustained_whirl_summary`: one row per scenario, :data:`SUSTAINED_VIEW_COLUMNS`: the
  fraction entering by T with its Wilson interval, the Kaplan-Meier median entry time and the
  median contact whirl speed of those that entered, each with its interval.
- :func:`with_sustained_whirl`: the scenario view with those columns beside each scenario (what
  the claims read).

Pure functions of tables: nothing is read or written.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pandas as pd

from ..probabilities import first_contact_curve, ok_mask, wilson_interval
from ..summary import median_interval

#: The columns :func:`sustained_whirl_summary` adds to the view, per scenario.
SUSTAINED_VIEW_COLUMNS = [
    "n_sustained_members", "n_sustained_backward_whirl",
    "p_sustained_backward_whirl", "p_sustained_backward_whirl_low", "p_sustained_backward_whirl_high",
    "sustained_entry_time_q50", "sustained_entry_time_q50_low", "sustained_entry_time_q50_high",
    "sustained_contact_whirl_speed_q50", "sustained_contact_whirl_speed_q50_low",
    "sustained_contact_whirl_speed_q50_high", "n_sustained_contact_whirl"]


def _first_time_at(curve: pd.DataFrame, column: str, level: float) -> float:
    """The first t of a step curve at which ``column`` reaches ``level`` (NaN: not by its end)."""
    reached = curve.loc[curve[column].to_numpy(dtype=np.float64) >= level, "t"]
    return float(reached.iloc[0]) if len(reached) else math.nan


def _sustained_statistics(group: pd.DataFrame, t_end: float | None, confidence: float) -> dict:
    ok = ok_mask(group) if len(group) else np.zeros(0, dtype=bool)
    members = group[ok]
    times = members["sustained_backward_whirl_time"].to_numpy(dtype=np.float64)
    entered = np.isfinite(times)
    n, k = int(len(members)), int(entered.sum())
    low, high = wilson_interval(k, n, confidence)
    row = {"n_sustained_members": n, "n_sustained_backward_whirl": k,
           "p_sustained_backward_whirl": k / n if n else math.nan,
           "p_sustained_backward_whirl_low": low, "p_sustained_backward_whirl_high": high}
    # the time of entry, right-censored at T (never entered: censored), as for the first contact;
    # without T, at the latest entry: every censoring time is T, after every entry, so the curve
    # up to the latest entry is the same
    latest = float(times[entered].max()) if k else 0.0
    horizon = float(t_end) if t_end is not None else (latest if latest > 0 else 1.0)
    curve = first_contact_curve(members.assign(scenario="_", first_contact_time=times), horizon, "_", confidence)
    median = _first_time_at(curve, "probability", 0.5) if n else math.nan
    row.update({"sustained_entry_time_q50": median,
                "sustained_entry_time_q50_low": _first_time_at(curve, "ci_high", 0.5) if n else math.nan,
                "sustained_entry_time_q50_high": _first_time_at(curve, "ci_low", 0.5) if n else math.nan})
    speeds = members.loc[entered, "contact_whirl_speed"].to_numpy(dtype=np.float64)
    speeds = speeds[np.isfinite(speeds)]
    (row["sustained_contact_whirl_speed_q50"], row["sustained_contact_whirl_speed_q50_low"],
     row["sustained_contact_whirl_speed_q50_high"]) = median_interval(speeds, confidence)
    row["n_sustained_contact_whirl"] = int(speeds.size)
    return row


def sustained_whirl_summary(results: pd.DataFrame, scenarios: Sequence[str], t_end: float | None = None,
                            confidence: float = 0.95) -> pd.DataFrame:
    """Per scenario: who enters sustained backward whirl, when, and how fast it whirls on the wall.

    Parameters
    ----------
    results : per-realization results with ``scenario, status, contact_whirl_speed`` (rad/s) and
        ``sustained_backward_whirl_time`` (s, NaN: never); only ``kind == 'scenario'`` rows (when
        there is a ``kind`` column) and ok members count.
    scenarios : the scenario names, in the order of the rows returned.
    t_end : the horizon T, s, at which the entry time is right-censored; None: the latest entry
        (the same curve up to it: every censoring time is T, after every entry).
    confidence : level of the intervals.

    Returns
    -------
    One row per scenario with ``scenario`` and :data:`SUSTAINED_VIEW_COLUMNS`:

    - ``n_sustained_members`` ok members, ``n_sustained_backward_whirl`` of them entering
      sustained backward whirl (``pipeline.model.kernel.SUSTAINED_BACKWARD_WHIRL``);
    - ``p_sustained_backward_whirl`` with ``_low/_high``: the fraction entering by T, the
      Kaplan-Meier estimate at T of the entry time right-censored at T (equal to k/n, since every
      member is followed to T), with the Wilson interval of every probability of the study;
    - ``sustained_entry_time_q50`` with ``_low/_high``: the Kaplan-Meier median entry time (s) and
      its interval read off the pointwise Greenwood band, as
      :func:`~pipeline.analysis.probabilities.first_contact_curve` gives it for the first
      contact; NaN where the estimate (or band) stays below 0.5 by T (the median lies beyond T);
    - ``sustained_contact_whirl_speed_q50`` with ``_low/_high`` (rad/s): the median
      ``contact_whirl_speed`` of the members that entered, with its distribution-free interval
      (:func:`~pipeline.analysis.summary.median_interval`), and ``n_sustained_contact_whirl``, the
      number of those with a contact whirl speed (touching the wall in the window).
    """
    if "kind" in results.columns:
        results = results[results["kind"].astype(str) == "scenario"]
    by_name = {str(name): group for name, group in results.groupby(results["scenario"].astype(str), sort=False)}
    rows = [{"scenario": str(name),
             **_sustained_statistics(by_name.get(str(name), results.iloc[0:0]), t_end, confidence)}
            for name in scenarios]
    return pd.DataFrame(rows, columns=["scenario", *SUSTAINED_VIEW_COLUMNS])


def with_sustained_whirl(view: pd.DataFrame, results: pd.DataFrame | None, t_end: float | None = None,
                         confidence: float = 0.95) -> pd.DataFrame:
    """``view`` with :data:`SUSTAINED_VIEW_COLUMNS` beside each scenario (from ``results``); the
    view as it is when ``results`` is None (the view may hold the columns already)."""
    if view is None or "scenario" not in view.columns or results is None:
        return view
    table = sustained_whirl_summary(results, view["scenario"].astype(str).tolist(), t_end, confidence)
    out = view.drop(columns=[c for c in SUSTAINED_VIEW_COLUMNS if c in view.columns])
    for column in SUSTAINED_VIEW_COLUMNS:
        out[column] = table[column].to_numpy()
    return out


