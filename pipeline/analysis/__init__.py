"""Analysis of the per-realization results: pure functions from DataFrames to DataFrames.

- :mod:`.probabilities`: event probabilities with Wilson intervals (the study's one probability
  table), quantiles, failure counts, the first-contact-time curve (Kaplan-Meier).
- :mod:`.sobol`: Sobol indices of the stochastic simulator from replicate means, with the
  aleatory share E[Var(Y | X)] / Var(Y) (Hart, Alexanderian and Gremaud 2017).
- :mod:`.convergence`: interval widths against sample size, and whether a size meets a target.
- :mod:`.summary`: per-scenario quantiles of generated scenarios and the scenario view that lays
  the probability table beside them.
- :mod:`.rates`: onset rates per hour, their stationarity and the settled rule of the rate members.
- :mod:`.review`: a design review's paired comparisons, precision sampling and verdicts.
- :mod:`.envelope`: the operating envelope: its lattice search, severity curve, edges and bands.
- :mod:`.reproduction`: the paper's studies (critical values, the verdicts of its claims).
- :mod:`.audit`: the time-step audit; :mod:`.rare_events`: subset-simulation estimates.
- :mod:`.conclusions`, :mod:`.verdicts`, :mod:`.identity`: the sentences a report leads with,
  the verdict words, and which study and runs a table came from.
- :mod:`.study_tables`: every table of a study, the analyze stage's whole computation.

Nothing here reads or writes files, starts dask or plots. Failed members are counted in every
table; which of them a probability counts is :func:`.probabilities.event_outcomes`' rule.
"""

from .convergence import default_sizes, meets_target, probability_convergence, sobol_convergence
from .probabilities import (
    EVENTS,
    event_outcomes,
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
    "event_outcomes",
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
