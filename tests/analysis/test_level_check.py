"""Subset-simulation levels against a plain sample: on a constructed limit
state with two separated failure modes, where subset simulation is known to go wrong (its chains
settle in the mode whose margins are small and miss the steep one that holds most of the
probability), the check flags the estimates that miss the truth and no other, and on one mode it
flags nothing; a constructed level 4x too high (the f = 0.2 Hz case) disagrees; too few plain
members leave a level unchecked."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm

from pipeline.analysis.rare_events.level_check import MIN_PLAIN_EVENTS, check_levels, check_summary, lognormal_interval
from pipeline.execution.subset import subset_simulation

SEEDS = range(10)
PLAIN = 20_000  # plain members: about 28 below the two-mode event, enough to check the last level


def two_modes(z):
    """A steep mode (P = Phi(-3) = 1.35e-3) and a flat one (P = Phi(-4) = 3.2e-5) whose margins
    are 100 times smaller, so the intermediate levels fill with the flat mode's samples."""
    return np.minimum(10.0 * (3.0 - z[:, 0]), 0.1 * (4.0 - z[:, 1]))


def one_mode(z):
    return 3.0 - z[:, 0]


TRUTH = {two_modes: 1.0 - (1.0 - norm.sf(3.0)) * (1.0 - norm.sf(4.0)), one_mode: norm.sf(3.0)}


def _runs(limit_state):
    plain = limit_state(np.random.default_rng(20241220).standard_normal((PLAIN, 2)))
    out = []
    for seed in SEEDS:
        result = subset_simulation(limit_state, 2, samples_per_level=1000, p0=0.1, seed=seed)
        levels = result.levels
        check = check_levels([level.threshold for level in levels],
                             np.cumprod([level.conditional_probability for level in levels]),
                             [level.delta for level in levels], plain)
        out.append((result, check, check_summary(check)))
    return out


def test_the_check_flags_the_two_mode_estimates_that_miss_and_no_other():
    truth = TRUTH[two_modes]
    runs = _runs(two_modes)
    missed = [r.ci_low > truth or r.ci_high < truth for r, _, _ in runs]
    flagged = [summary[1] > 0 for _, _, summary in runs]
    assert sum(missed) >= 4, "the constructed case must make subset simulation go wrong"
    assert all(m for m, f in zip(missed, flagged) if f), "a flag on an estimate whose interval holds the truth"
    assert sum(flagged) >= 3, (missed, flagged)
    # the repeats would show it too: the spread of ln P over seeds is several times the
    # within-run s = sqrt(ln(1 + cov^2)) the estimator reports
    logs = np.log([r.probability for r, _, _ in runs])
    within = np.mean([math.sqrt(math.log1p(r.cov ** 2)) for r, _, _ in runs])
    assert logs.std(ddof=1) > 2.5 * within


def test_on_one_mode_nothing_is_flagged():
    for _result, _check, (checked, disagreeing, note) in _runs(one_mode):
        assert checked >= 2 and disagreeing == 0, note


def test_a_level_four_times_too_high_disagrees_and_exact_levels_agree():
    """Margins uniform on [0, 1]: P(margin <= b) = b exactly. Levels at b = 0.1 and 0.01 with their
    exact probabilities agree; the same levels with the last one 4x high (0.04 at b = 0.01, as the
    f = 0.2 Hz estimate sat over brute force) disagree, with 100,000 plain members."""
    margins = np.random.default_rng(7).random(100_000)
    exact = check_levels([0.1, 0.01], [0.1, 0.01], [0.09, 0.12], margins)
    assert exact["checkable"].all() and exact["agrees"].all()
    high = check_levels([0.1, 0.01], [0.1, 0.04], [0.09, 0.12], margins)
    assert list(high["agrees"]) == [True, False]
    checked, disagreeing, note = check_summary(high)
    assert (checked, disagreeing) == (2, 1) and note.startswith("level 1 disagrees")


def test_a_level_the_plain_sample_cannot_see_is_not_checked():
    margins = np.r_[np.full(MIN_PLAIN_EVENTS - 1, -1.0), np.ones(1000)]  # 9 members below 0
    check = check_levels([1.0, 0.0], [1.0, 0.009], [0.0, 0.2], margins)
    assert list(check["checkable"]) == [True, False] and check["agrees"].iloc[1] is None
    assert check["plain_below"].tolist() == [1000 + MIN_PLAIN_EVENTS - 1, MIN_PLAIN_EVENTS - 1]
    with pytest.raises(ValueError, match="one length"):
        check_levels([0.1], [0.1, 0.01], [0.1], margins)


def test_nan_margins_are_left_out_and_the_interval_is_the_estimators():
    check = check_levels([0.5], [0.5], [0.0], [0.1, np.nan, 0.9])
    assert check["plain_trials"].iloc[0] == 2 and check["plain_below"].iloc[0] == 1
    low, high = lognormal_interval(4.23e-3, 0.178616, 0.95)  # the ds-309 row of the shipped study
    assert (low, high) == pytest.approx((2.988781e-3, 5.986688e-3), rel=1e-5)
