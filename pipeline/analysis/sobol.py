"""Sobol sensitivity indices of the stochastic simulator, with its aleatory share.

The collar's response Y depends on the uncertain parameters X and on the random collision
sequence w. Following Hart, Alexanderian and Gremaud (2017), "Efficient computation of Sobol'
indices for stochastic models" (SIAM J. Sci. Comput. 39(4), A1514-A1530), each point of the
Sobol design is simulated R times with independent collision sequences; the first-order and
total indices are those of the parameter-driven part E[Y | X], estimated by SALib's Saltelli /
Jansen estimators applied to the replicate means, and the part of Var(Y) that no parameter can
explain, the aleatory share E[Var(Y | X)] / Var(Y), is reported beside them.

The design is SALib's ``SALib.sample.sobol.sample(problem, N, calc_second_order=False)``: N base
points of D + 2 contiguous rows each, row i being ``sample_index`` i. The analysis needs only the
parameter names and the results ordered by ``sample_index``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd

from .probabilities import ok_mask, require_columns

#: Columns of :func:`sobol_indices` and :func:`sobol_table`.
#: A Sobol estimate further than this outside [0, 1] is not an index but sampling noise of a base
#: sample too small for it (SALib's estimators are unbiased, not bounded: ST = 2.1 at N = 64 is
#: seen); nearer, it is noise around an index of 0 or 1 and reads as that index.
SOBOL_EXCURSION = 0.05


def outside_unit_interval(value, excursion: float = SOBOL_EXCURSION) -> bool:
    """Whether a Sobol estimate lies more than ``excursion`` outside [0, 1] (False for NaN)."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        return False
    return bool(np.isfinite(value) and (value < -excursion or value > 1.0 + excursion))


SOBOL_COLUMNS = ["quantity", "parameter", "S1", "S1_conf", "ST", "ST_conf", "status", "aleatory_share",
                 "n_base", "replicates", "n_failed"]


def sensitivity_rows(results: pd.DataFrame) -> pd.DataFrame:
    """The rows of the Sobol design: ``kind == 'sensitivity'`` when the table has a ``kind`` column."""
    if "kind" in results.columns:
        return results[results["kind"].astype(str) == "sensitivity"]
    return results


def salib_seed(seed: int) -> int:
    """The seed handed to ``SALib.analyze.sobol.analyze`` for the bootstrap.

    SALib ignores a seed of 0 (``if seed:``) and then draws from numpy's global state, so the
    user's seed is mapped through ``SeedSequence`` to a positive integer: every seed, 0 included,
    gives reproducible confidence intervals.
    """
    state = int(np.random.SeedSequence(int(seed)).generate_state(1, np.uint32)[0])
    return state or 1


def _quantity_values(rows: pd.DataFrame, quantity: str) -> np.ndarray:
    values = rows[quantity]
    if values.dtype == object:
        values = values.astype(float)
    return values.to_numpy(dtype=np.float64)


def replicate_statistics(results_sensitivity: pd.DataFrame, quantity: str) -> tuple[np.ndarray, np.ndarray]:
    """Mean and unbiased variance of ``quantity`` over each design point's ok replicates.

    Parameters
    ----------
    results_sensitivity : rows of the Sobol design (``sample_index >= 0``; rows of another
        ``kind`` are ignored), any number of replicates per point.
    quantity : result column; booleans count as 0/1, so their mean is a probability.

    Returns
    -------
    means, variances : float arrays of length n, entry i for ``sample_index`` i. ``variances`` is
        NaN where a point has fewer than two ok replicates.

    Raises
    ------
    ValueError
        When the sample indices are not exactly 0 .. n-1, when every replicate of some point
        failed (the message names those sample indices), or when an ok member has a NaN value of
        ``quantity`` (a replicate mean would then silently rest on fewer members).
    """
    rows = sensitivity_rows(results_sensitivity)
    require_columns(rows, ["sample_index", "status", quantity], "replicate_statistics")
    if rows.empty:
        raise ValueError("replicate_statistics: no sensitivity rows")
    index = rows["sample_index"].to_numpy(dtype=np.int64)
    present = np.unique(index)
    n_points = int(present.max()) + 1
    if present.min() < 0 or present.size != n_points:
        missing = np.setdiff1d(np.arange(n_points), present)
        raise ValueError(f"sample indices must be 0 .. n-1 without gaps; missing {missing[:20].tolist()}"
                         f"{' ...' if missing.size > 20 else ''}, smallest {int(present.min())}")
    ok = ok_mask(rows)
    values = _quantity_values(rows, quantity)
    bad = ok & ~np.isfinite(values)
    if bad.any():
        where = np.unique(index[bad])
        raise ValueError(f"'{quantity}' is NaN or infinite for ok members at sample indices {where[:20].tolist()}"
                         f"{' ...' if where.size > 20 else ''}; Sobol indices need a value for every ok member")
    frame = pd.DataFrame({"sample_index": index[ok], "value": values[ok]})
    grouped = frame.groupby("sample_index")["value"].agg(["mean", "var", "count"]).reindex(np.arange(n_points))
    empty = grouped.index[grouped["count"].fillna(0).to_numpy() == 0].to_numpy()
    if empty.size:
        raise ValueError(f"every replicate failed at sample indices {empty[:20].tolist()}"
                         f"{' ...' if empty.size > 20 else ''} ({empty.size} of {n_points} design points): "
                         "the replicate mean is undefined there, so the Sobol estimators cannot run")
    means = grouped["mean"].to_numpy(dtype=np.float64)
    variances = grouped["var"].to_numpy(dtype=np.float64)  # ddof=1, NaN for a single replicate
    return means, variances


def sobol_indices(
    names: Sequence[str],
    results_sensitivity: pd.DataFrame,
    quantity: str,
    confidence: float = 0.95,
    bootstrap: int = 1000,
    seed: int = 0,
) -> pd.DataFrame:
    """First-order and total Sobol indices of E[quantity | X], and the aleatory share.

    Parameters
    ----------
    names : the D uncertain parameters, in the column order of the Sobol design.
    results_sensitivity : results of the design, N (D + 2) design points with replicates
        (see :func:`replicate_statistics`).
    quantity : result column (floats or booleans).
    confidence : level of SALib's bootstrap intervals (``S1_conf``, ``ST_conf`` are their
        half-widths).
    bootstrap : number of bootstrap resamples.
    seed : seed of the bootstrap (see :func:`salib_seed`).

    Returns
    -------
    DataFrame, one row per parameter, columns ``quantity, parameter, S1, S1_conf, ST, ST_conf,
    status, aleatory_share, n_base, replicates, n_failed``.

    ``status`` is 'ok', or 'constant' when the replicate means do not vary over the design
    (e.g. ``contacted`` False everywhere): then no parameter explains any variance, and S1, ST
    and their conf are 0.0 instead of SALib's NaN.

    ``aleatory_share`` = mean over design points of the replicate variance / the variance of all
    individual ok realizations, clipped to [0, 1]: the share of Var(Y) due to the collision
    sequence alone. It needs R >= 2 replicates per point: NaN when no point has two ok
    replicates (status stays 'ok'); 0.0 when the total variance is 0.

    ``n_base`` is N, ``replicates`` the largest number of members (any status) of one design
    point, ``n_failed`` the number of failed members, whose values were left out of the
    replicate means.

    Notes
    -----
    The indices are those of the replicate mean, whose variance still holds E[Var(Y|X)] / R of
    noise, independent from row to row. With a large aleatory share and few replicates, S1 is
    biased low by the factor V / (V + E[Var(Y|X)] / R), V = Var(E[Y|X]), and each ST is pulled
    up by (E[Var(Y|X)] / R) / (V + E[Var(Y|X)] / R), which no parameter explains.
    """
    names = list(names)
    if not names:
        raise ValueError("sobol_indices needs at least one parameter name")
    rows = sensitivity_rows(results_sensitivity)
    means, variances = replicate_statistics(rows, quantity)
    n_dimensions = len(names)
    if means.size % (n_dimensions + 2):
        raise ValueError(f"{means.size} design points is not a multiple of D + 2 = {n_dimensions + 2} "
                         f"(D = {n_dimensions} parameters {names}): the results do not match SALib's "
                         "first-order Sobol design")
    n_base = means.size // (n_dimensions + 2)

    ok = ok_mask(rows)
    individual = _quantity_values(rows, quantity)[ok]
    total_variance = float(np.var(individual, ddof=1)) if individual.size > 1 else 0.0
    replicates = int(rows.groupby("sample_index").size().max())
    within = variances[np.isfinite(variances)]
    if total_variance == 0.0:
        aleatory_share = 0.0
    elif within.size == 0:
        aleatory_share = float("nan")
    else:
        aleatory_share = float(np.clip(within.mean() / total_variance, 0.0, 1.0))

    if np.ptp(means) == 0.0:
        status = "constant"
        first = first_conf = total = total_conf = np.zeros(n_dimensions)
    else:
        from SALib.analyze import sobol as salib_sobol

        problem = {"num_vars": n_dimensions, "names": names, "bounds": [[0.0, 1.0]] * n_dimensions}
        indices = salib_sobol.analyze(problem, means, calc_second_order=False, num_resamples=int(bootstrap),
                                      conf_level=confidence, seed=salib_seed(seed))
        status = "ok"
        first, first_conf = np.asarray(indices["S1"]), np.asarray(indices["S1_conf"])
        total, total_conf = np.asarray(indices["ST"]), np.asarray(indices["ST_conf"])

    return pd.DataFrame({
        "quantity": quantity,
        "parameter": names,
        "S1": first.astype(np.float64),
        "S1_conf": first_conf.astype(np.float64),
        "ST": total.astype(np.float64),
        "ST_conf": total_conf.astype(np.float64),
        "status": status,
        "aleatory_share": aleatory_share,
        "n_base": int(n_base),
        "replicates": replicates,
        "n_failed": int((~ok).sum()),
    }, columns=SOBOL_COLUMNS)


def sobol_table(
    names: Sequence[str],
    results_sensitivity: pd.DataFrame,
    quantities: Sequence[str],
    confidence: float = 0.95,
    bootstrap: int = 1000,
    seed: int = 0,
) -> pd.DataFrame:
    """:func:`sobol_indices` for each quantity, stacked: one row per (quantity, parameter)."""
    tables = [sobol_indices(names, results_sensitivity, q, confidence=confidence, bootstrap=bootstrap, seed=seed)
              for q in quantities]
    if not tables:
        return pd.DataFrame(columns=SOBOL_COLUMNS)
    return pd.concat(tables, ignore_index=True)
