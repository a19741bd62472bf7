"""The time-step audit: how the reported quantities move when dt is halved, with common random
numbers (every dt of a case sees the same collision sequences, so a change is the
discretization's, not sampling noise), and whether they have converged.

Contract: :func:`timestep_audit` takes the scenario view (its ``time_step_audit`` rows) and
returns a long table, one row per case, law, dt and quantity. A pure function of a table.
"""

from __future__ import annotations

import math

import pandas as pd

from ..reference.paper import Role
from .probabilities import require_columns

AUDIT_COLUMNS = ["case", "law", "medium", "stepping", "dt", "quantity", "value", "change", "converged"]

#: Quantities of the time-step audit: view column -> kind ('probability' or 'median').
AUDIT_QUANTITIES = {
    "p_contact_after_burn_in": "probability",
    "p_contact": "probability",
    "p_backward_whirl": "probability",
    "p_backward_whirl_in_contact": "probability",
    "r_max_q50": "median",
    "v_max_q50": "median",
    "mean_whirl_speed_q50": "median",
}

#: A probability has converged when it moves by at most this or its interval's half-width.
PROBABILITY_TOLERANCE = 0.02

#: A median has converged when it moves by at most this fraction of the finest step's value.
MEDIAN_TOLERANCE = 0.01


def timestep_audit(view: pd.DataFrame) -> pd.DataFrame:
    """How the reported quantities change with the time step (group 'audit').

    Scenarios sharing a ``seed_name`` use the same collision sequences (common random numbers),
    so the difference between time steps is the discretization's, not sampling noise.

    Parameters
    ----------
    view : the scenario view; its rows with role ``time_step_audit`` are used (columns ``law,
        medium, dt, seed_name`` and the :data:`AUDIT_QUANTITIES` with the probabilities' bounds).

    Returns
    -------
    Long DataFrame with columns ``case`` (the seed_name), ``law, medium, stepping`` (fixed rows
    first), ``dt`` (s, descending within a case and stepping), ``quantity`` (a summary column: ``p_contact_after_burn_in, p_contact,
    p_backward_whirl, p_backward_whirl_in_contact, r_max_q50`` (m), ``v_max_q50`` (m/s),
    ``mean_whirl_speed_q50`` (rad/s)), ``value``, ``change`` (value minus the value at the finest
    fixed dt of the case: adaptive stepping is judged against fixed stepping) and ``converged``: for a probability ``|change| <= max(0.02, half-width of its
    Wilson interval at this dt)``, for a median ``|change| <= 1 %`` of the finest value (exactly 0
    when that is 0); False when a value is NaN. The finest dt is converged by definition unless NaN.
    """
    require_columns(view, ["role", "law", "medium", "dt", "seed_name", *AUDIT_QUANTITIES], "timestep_audit")
    audit = view[view["role"].astype(str) == str(Role.TIME_STEP_AUDIT)]
    if "stepping" not in audit.columns:  # an analysis from before adaptive stepping: all fixed
        audit = audit.assign(stepping="fixed")
    rows = []
    keys = [audit["seed_name"].astype(str), audit["law"].astype(str), audit["medium"].astype(str)]
    for (case, law, medium), rows_case in audit.groupby(keys, sort=False):
        fixed_first = (rows_case["stepping"].astype(str) != "fixed").astype(int)
        rows_case = rows_case.assign(_order=fixed_first).sort_values(["_order", "dt"], ascending=[True, False],
                                                                     kind="stable")
        fixed = rows_case[rows_case["stepping"].astype(str) == "fixed"]
        finest = (fixed if len(fixed) else rows_case).sort_values("dt", kind="stable").iloc[0]
        for _, row in rows_case.iterrows():
            for quantity, kind in AUDIT_QUANTITIES.items():
                value = float(row[quantity])
                reference = float(finest[quantity])
                change = value - reference
                if not (math.isfinite(value) and math.isfinite(reference)):
                    converged = False
                elif kind == "probability":
                    half_width = (float(row[f"{quantity}_high"]) - float(row[f"{quantity}_low"])) / 2.0
                    converged = abs(change) <= max(PROBABILITY_TOLERANCE,
                                                   half_width if math.isfinite(half_width) else 0.0) + 1e-12
                else:
                    tolerance = MEDIAN_TOLERANCE * abs(reference) * (1 + 1e-12)
                    converged = (change == 0.0) if reference == 0.0 else abs(change) <= tolerance
                rows.append({"case": case, "law": law, "medium": medium, "stepping": str(row["stepping"]),
                             "dt": float(row["dt"]), "quantity": quantity,
                             "value": value, "change": change, "converged": bool(converged)})
    return pd.DataFrame(rows, columns=AUDIT_COLUMNS)
