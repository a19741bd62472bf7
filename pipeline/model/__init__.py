"""The physics: parameters (:mod:`.params`), the paper's polar equations (:mod:`.equations`),
the numba ensemble kernel (:mod:`.kernel`) and its readable wrapper (:mod:`.solver`).
Nothing here knows about files, dask or plots."""

from .equations import equations_of_motion, generalized_forces
from .params import (
    BhaParams,
    ConfigError,
    DerivedQuantities,
    config_keys,
    load_params,
    with_overrides,
)
from .solver import EnsembleResult, RunSettings, simulate_ensemble

__all__ = [
    "BhaParams",
    "ConfigError",
    "DerivedQuantities",
    "EnsembleResult",
    "RunSettings",
    "config_keys",
    "equations_of_motion",
    "generalized_forces",
    "load_params",
    "simulate_ensemble",
    "with_overrides",
]
