"""The study configuration (``configs/study.yaml``): schema, validation and where outputs go.

A study names its scenarios (parameter points with M random-collision realizations each) and,
optionally, a Sobol sensitivity design (uncertain parameters with distributions, N base points,
each replicated R times). It fixes the horizon, step and burn-in of every realization, how the
simulation is chunked and scheduled, and what the analysis reports. One seed drives everything.

Errors are :class:`~pipeline.model.params.ConfigError`: one message with the file, the key and
the rule, raised before anything runs. The schema is :mod:`.schema`, loading and the rules that
need the whole study :mod:`.load`.
"""

from .load import check_analysis_window, load_study, slowest_rpm, study_as_dict
from .schema import (
    AUDIT_GROUP,
    NOT_SWEPT,
    SCHEDULER_WORDS,
    SOBOL_QUANTITIES,
    Analysis,
    Audit,
    Axis,
    Distribution,
    Execution,
    Grid,
    Scenario,
    Scenarios,
    ScenarioSpec,
    Sensitivity,
    Simulation,
    Study,
    Sweep,
    check_scheduler,
    confined_path,
    project_root,
)

__all__ = [
    "AUDIT_GROUP", "NOT_SWEPT", "SCHEDULER_WORDS", "SOBOL_QUANTITIES", "Analysis", "Audit", "Axis", "Distribution",
    "Execution", "Grid", "Scenario", "ScenarioSpec", "Scenarios", "Sensitivity", "Simulation", "Study", "Sweep",
    "check_analysis_window", "check_scheduler", "confined_path", "load_study", "project_root", "slowest_rpm",
    "study_as_dict",
]
