"""Helpers of the pipeline tests: a study's store, its results, their data columns."""

from __future__ import annotations

import pandas as pd

from pipeline.store import StudyStore
from pipeline.study import load_study

#: Result columns that say how a result was computed, not what it is.
BOOKKEEPING = ["design_hash"]


def store_of(study_file: str) -> StudyStore:
    return StudyStore(load_study(study_file), study_file)


def read_results(study_file: str) -> pd.DataFrame:
    """The complete, verified results of a study (the store refuses anything else)."""
    store = store_of(study_file)
    design, meta = store.read_design()
    return store.read_results(design, meta["design_hash"]).frame


def data_columns(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.drop(columns=BOOKKEEPING).sort_values("realization").reset_index(drop=True)


def quiet(*args, **kwargs) -> None:
    """A log function that drops the message."""
