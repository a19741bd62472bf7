"""What a review decides, as two tidy tables the report's first screen shows and a notebook
queries in one line.

- :func:`designs_table`: what was studied, one row per candidate and medium, every BHA key in
  SI (the baseline BHA, each candidate's overrides on it, each medium's preset on both).
- :func:`verdict_table`: one row per candidate, case and rate event: the rate per hour of
  drilling with its interval, the ratio to the baseline's with its interval, the verdict and
  P(event within the exposure). Every number is copied from ``rates`` and ``rate_comparison``
  (:mod:`pipeline.analysis.rates.tables`), so the first screen and the rate section show one number per
  quantity.

Pure functions of the study, its base BHA and the other analysis tables.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..model.params import MEDIUM_PRESETS, with_overrides
from ..study.schema import ENVELOPE_GROUP

#: The columns of ``designs`` that describe a row; the BHA keys (``collar.length``, ...) follow.
DESIGN_IDENTITY = ("candidate", "medium", "role")

VERDICT_COLUMNS = ["candidate", "case", "rpm", "weight_on_bit", "medium", "event", "exposure",
                   "rate_per_hour", "rate_low", "rate_high", "ratio", "ratio_low", "ratio_high", "verdict",
                   "p_exposure", "p_exposure_low", "p_exposure_high", "members", "events", "note"]

#: The verdict of the baseline's own rows (it is what the others are compared with).
BASELINE = "baseline"


def study_media(study) -> list[str]:
    """The media the study's scenarios (and its envelope) run in, in first-use order."""
    media = [spec.medium for spec in study.expanded_scenarios()]
    if study.envelope is not None:
        media.append(study.envelope.medium)
    return list(dict.fromkeys(media)) or ["air"]


def designs_table(study, base_params) -> pd.DataFrame:
    """One row per candidate (``""`` without candidates) and medium: the BHA the simulations used,
    every key in SI. ``role`` is ``baseline``, ``candidate`` or ``design`` (a study without
    candidates)."""
    overrides = study.candidate_overrides()
    baseline = study.candidates.baseline if study.candidates is not None else None
    rows = []
    for name, own in overrides.items():
        role = "design" if baseline is None else (BASELINE if name == baseline else "candidate")
        for medium in study_media(study):
            params = with_overrides(base_params, {**MEDIUM_PRESETS[medium], **own},
                                    source=f"candidate {name}" if name else "study BHA")
            rows.append({"candidate": name, "medium": medium, "role": role, **params.to_dict()})
    return pd.DataFrame(rows)


def verdict_table(rates: pd.DataFrame, comparison: pd.DataFrame | None, baseline: str) -> pd.DataFrame:
    """The decision of a review: every candidate and case (not the envelope's lattice points), each
    rate event, with the ratio to the baseline's rate and its verdict (``baseline`` on the
    baseline's own rows, ``unknown`` where a rate is not stationary)."""
    cases = rates[rates["case"] != ENVELOPE_GROUP]
    cases = cases[cases["event"].isin(comparison["event"].unique() if comparison is not None else ["contact"])]
    compared = {} if comparison is None else {
        (r.candidate, r.case, r.event): r for r in comparison.itertuples()}
    rows = []
    for r in cases.itertuples():
        row = {"candidate": r.candidate, "case": r.case, "rpm": r.rpm, "weight_on_bit": r.weight_on_bit,
               "medium": r.medium, "event": r.event, "exposure": r.exposure,
               "rate_per_hour": r.rate_per_hour, "rate_low": r.ci_low, "rate_high": r.ci_high,
               "ratio": float("nan"), "ratio_low": float("nan"), "ratio_high": float("nan"),
               "verdict": BASELINE if r.candidate == baseline else "unknown",
               "p_exposure": r.p_exposure, "p_exposure_low": r.p_exposure_low, "p_exposure_high": r.p_exposure_high,
               "members": r.members, "events": r.events, "note": r.note}
        other = compared.get((r.candidate, r.case, r.event))
        if other is not None:
            # the comparison's note, or the rate's; and how the rate's horizon came about, when it did
            path = r.note[r.note.find("settled at "):] if "settled at " in str(r.note) else ""
            note = other.note or r.note
            row.update(ratio=other.ratio, ratio_low=other.ci_low, ratio_high=other.ci_high, verdict=other.verdict,
                       note=note if path in note else f"{note}; {path}")
        rows.append(row)
    return pd.DataFrame(rows, columns=VERDICT_COLUMNS)


#: What makes a member the worst of its design: the largest peak wall force, and the longest
#: time on the wall, both after the burn-in (the start-up transient is not the design's).
WORST_CRITERIA = {"peak_contact_force_after_burn_in": "largest peak contact force (N)",
                  "contact_time_fraction_after_burn_in": "longest share of time on the wall"}

WORST_COLUMNS = ["candidate", "scenario", "criterion", "realization", "value", "replicate", "seed", "command"]


def worst_members(results: pd.DataFrame, study_file: str) -> pd.DataFrame:
    """Per candidate (per scenario in a study without candidates), the ok case member that is worst by
    each of :data:`WORST_CRITERIA`, with the command that replays it exactly (``bha trajectory
    --study ... --realization N``). A design with no contact at all has no worst member."""
    members = results[(results["kind"].astype(str) == "scenario") & (results["status"].astype(str) == "ok")]
    members = members.sort_values("realization", kind="stable")
    key = "candidate" if (members["candidate"].astype(str) != "").any() else "scenario"
    rows = []
    for _, group in members.groupby(key, sort=False, observed=True):
        for column in WORST_CRITERIA:
            if column not in group or not (group[column].astype(float) > 0).any():
                continue
            worst = group.iloc[int(np.nanargmax(group[column].to_numpy(dtype=float)))]  # the first of ties
            rows.append({"candidate": str(worst["candidate"]), "scenario": str(worst["scenario"]), "criterion": column,
                         "realization": int(worst["realization"]), "value": float(worst[column]),
                         "replicate": int(worst["replicate"]), "seed": int(worst["seed"]),
                         "command": f"bha trajectory --study {study_file} --realization {int(worst['realization'])}"})
    frame = pd.DataFrame(rows, columns=WORST_COLUMNS)
    frame["seed"] = frame["seed"].astype(np.uint64)  # a realization seed is 64 bits unsigned
    return frame
