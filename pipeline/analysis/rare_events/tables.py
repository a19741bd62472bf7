"""The rare-event tables: each subset-simulation estimate, pooled over its independent repeats,
beside the plain Monte Carlo estimate of the same event in the same scenario, and how many plain
realizations the same precision needs.

Contract: :func:`rare_event_tables` takes the study, the results (the scenario rows) and the
verified subset-simulation files (``{scenario: [(levels, metadata) per repeat]}``, written by the
simulate stage) and returns ``rare_events`` (one row per scenario: the pooled estimate),
``rare_event_repeats`` (one row per repeat) and ``rare_event_levels`` (one row per level of each
repeat). The pooled estimate is the mean of the repeats and its uncertainty the wider of their
spread and the within-run c.o.v. (:func:`pool_repeats`). Each level is checked against the
scenario's plain members where they resolve it (:mod:`.level_check`); an estimate with a level
that disagrees is ``flagged``. Pure functions of tables.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

from ...model.params import MEDIUM_PRESETS, with_overrides
from ...study.schema import RARE_EVENT_MARGINS
from .level_check import MIN_PLAIN_EVENTS, check_levels, check_summary, lognormal_interval
from ..probabilities import event_outcomes, wilson_interval
from ...execution.subset import INTEGER_TOLERANCE, equivalent_monte_carlo_samples

RARE_EVENT_COLUMNS = ["scenario", "event", "method", "p0", "samples_per_level", "probability", "cov", "ci_low",
                      "ci_high", "within_cov", "repeat_cov", "repeat_spread", "cov_source", "repeats", "repeat_min",
                      "repeat_max", "target_cov", "meets_target", "levels", "evaluations", "evaluations_per_repeat",
                      "reached", "bias_note", "plain_successes", "plain_trials", "plain_probability", "plain_ci_low",
                      "plain_ci_high", "plain_needed_for_same_cov", "realizations_ratio", "ideal_realizations_ratio",
                      "levels_checked", "levels_disagreeing", "flagged", "check_note"]

RARE_REPEAT_COLUMNS = ["scenario", "repeat", "seed", "probability", "cov", "ci_low", "ci_high", "levels",
                       "evaluations", "reached", "levels_checked", "levels_disagreeing"]


def pool_repeats(probabilities, covs, confidence: float = 0.95) -> dict:
    """The estimate of R independent repeats of an unbiased estimator, and its uncertainty.

    The estimate is their mean p. Its c.o.v. comes two ways: from each repeat's own (within-run)
    c.o.v. delta_k, ``within_cov = sqrt(sum (delta_k p_k)^2) / (R p)``, and from the repeats'
    spread s (sample standard deviation), ``repeat_cov = s / (sqrt(R) p)``. The reported ``cov``
    is the larger, and the interval the wider of the two lognormal intervals: the within-run one
    with the normal quantile, the spread's with Student's t of R - 1 degrees of freedom (s is
    itself estimated from R values). ``repeat_spread = s / p`` is the c.o.v. of one repeat, to
    set beside the c.o.v. each repeat reported.

    Parameters
    ----------
    probabilities : (R,) the repeats' estimates, R >= 2.
    covs : (R,) their within-run c.o.v.
    confidence : the interval's level.

    Returns
    -------
    dict with ``probability, cov, ci_low, ci_high, within_cov, repeat_cov, repeat_spread,
    cov_source`` (``"repeats"`` or ``"within-run"``), ``repeats, repeat_min, repeat_max``.
    """
    p = np.asarray(probabilities, dtype=np.float64)
    delta = np.asarray(covs, dtype=np.float64)
    if p.ndim != 1 or p.shape != delta.shape or p.size < 2:
        raise ValueError("pool_repeats needs two or more repeats, each with its c.o.v.")
    R = p.size
    mean = float(p.mean())
    out = {"probability": mean, "repeats": int(R), "repeat_min": float(p.min()), "repeat_max": float(p.max())}
    if not mean > 0:
        return {**out, "cov": math.nan, "ci_low": 0.0 if mean == 0 else math.nan,
                "ci_high": 0.0 if mean == 0 else math.nan, "within_cov": math.nan, "repeat_cov": math.nan,
                "repeat_spread": math.nan, "cov_source": "within-run"}
    spread = float(p.std(ddof=1))
    within = float(math.sqrt(np.sum((delta * p) ** 2)) / (R * mean))
    between = spread / (math.sqrt(R) * mean)
    low_w, high_w = lognormal_interval(mean, within, confidence)
    t = stats.t.ppf(0.5 + confidence / 2, R - 1)
    if between > 0:
        width = math.exp(t * math.sqrt(math.log1p(between * between)))
        low_r, high_r = mean / width, mean * width
    else:
        low_r = high_r = mean
    lows, highs = [v for v in (low_w, low_r) if math.isfinite(v)], [v for v in (high_w, high_r) if math.isfinite(v)]
    return {**out, "cov": max(within, between) if math.isfinite(within) else between,
            "ci_low": min(lows), "ci_high": max(highs), "within_cov": within, "repeat_cov": between,
            "repeat_spread": spread / mean, "cov_source": "repeats" if not between <= within else "within-run"}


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
    (pipeline/execution/worker.py ``compute_margins``): a penetration failure has its (negative) margin at
    the failing state; a non-finite member has none (NaN)."""
    quantity = members[RARE_EVENT_MARGINS[event]].to_numpy(dtype=np.float64)
    margins = collar_clearance - quantity
    return np.where(members["status"].astype(str).to_numpy() == "non_finite", np.nan, margins)


def checkable_levels(thresholds, margins: np.ndarray) -> int:
    """How many of the thresholds (m) have at least MIN_PLAIN_EVENTS plain margins below them."""
    finite = margins[~np.isnan(margins)]
    below = (finite[None, :] <= np.asarray(thresholds, dtype=np.float64)[:, None]).sum(axis=1)
    return int((below >= MIN_PLAIN_EVENTS).sum())


def rare_event_tables(study, results: pd.DataFrame, estimates: dict, base_params=None) -> dict[str, pd.DataFrame]:
    """One row per rare-event scenario (the pooled repeats), one per repeat, and the levels of
    each repeat (see the module docstring); ``base_params`` (the study's BHA) gives each
    scenario's c_0 for the level check (without it, nothing is checked).

    The level check is Bonferroni-corrected over a scenario's checkable levels (of all its
    repeats): each at confidence 1 - (1 - c) / m, so that m looks at one plain sample do not
    flag a sound estimate by chance."""
    confidence = study.analysis.confidence
    rows, repeat_rows, levels = [], [], []
    for spec in study.expanded_scenarios():
        if spec.rare_event is None or spec.name not in estimates:
            continue
        repeats = estimates[spec.name]
        summaries = [meta["summary"] for _, meta in repeats]
        members = results[(results["kind"].astype(str) == "scenario") & (results["scenario"] == spec.name)]
        margins = None
        if base_params is not None:
            params = with_overrides(base_params, {**MEDIUM_PRESETS[spec.medium], **spec.overrides},
                                    source=f"scenario {spec.name}")
            margins = plain_margins(members, spec.rare_event.event, params.derived.collar_clearance)
            looks = sum(checkable_levels(frame["threshold"], margins) for frame, _ in repeats)
            level_confidence = 1.0 - (1.0 - confidence) / max(looks, 1)
        checked = disagreeing = 0
        notes = []
        for k, (frame, meta) in enumerate(repeats):
            level_frame = frame.copy()
            level_frame.insert(0, "repeat", k)
            level_frame.insert(0, "scenario", spec.name)
            done = bad = 0
            if margins is not None:
                check = check_levels(frame["threshold"], frame["probability"], frame["delta"], margins,
                                     level_confidence)
                for column in check.columns:
                    level_frame[column] = check[column].to_numpy()
                done, bad, note = check_summary(check)
                if bad:
                    notes.append(f"repeat {k}: {note}")
            checked, disagreeing = checked + done, disagreeing + bad
            levels.append(level_frame)
            summary = meta["summary"]
            repeat_rows.append({"scenario": spec.name, "repeat": k, "seed": str(summary.get("seed", "")),
                                "probability": summary["probability"], "cov": summary["cov"],
                                "ci_low": summary["ci_low"], "ci_high": summary["ci_high"],
                                "levels": summary["levels"], "evaluations": summary["evaluations"],
                                "reached": summary["reached"], "levels_checked": done, "levels_disagreeing": bad})
        if margins is None:
            check_note = "no BHA parameters: the levels are not checked"
        elif checked == 0:
            check_note = (f"no level of any repeat has {MIN_PLAIN_EVENTS} plain members below its threshold: "
                          "nothing to check against")
        elif disagreeing == 0:
            check_note = (f"all {checked} checkable levels of {len(repeats)} repeats agree with the plain sample "
                          f"(each at {level_confidence:.2%}, {confidence:.0%} over all {checked})")
        else:
            check_note = "; ".join(notes) + ": the estimate is flagged and kept out of the headline"
        pooled = pool_repeats([s["probability"] for s in summaries], [s["cov"] for s in summaries], confidence)
        counted, happened = event_outcomes(members, spec.rare_event.event)
        trials, successes = int(counted.sum()), int(happened.sum())
        low, high = wilson_interval(successes, trials, confidence)
        reached = all(bool(s["reached"]) for s in summaries)
        evaluations = int(sum(int(s["evaluations"]) for s in summaries))
        needed = equivalent_monte_carlo_samples(pooled["probability"], pooled["cov"])
        deepest = max(summaries, key=lambda s: s["levels"])
        rows.append({
            "scenario": spec.name, "event": spec.rare_event.event, "method": spec.rare_event.method,
            "p0": spec.rare_event.p0, "samples_per_level": spec.rare_event.samples_per_level,
            **{key: pooled[key] for key in ("probability", "cov", "ci_low", "ci_high", "within_cov", "repeat_cov",
                                            "repeat_spread", "cov_source", "repeats", "repeat_min", "repeat_max")},
            "target_cov": spec.rare_event.target_cov,
            "meets_target": bool(reached and pooled["cov"] <= spec.rare_event.target_cov),
            "levels": int(deepest["levels"]), "evaluations": evaluations,
            "evaluations_per_repeat": evaluations / len(summaries), "reached": reached,
            "bias_note": deepest["bias_note"], "plain_successes": successes,
            "plain_trials": trials, "plain_probability": successes / trials if trials else math.nan,
            "plain_ci_low": low, "plain_ci_high": high, "plain_needed_for_same_cov": needed,
            # only an estimate that reached the event compares with plain sampling (else: a bound)
            "realizations_ratio": needed / evaluations if evaluations and reached else math.nan,
            # the same ratio for subset simulation with independent conditional samples: the bound
            # that no tuning of the chains can pass (at the estimate's probability)
            "ideal_realizations_ratio": (ideal_realizations_ratio(pooled["probability"], spec.rare_event.p0)
                                         if reached else math.nan),
            "levels_checked": checked, "levels_disagreeing": disagreeing, "flagged": disagreeing > 0,
            "check_note": check_note})
    if not rows:
        return {}
    return {"rare_events": pd.DataFrame(rows, columns=RARE_EVENT_COLUMNS),
            "rare_event_repeats": pd.DataFrame(repeat_rows, columns=RARE_REPEAT_COLUMNS),
            "rare_event_levels": pd.concat(levels, ignore_index=True)}
