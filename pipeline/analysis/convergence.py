"""Convergence of the Monte Carlo estimates with sample size, and whether the study is big enough.

:func:`probability_convergence` recomputes the scenario probabilities on the first m members,
:func:`sobol_convergence` the Sobol indices on the first N' base points of the design, and
:func:`meets_target` reads either table at its full size, compares the interval half-width with
a target and, from the 1/sqrt(n) law, estimates the size that would meet it.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pandas as pd

from .probabilities import (
    EVENTS,
    event_outcomes,
    groups_in_order,
    require_columns,
    scenario_rows,
    wilson_interval,
)
from .sobol import sensitivity_rows, sobol_indices

#: The smallest sample size of the default size ladders.
SMALLEST_DEFAULT_SIZE = 8

PROBABILITY_CONVERGENCE_COLUMNS = ["scenario", "event", "sample_size", "estimate", "ci_low", "ci_high", "half_width",
                                   "trials", "n_failed", "confidence"]
SOBOL_CONVERGENCE_COLUMNS = ["quantity", "parameter", "sample_size", "ST", "ST_conf", "S1", "S1_conf", "status",
                             "aleatory_share", "replicates", "n_failed", "confidence"]


def default_sizes(full_size: int) -> list[int]:
    """Powers of two from 8 up to ``full_size``, then ``full_size`` itself (just it when < 8)."""
    full_size = int(full_size)
    sizes = []
    size = SMALLEST_DEFAULT_SIZE
    while size < full_size:
        sizes.append(size)
        size *= 2
    return sizes + [full_size] if full_size > 0 else []


def _ladder(sizes: Sequence[int] | None, full_size: int) -> list[int]:
    if sizes is None:
        return default_sizes(full_size)
    chosen = sorted({int(s) for s in sizes})
    if chosen and chosen[0] < 1:
        raise ValueError(f"sample sizes must be positive, got {chosen[0]}")
    return [s for s in chosen if s <= full_size]


def probability_convergence(
    results: pd.DataFrame,
    event: str,
    sizes: Sequence[int] | None = None,
    confidence: float = 0.95,
) -> pd.DataFrame:
    """The estimate and Wilson interval of one event on growing subsets of each scenario.

    The subset of size m is the first m members of the scenario by ``replicate`` index (any
    status); the probability is over its ok members, like :func:`scenario_probabilities`.

    Parameters
    ----------
    results : per-realization results; rows with ``kind == 'scenario'`` are used.
    event : a key of :data:`~pipeline.analysis.probabilities.EVENTS`.
    sizes : subset sizes; default powers of two from 8 up to the scenario's M members, plus M.
        Sizes above a scenario's M are skipped for that scenario.
    confidence : level of the Wilson intervals.

    Returns
    -------
    DataFrame with columns ``scenario, event, sample_size, estimate, ci_low, ci_high,
    half_width, trials, n_failed, confidence``: ``sample_size`` members, ``trials`` of them
    counted (:func:`~pipeline.analysis.probabilities.event_outcomes`), ``n_failed`` not.
    """
    if event not in EVENTS:
        raise KeyError(f"unknown event '{event}'; known events: {list(EVENTS)}")
    rows = []
    for scenario, group in groups_in_order(scenario_rows(results), "scenario"):
        require_columns(group, ["replicate"], "probability_convergence")
        group = group.sort_values("replicate", kind="stable")
        counted, happened = event_outcomes(group, event)
        ok_so_far, happened_so_far = np.cumsum(counted), np.cumsum(happened)
        for size in _ladder(sizes, len(group)):
            trials, successes = int(ok_so_far[size - 1]), int(happened_so_far[size - 1])
            low, high = wilson_interval(successes, trials, confidence)
            rows.append({
                "scenario": scenario,
                "event": event,
                "sample_size": size,
                "estimate": successes / trials if trials else float("nan"),
                "ci_low": low,
                "ci_high": high,
                "half_width": (high - low) / 2.0,
                "trials": trials,
                "n_failed": size - trials,
                "confidence": confidence,
            })
    return pd.DataFrame(rows, columns=PROBABILITY_CONVERGENCE_COLUMNS)


def sobol_convergence(
    names: Sequence[str],
    results_sensitivity: pd.DataFrame,
    quantity: str,
    sizes: Sequence[int] | None = None,
    confidence: float = 0.95,
    bootstrap: int = 1000,
    seed: int = 0,
) -> pd.DataFrame:
    """Sobol indices of one quantity recomputed on the first N' base points of the design.

    With ``calc_second_order=False`` SALib's design holds D + 2 contiguous rows per base point
    (base point b is rows b (D + 2) .. b (D + 2) + D + 1), so the first N' base points are the
    sample indices below N' (D + 2); every replicate of those points is used. At N' = N the rows
    are those of :func:`~pipeline.analysis.sobol.sobol_indices` with the same arguments.

    Parameters
    ----------
    names, results_sensitivity, quantity, confidence, bootstrap, seed :
        as for :func:`~pipeline.analysis.sobol.sobol_indices`.
    sizes : numbers of base points N'; default powers of two from 8 up to N, plus N. Sizes
        above N are skipped.

    Returns
    -------
    DataFrame with columns ``quantity, parameter, sample_size, ST, ST_conf, S1, S1_conf, status,
    aleatory_share, replicates, n_failed, confidence``; ``sample_size`` is N'.
    """
    rows = sensitivity_rows(results_sensitivity)
    require_columns(rows, ["sample_index"], "sobol_convergence")
    points_per_base = len(names) + 2
    n_points = int(rows["sample_index"].max()) + 1 if len(rows) else 0
    if n_points % points_per_base:
        raise ValueError(f"{n_points} design points is not a multiple of D + 2 = {points_per_base}")
    n_base = n_points // points_per_base
    tables = []
    for size in _ladder(sizes, n_base):
        subset = rows[rows["sample_index"].to_numpy() < size * points_per_base]
        table = sobol_indices(names, subset, quantity, confidence=confidence, bootstrap=bootstrap, seed=seed)
        table["sample_size"] = size
        table["confidence"] = confidence
        tables.append(table[SOBOL_CONVERGENCE_COLUMNS])
    if not tables:
        return pd.DataFrame(columns=SOBOL_CONVERGENCE_COLUMNS)
    return pd.concat(tables, ignore_index=True)


def _percent(confidence: float) -> str:
    return f"{confidence * 100:g} %"


def meets_target(convergence_table: pd.DataFrame, target_half_width: float, confidence: float = 0.95) -> pd.DataFrame:
    """Whether the study's full size meets a target interval half-width, and what would.

    Works on probability tables (a ``half_width`` column: :func:`probability_convergence`,
    :func:`~pipeline.analysis.probabilities.scenario_probabilities`) and on Sobol tables (an
    ``ST_conf`` column: :func:`sobol_convergence`, :func:`~pipeline.analysis.sobol.sobol_indices`).
    Per group (scenario and event, or quantity and parameter) the row of the largest sample size
    is read; it meets the target when its half-width (``half_width``, or ``ST_conf``, the
    bootstrap half-width of ST) is <= ``target_half_width``. Otherwise the needed size is
    estimated from the 1/sqrt(n) law: ``ceil(n (width / target)^2)``.

    Parameters
    ----------
    convergence_table : one of the tables above.
    target_half_width : the half-width aimed for.
    confidence : level named in the statement when the table has no ``confidence`` column.

    Returns
    -------
    DataFrame, one row per group: the group's key columns, ``estimate`` (a label such as
    "P(contact) in air" or "ST of collar.length for r_max"), ``value`` (the probability or ST),
    ``sample_size`` (members per scenario M, or base points N), ``half_width`` (the half-width
    read: ``half_width`` or ``ST_conf``), ``target``, ``meets_target`` (bool; False where
    the width is undefined), ``needed_size`` (the current size where the target is met, NaN where
    the width is undefined) and ``statement``, e.g. "M = 64 gives a 95 % half-width of 0.11 >
    target 0.05: about 310 needed". ``result.meets_target.all()`` is the one-word answer.
    """
    if not target_half_width > 0:
        raise ValueError(f"the target half-width must be positive, got {target_half_width}")
    table = convergence_table.copy()
    if "half_width" in table.columns:
        kind, keys, width_column, letter, unit = "probability", ["scenario", "event"], "half_width", "M", ""
        if "sample_size" not in table.columns:
            require_columns(table, ["trials", "n_failed"], "meets_target")
            table["sample_size"] = table["trials"] + table["n_failed"]
    elif "ST_conf" in table.columns:
        kind, keys, width_column, letter, unit = "sobol", ["quantity", "parameter"], "ST_conf", "N", " base points"
        if "sample_size" not in table.columns:
            require_columns(table, ["n_base"], "meets_target")
            table["sample_size"] = table["n_base"]
    else:
        raise KeyError("meets_target needs a probability table (column 'half_width') or a Sobol table "
                       "(column 'ST_conf')")
    keys = [k for k in keys if k in table.columns]
    if "confidence" not in table.columns:
        table["confidence"] = confidence
    full = table.sort_values("sample_size", kind="stable")
    full = full.groupby(keys, sort=False, observed=True).tail(1) if keys else full.tail(1)

    rows = []
    for _, row in full.iterrows():
        size, width = int(row["sample_size"]), float(row[width_column])
        level = _percent(float(row["confidence"]))
        what = f"{level} half-width" if kind == "probability" else f"{level} bootstrap half-width of ST"
        if not math.isfinite(width):
            met, needed = False, float("nan")
            statement = f"{letter} = {size}{unit} gives no {what}: the interval is undefined (no ok members)"
        elif width <= target_half_width:
            met, needed = True, size
            statement = f"{letter} = {size}{unit} gives a {what} of {width:.2g} <= target {target_half_width:g}"
        else:
            met = False
            needed = int(math.ceil(size * (width / target_half_width) ** 2))
            statement = (f"{letter} = {size}{unit} gives a {what} of {width:.2g} > target {target_half_width:g}: "
                         f"about {needed}{unit} needed")
            if kind == "sobol":
                statement += f" (next power of two {2 ** math.ceil(math.log2(needed))})"
        if kind == "probability":
            label = f"P({row.get('event', 'event')}) in {row.get('scenario', 'the scenario')}"
            value = float(row["estimate"]) if "estimate" in row else float("nan")
        else:
            label = f"ST of {row.get('parameter', 'the parameter')} for {row.get('quantity', 'the quantity')}"
            value = float(row["ST"]) if "ST" in row else float("nan")
        rows.append({**{k: row[k] for k in keys}, "estimate": label, "value": value,
                     "sample_size": size, "half_width": width,
                     "target": float(target_half_width), "meets_target": met, "needed_size": needed,
                     "statement": statement})
    columns = [*keys, "estimate", "value", "sample_size", "half_width", "target", "meets_target", "needed_size",
               "statement"]
    return pd.DataFrame(rows, columns=columns)
