"""Who a table row is about, in explicit columns: every analysis table that names a scenario also
gets its candidate, case, rotation speed, weight on bit, medium and the length of the window
its window probabilities count in, so that a notebook filters on ``rpm == 45`` instead of parsing
``"envelope/x/wob=20000/rpm=45"``.

:func:`scenario_identity` builds one row per scenario from the study alone (no results);
:func:`with_identity` adds the columns a table lacks, right after its ``scenario`` column.
"""

from __future__ import annotations

import math

import pandas as pd

from ..reference.data_dictionary import IDENTITY_COLUMNS, OWN_WINDOW_TABLES
from ..study.schema import ENVELOPE_GROUP

#: The scenario name of the Sobol design's rows (one per parameter sample, every point varies).
SENSITIVITY = "sensitivity"


def scenario_identity(study, base_params, window_s: float) -> pd.DataFrame:
    """One row per scenario of the study (and ``sensitivity`` when it has a Sobol design), indexed by
    its name: candidate, case, rpm (rev/min), weight_on_bit (N), medium and window_s (s)."""
    base = base_params.to_dict()
    rows = []
    for spec in study.expanded_scenarios():
        if spec.group == ENVELOPE_GROUP:
            case = ENVELOPE_GROUP
        elif spec.candidate and spec.name.startswith(spec.candidate + "/"):
            case = spec.name[len(spec.candidate) + 1:]
        else:
            case = spec.name
        rows.append({"scenario": spec.name, "candidate": spec.candidate, "case": case,
                     "rpm": float(spec.overrides.get("operation.rpm", base["operation.rpm"])),
                     "weight_on_bit": float(spec.overrides.get("operation.weight_on_bit",
                                                               base["operation.weight_on_bit"])),
                     "medium": spec.medium, "window_s": float(window_s)})
    if study.sensitivity is not None:
        varied = set(study.sensitivity.parameters)
        rows.append({"scenario": SENSITIVITY, "candidate": "", "case": SENSITIVITY,
                     "rpm": math.nan if "operation.rpm" in varied else float(base["operation.rpm"]),
                     "weight_on_bit": math.nan if "operation.weight_on_bit" in varied
                     else float(base["operation.weight_on_bit"]),
                     "medium": study.sensitivity.medium, "window_s": float(window_s)})
    frame = pd.DataFrame(rows, columns=["scenario", *IDENTITY_COLUMNS])
    return frame.drop_duplicates("scenario").set_index("scenario")


def _keys(table: pd.DataFrame, known: pd.Index) -> pd.Series:
    """The scenario each row is about. A comparison names its case in ``scenario`` beside its
    ``candidate``: then the scenario is ``candidate/case``."""
    names = table["scenario"].astype(str)
    if "candidate" in table and not names.isin(known).any():
        return table["candidate"].astype(str) + "/" + names
    return names


def with_identity(name: str, table: pd.DataFrame, identity: pd.DataFrame) -> pd.DataFrame:
    """``table`` with the identity columns it lacks inserted after ``scenario`` (unknown scenarios
    get ``""`` and NaN); a table without a ``scenario`` column is returned as it is."""
    if "scenario" not in table.columns:
        return table
    wanted = [c for c in IDENTITY_COLUMNS if c not in table.columns
              and not (c == "window_s" and name in OWN_WINDOW_TABLES)]
    if not wanted:
        return table
    keys = _keys(table, identity.index)
    out = table.copy()
    position = list(out.columns).index("scenario") + 1
    for column in wanted:
        values = keys.map(identity[column])
        if pd.api.types.is_numeric_dtype(identity[column]):
            values = values.astype(float)
        else:
            values = values.fillna("").astype(str)
        out.insert(position, column, values.to_numpy())
        position += 1
    return out
