"""Fixtures the store's tests share: two runs of the tiny study built once per session, the
long study (3 s from the start, read-only) and the first half (2 s, its end states kept), which
each test of a continuation continues on a private copy (:mod:`tests.store.test_continuation_study`)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from tests.helpers import copy_project
from tests.store.test_continuation_study import _built, _results, _states


@pytest.fixture(scope="session")
def long_study(tmp_path_factory) -> Path:
    """The tiny study run to 3 s from the start (12 sub-windows of 0.25 s), no end states kept
    (read-only)."""
    return _built(tmp_path_factory, "continuation-long-3s", t_end=3.0, sub_windows=12, keep=False)


@pytest.fixture(scope="session")
def reference(long_study) -> pd.DataFrame:
    assert _states(long_study) == []  # keep_end_states: false keeps none
    return _results(long_study)


@pytest.fixture
def first_half(tmp_path_factory, tmp_path, monkeypatch) -> Path:
    """A private copy of the tiny study run to 2 s (8 sub-windows) with its end states kept, as
    the current directory."""
    built = _built(tmp_path_factory, "continuation-first-half-2s", t_end=2.0, sub_windows=8)
    copy_project(built, tmp_path)
    monkeypatch.chdir(tmp_path)
    return tmp_path
