"""The physics: parameters (:mod:`.params`), the paper's polar equations (:mod:`.equations`),
the numba ensemble kernels (:mod:`.kernel`) and their readable wrapper (:mod:`.solver`).
Nothing here knows about files, dask or plots.

The parameters are imported at once; the equations and the solver (numpy, numba and pandas,
most of a second) only when a name of theirs is first used, so that ``bha --help`` and the
stages that never simulate do not pay for them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from .params import BhaParams, ConfigError, DerivedQuantities, config_keys, load_params, with_overrides

if TYPE_CHECKING:  # what the names below are (and what the import graph checks see)
    from .equations import equations_of_motion, generalized_forces
    from .solver import EnsembleResult, RunSettings, simulate_ensemble

#: the names this package gives from its modules that are imported on first use
_LAZY = {
    "equations_of_motion": ".equations",
    "generalized_forces": ".equations",
    "EnsembleResult": ".solver",
    "RunSettings": ".solver",
    "simulate_ensemble": ".solver",
}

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


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
