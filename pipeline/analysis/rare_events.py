"""The rare-event table: each subset-simulation estimate beside the plain Monte Carlo estimate of
the same event in the same scenario, and how many plain realizations the same precision needs.

Contract: :func:`rare_event_tables` takes the study, the results (the scenario rows) and the
verified subset-simulation files (``{scenario: (levels, metadata)}``, written by the simulate
stage) and returns ``rare_events`` (one row per scenario) and ``rare_event_levels`` (one row
per level). Each level is checked against the scenario's plain members where they resolve it
(:mod:`.level_check`); an estimate with a level that disagrees is ``flagged``. Pure functions
of tables.
"""

from __future__ import annotations

import math

import pandas as pd

import numpy as np

from ..model.params import MEDIUM_PRESETS, with_overrides
from ..study.schema import RARE_EVENT_MARGINS
from .level_check import check_levels, check_summary
from .probabilities import event_outcomes, wilson_interval
from .subset import INTEGER_TOLERANCE, equivalent_monte_carlo_samples

RARE_EVENT_COLUMNS = ["scenario", "event", "method", "p0", "samples_per_level", "probability", "cov", "ci_low",
                      "ci_high", "levels", "evaluations", "reached", "bias_note", "plain_successes", "plain_trials",
                      "plain_probability", "plain_ci_low", "plain_ci_high", "plain_needed_for_same_cov",
                      "realizations_ratio", "ideal_realizations_ratio", "levels_checked", "levels_disagreeing",
                      "flagged", "check_note"]


def ideal_realizations_ratio(probability: float, p0: float) -> float:
    """The most subset simulation can save over plain Monte Carlo at equal c.o.v.: the ratio of
    plain realizations to subset evaluations when every level's samples are independent draws
    from the conditional distribution and its threshold the exact p0-quantile (gamma_j = 0).

    With k - 1 intermediate levels (k = ceil(ln P / ln p0)) and a last level of probability
    P_k = P / p0**(k - 1) in [p0, 1): N delta^2 = (k - 1)(1 - p0)/p0 + (1 - P_k)/P_k, the cost is
    N (1 + (k - 1)(1 - p0)) evaluations (the seeds are reused), and plain sampling needs
    (1 - P) / (P delta^2). Markov chains (gamma_j > 0) can only do worse. At P = 1e-3 it is 13.2
    for p0 = 0.1 and 18.2 for p0 = 0.5; as p0 -> 1 it tends to (1 - P) / (P (-ln P)(1 - ln P)),
    18.3 at 1e-3 and 106 at 1e-4.

    Parameters
    ----------
    probability : the failure probability P, in (0, 1).
    p0 : the level probability, in (0, 1).

    Returns
    -------
    float
        The ratio (NaN unless both lie in (0, 1)).
    """
    if not (0.0 < probability < 1.0 and 0.0 < p0 < 1.0):
        return math.nan
    k = max(1, math.ceil(math.log(probability) / math.log(p0) - INTEGER_TOLERANCE))
    last = probability / p0 ** (k - 1)
    variance_times_n = (k - 1) * (1.0 - p0) / p0 + (1.0 - last) / last
    cost_over_n = 1.0 + (k - 1) * (1.0 - p0)
    return (1.0 - probability) / (probability * variance_times_n * cost_over_n)


def plain_margins(members: pd.DataFrame, event: str, collar_clearance: float) -> np.ndarray:
    """The margins c_0 - r (m) of a scenario's plain members, as subset simulation defines them
    (pipeline/worker.py ``compute_margins``): a penetration failure has its (negative) margin at
    the failing state; a non-finite member has none (NaN)."""
    quantity = members[RARE_EVENT_MARGINS[event]].to_numpy(dtype=np.float64)
    margins = collar_clearance - quantity
    return np.where(members["status"].astype(str).to_numpy() == "non_finite", np.nan, margins)


def rare_event_tables(study, results: pd.DataFrame, estimates: dict, base_params=None) -> dict[str, pd.DataFrame]:
    """One row per rare-event scenario, and the levels of each (see the module docstring);
    ``base_params`` (the study's BHA) gives each scenario's c_0 for the level check (without it,
    nothing is checked)."""
    confidence = study.analysis.confidence
    rows, levels = [], []
    for spec in study.expanded_scenarios():
        if spec.rare_event is None or spec.name not in estimates:
            continue
        frame, meta = estimates[spec.name]
        summary = meta["summary"]
        members = results[(results["kind"].astype(str) == "scenario") & (results["scenario"] == spec.name)]
        level_frame = frame.copy()
        level_frame.insert(0, "scenario", spec.name)
        checked = disagreeing = 0
        note = "no BHA parameters: the levels are not checked"
        if base_params is not None:
            params = with_overrides(base_params, {**MEDIUM_PRESETS[spec.medium], **spec.overrides},
                                    source=f"scenario {spec.name}")
            margins = plain_margins(members, spec.rare_event.event, params.derived.collar_clearance)
            check = check_levels(frame["threshold"], frame["probability"], frame["delta"], margins, confidence)
            for column in check.columns:
                level_frame[column] = check[column].to_numpy()
            checked, disagreeing, note = check_summary(check)
        levels.append(level_frame)
        counted, happened = event_outcomes(members, spec.rare_event.event)
        trials, successes = int(counted.sum()), int(happened.sum())
        low, high = wilson_interval(successes, trials, confidence)
        needed = equivalent_monte_carlo_samples(summary["probability"], summary["cov"])
        rows.append({
            "scenario": spec.name, "event": spec.rare_event.event, "method": spec.rare_event.method,
            "p0": spec.rare_event.p0, "samples_per_level": spec.rare_event.samples_per_level,
            "probability": summary["probability"], "cov": summary["cov"], "ci_low": summary["ci_low"],
            "ci_high": summary["ci_high"], "levels": summary["levels"], "evaluations": summary["evaluations"],
            "reached": summary["reached"], "bias_note": summary["bias_note"], "plain_successes": successes,
            "plain_trials": trials, "plain_probability": successes / trials if trials else math.nan,
            "plain_ci_low": low, "plain_ci_high": high, "plain_needed_for_same_cov": needed,
            # only an estimate that reached the event compares with plain sampling (else: a bound)
            "realizations_ratio": (needed / summary["evaluations"] if summary["evaluations"] and summary["reached"]
                                   else math.nan),
            # the same ratio for subset simulation with independent conditional samples: the bound
            # that no tuning of the chains can pass (at the estimate's probability)
            "ideal_realizations_ratio": (ideal_realizations_ratio(summary["probability"], spec.rare_event.p0)
                                         if summary["reached"] else math.nan),
            "levels_checked": checked, "levels_disagreeing": disagreeing, "flagged": disagreeing > 0,
            "check_note": note})
    if not rows:
        return {}
    return {"rare_events": pd.DataFrame(rows, columns=RARE_EVENT_COLUMNS),
            "rare_event_levels": pd.concat(levels, ignore_index=True)}
