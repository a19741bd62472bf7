"""Shared fixtures: default parameters (Table 1/2) in air and mud."""

import pytest

from pipeline.model import load_params


@pytest.fixture(scope="session")
def air():
    return load_params()


@pytest.fixture(scope="session")
def mud():
    return load_params(medium="mud")
