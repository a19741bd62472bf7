"""The operating envelope: the largest rotation speed at each weight on bit that keeps a
probability at or below a target, by the estimate and by either bound of its interval.

Contract: :func:`operating_envelope` takes the rows of an rpm x weight-on-bit grid (role
``regime_map``) of the scenario view (:func:`pipeline.analysis.summary.scenario_view`) and
returns one row per weight on bit (N) with the limits in rpm. A pure function of a table.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ...reference.vocabulary import EVENTS as EVENT_WORDS
from ..probabilities import require_columns

ENVELOPE_COLUMNS = ["weight_on_bit", "rpm_estimate", "rpm_conservative", "rpm_optimistic", "target", "note"]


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
    summary_regime : scenario-view rows of one rpm x weight-on-bit grid (one medium and law):
        ``parameter = 'operation.rpm'`` with ``value`` in rev/min and ``parameter2 =
        'operation.weight_on_bit'`` with ``value2`` in N (or the two axes the other way round).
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
    label = EVENT_WORDS[event].short if event in EVENT_WORDS else f"P({event})"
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
