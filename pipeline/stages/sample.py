"""The sample stage: study file -> ``data/<name>/design.parquet``, one row per realization.

The design fixes everything random about the study (each realization's seed, the Sobol
sample's parameter values), so every later stage is a deterministic function of it. It records
the study hash (sampling-relevant keys and the BHA file's bytes) that later stages compare with
the study file, and the design hash that every part of the results carries.
"""

from __future__ import annotations

import pandas as pd

from ..model.params import load_params
from ..study.load import check_design_memory
from ..study.sampling import build_design
from ..store import StudyStore


def run_sample(study, study_file, log=print) -> tuple[StudyStore, pd.DataFrame]:
    """Draw and write the study's design; returns the store and the design."""
    check_design_memory(study, study_file)
    store = StudyStore(study, study_file)
    with store.lock("bha sample", log=log):
        base = load_params(study.bha_path)
        design = build_design(study, base, source=store.layout.study_file)
        store.design.write(design, base.to_dict())
    return store, design
