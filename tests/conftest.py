"""Shared fixtures: default parameters (Table 1/2) in air and mud, and a scratch project."""

import shutil
from pathlib import Path

import pytest

from pipeline.model import load_params

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def air():
    return load_params()


@pytest.fixture(scope="session")
def mud():
    return load_params(medium="mud")


@pytest.fixture
def project(tmp_path, monkeypatch):
    """A scratch project (configs/ with the BHA file and the tiny study) as the current
    directory, so that stages write under tmp_path/data and tmp_path/reports."""
    (tmp_path / "configs").mkdir()
    shutil.copy(REPO / "configs" / "bha.yaml", tmp_path / "configs" / "bha.yaml")
    shutil.copy(REPO / "tests" / "data" / "study-tiny.yaml", tmp_path / "configs" / "study-tiny.yaml")
    monkeypatch.chdir(tmp_path)
    return tmp_path
