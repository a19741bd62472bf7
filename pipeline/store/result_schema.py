"""The schema of a results part, checked where results arrive (from a worker) and where they
are read back (from disk): the columns and dtypes, the design rows the part was asked for, and
the ranges every valid member's quantities must lie in.

What this is for: a part's digest proves the file is the one written, not that what was written
is right. A worker can return another study's rows (the same task key on a shared scheduler),
and a file can be rewritten with its digest. :func:`result_problem` names the first rule a table
breaks, or returns None; the simulate stage refuses such a chunk before writing it, and the store
rejects such a part (and simulate recomputes it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..model.solver import sub_window_column
from ..reference.quantities import QUANTITIES, SUB_WINDOW_FAMILIES

#: Quantity columns of a part, in order, and their dtype kinds (f float, b bool, i integer,
#: category: the status words), from the registry :mod:`pipeline.reference.quantities`
#: (tests/test_quantities.py checks them against what pipeline.model.solver.simulate_ensemble writes).
QUANTITY_KINDS = {entry.name: entry.kind for entry in QUANTITIES}
#: The sub-window families ``swNN_<family>``, in their order within a sub-window, and their kinds.
SUB_WINDOW_KINDS = {family.name: family.kind for family in SUB_WINDOW_FAMILIES}

#: Quantities every valid ("ok") member has as a finite number (the others may be NaN: no contact,
#: no whirl in contact, no failure).
FINITE_WHEN_OK = ("r_max", "x_max", "y_max", "v_max", "contact_time_fraction", "peak_contact_force",
                  "r_max_after_burn_in", "contact_time_fraction_after_burn_in", "peak_contact_force_after_burn_in",
                  "mean_whirl_speed")

#: Quantities in [0, 1] (shares of time), and quantities >= 0 (lengths, speeds, forces, counts).
FRACTIONS = ("contact_time_fraction", "contact_time_fraction_after_burn_in")
NON_NEGATIVE = ("r_max", "x_max", "y_max", "v_max", "peak_contact_force", "r_max_after_burn_in",
                "peak_contact_force_after_burn_in", "impact_count", "impact_count_after_burn_in")
#: Times that lie in [0, T] of their member where they are numbers (T its horizon).
TIMES = ("first_contact_time", "first_contact_time_after_burn_in", "failure_time", "sustained_backward_whirl_time",
         "retired_time")

#: Slack on [0, t_end] for event times (s): a float sum of steps may end a few ulps past T.
TIME_SLACK = 1e-9


def _kind_ok(series: pd.Series, kind: str) -> bool:
    if kind == "category":
        return isinstance(series.dtype, pd.CategoricalDtype)
    return series.dtype.kind == kind or (kind == "i" and series.dtype.kind == "u")


@dataclass(frozen=True)
class ResultShape:
    """What a study's results rows may be: the horizon each was integrated to (``t_end``, or for
    a rate member one of the rate horizons) and the sub-window columns every part has (those of
    the longest horizon; a row's sub-windows after its own horizon hold nothing observed)."""

    t_end: float
    rate_horizons: tuple[float, ...]
    rate_groups: frozenset[str]
    sub_window_length: float
    reported_sub_windows: int

    @classmethod
    def of(cls, study) -> "ResultShape":
        simulation = study.simulation
        rate = study.has_rate_members
        return cls(float(simulation.t_end), simulation.rate_horizons() if rate else (),
                   frozenset(study.rate_groups()), simulation.sub_window_length,
                   simulation.reported_sub_windows(rate))

    @property
    def longest(self) -> float:
        return max((float(self.t_end), *self.rate_horizons))

    def horizon_problem(self, groups: np.ndarray, horizons: np.ndarray) -> str | None:
        """Why some row's horizon is not one its group's members may have, or None."""
        rate = np.isin(groups, list(self.rate_groups))
        allowed_rate = np.isin(horizons, np.asarray(self.rate_horizons, dtype=np.float64))
        bad = np.flatnonzero(~np.where(rate, allowed_rate, horizons == self.t_end))
        if not len(bad):
            return None
        i = bad[0]
        if rate[i]:
            return (f"has a rate member integrated to {horizons[i]:g} s, which is none of the rate horizons "
                    f"({', '.join(f'{h:g}' for h in self.rate_horizons)} s)")
        return f"has a member integrated to {horizons[i]:g} s, not to the study's t_end = {self.t_end:g} s"


def expected_columns(design_columns, sub_windows: int) -> list[str]:
    """The columns of a part, in order: the design's, the quantities, the sub-window columns."""
    sub = [sub_window_column(k, name) for k in range(int(sub_windows)) for name in SUB_WINDOW_KINDS]
    return [*design_columns, *QUANTITY_KINDS, *sub]


def result_problem(table: pd.DataFrame, rows: pd.DataFrame, shape: ResultShape,
                   design_hash: str | None = None) -> str | None:
    """The first rule ``table`` (a part, or a chunk a worker returned) breaks, in words, or None.

    Parameters
    ----------
    table : the part's rows, in realization order.
    rows : the design rows it was asked for (same order).
    shape : the horizons and sub-window columns the study's rows may have (:class:`ResultShape`).
    design_hash : when given, the column ``design_hash`` must hold it in every row (a part on disk).
    """
    sub_windows = shape.reported_sub_windows
    wanted = expected_columns(rows.columns, sub_windows) + (["design_hash"] if design_hash is not None else [])
    missing = [c for c in wanted if c not in table.columns]
    if missing:
        return f"lacks the column{'s' if len(missing) > 1 else ''} {', '.join(missing[:4])}"
    extra = [c for c in table.columns if c not in wanted]
    if extra:
        return f"has columns no part has: {', '.join(map(str, extra[:4]))}"
    if len(table) != len(rows):
        return f"has {len(table)} rows for {len(rows)} realizations"
    for column in rows.columns:  # the design rows asked for, bit for bit (seeds, parameters, names)
        mine, asked = table[column].reset_index(drop=True), rows[column].reset_index(drop=True)
        if mine.dtype != asked.dtype and not (mine.dtype.kind in "OUS" and asked.dtype.kind in "OUS"):
            return f"column {column} is {mine.dtype}, the design's is {asked.dtype}"
        if asked.dtype.kind == "f":
            same = np.array_equal(mine.to_numpy().view(np.uint64), asked.to_numpy(dtype=np.float64).view(np.uint64))
        else:
            same = bool((mine.astype(str).to_numpy() == asked.astype(str).to_numpy()).all())
        if not same:
            return f"column {column} differs from the design rows asked for (another study's or design's results)"
    if design_hash is not None and not (table["design_hash"].astype(str) == design_hash).all():
        return f"holds rows of another design hash than {design_hash}"
    kinds = {**QUANTITY_KINDS, **{sub_window_column(k, name): kind for k in range(int(sub_windows))
                                 for name, kind in SUB_WINDOW_KINDS.items()}}
    for column, kind in kinds.items():
        if not _kind_ok(table[column], kind):
            return f"column {column} is {table[column].dtype}, not of kind {kind}"
    horizons = table["horizon"].to_numpy(dtype=np.float64)
    groups = rows["group"].astype(str).to_numpy() if "group" in rows else np.full(len(rows), "")
    problem = shape.horizon_problem(groups, horizons)
    if problem is not None:
        return problem
    # a row's sub-windows after its horizon: nothing observed
    own = np.rint(horizons / shape.sub_window_length).astype(np.int64)
    for k in range(int(own.min()) if len(own) else sub_windows, sub_windows):
        after = own <= k
        for name in SUB_WINDOW_KINDS:
            values = table[sub_window_column(k, name)].to_numpy()
            empty = values == 0 if name == "impacts" else np.isnan(values.astype(np.float64))
            if (after & ~empty).any():
                return f"has {sub_window_column(k, name)} observed after a member's horizon"
    status = table["status"].astype(str)
    from ..reference.vocabulary import Status

    known = {s.value for s in Status}
    if not status.isin(known).all():
        return f"has a status outside {sorted(known)}"
    ok = (status == "ok").to_numpy()
    retired_time = table["retired_time"].to_numpy(dtype=np.float64)
    retired = np.isfinite(retired_time)
    if (retired & ~ok).any():
        return "has a member that both failed and retired at an onset"
    first_after = table["first_contact_time_after_burn_in"].to_numpy(dtype=np.float64)
    if (retired & ~(retired_time >= first_after)).any():  # NaN (no contact) fails too
        return "has a member retired before its first contact after the burn-in"
    for column in FINITE_WHEN_OK:  # a retired member's are missing: it did not run to T
        values = table[column].to_numpy(dtype=np.float64)
        if not np.isfinite(values[ok & ~retired]).all():
            return f"has a non-finite {column} in a member whose status is ok"
        if np.isfinite(values[retired]).any():
            return f"has a {column} for a member that retired at its onset (the rest of its run was not integrated)"
    for column in FRACTIONS + tuple(c for c in kinds if c.endswith("_share")):
        values = table[column].to_numpy(dtype=np.float64)
        values = values[np.isfinite(values)]
        if ((values < 0) | (values > 1)).any():
            return f"has {column} outside [0, 1]"
    for column in NON_NEGATIVE + tuple(c for c in kinds if c.endswith("_impacts")):
        values = table[column].to_numpy(dtype=np.float64)
        if (values[np.isfinite(values)] < 0).any():
            return f"has a negative {column}"
    for column in TIMES + tuple(c for c in kinds if c.endswith("_time") and c.startswith("sw")):
        values = table[column].to_numpy(dtype=np.float64)
        known = np.isfinite(values)
        outside = known & ((values < -TIME_SLACK) | (values > horizons + TIME_SLACK))
        if outside.any():
            return f"has {column} outside [0, t_end = {horizons[np.argmax(outside)]:g} s] (its member's horizon)"
    return None
