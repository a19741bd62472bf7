"""Analysis of the per-realization results: pure functions from DataFrames to DataFrames.

- :mod:`.probabilities`: event probabilities with Wilson intervals, quantiles of the continuous
  quantities, failure counts, the first-contact-time curve (Kaplan-Meier).
- :mod:`.sobol`: Sobol indices of the stochastic simulator from replicate means, with the
  aleatory share E[Var(Y | X)] / Var(Y) (Hart, Alexanderian and Gremaud 2017).
- :mod:`.convergence`: interval widths against sample size, and whether the study's size meets
  a target width.

Nothing here reads or writes files, starts dask or plots. Failed members (status != 'ok') are
excluded from every estimate and counted in every table.
"""

from .convergence import default_sizes, meets_target, probability_convergence, sobol_convergence
from .probabilities import (
    EVENTS,
    failure_counts,
    first_contact_curve,
    scenario_probabilities,
    scenario_quantiles,
    wilson_interval,
)
from .sobol import replicate_statistics, sobol_indices, sobol_table

__all__ = [
    "EVENTS",
    "default_sizes",
    "failure_counts",
    "first_contact_curve",
    "meets_target",
    "probability_convergence",
    "replicate_statistics",
    "scenario_probabilities",
    "scenario_quantiles",
    "sobol_convergence",
    "sobol_indices",
    "sobol_table",
    "wilson_interval",
]
