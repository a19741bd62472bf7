"""The settled rule (pipeline.analysis.rates.settled) and the case rule built on it
(pipeline.analysis.rates.precision.settled_precision), on constructed onsets.

What these protect: the rate is the onsets over member-hours at risk in the late half [T/2, T],
counted here independently from the onset times; the check compares the late half with the
quarter before by the exact conditional test and refuses a hazard that doubled; a rate whose
members mostly touch before T/2 is read at a shorter horizon, and a later one where the shorter
one has not settled; a rate that reads "not settled" gets more members first, then a longer
horizon, and stays "not settled" only at the longest; bad inputs are refused.
"""

import math

import numpy as np
import pytest
from scipy import stats

from benchmarks.rate_power import first_matrix, onset_times
from pipeline.analysis.rates.precision import settled_precision
from pipeline.analysis.rates.settled import (
    GIVE_UP,
    LONGER_HORIZON,
    MORE_MEMBERS,
    disagreement_p_value,
    longest_view,
    next_step,
    settled_rate,
)

HOUR = 3600.0


def bounds(horizon: float, length: float = 100.0) -> np.ndarray:
    return np.arange(0.0, horizon + length / 2, length)


def test_the_rate_is_the_late_halfs_onsets_over_its_time_at_risk():
    rng = np.random.default_rng(3)
    onset = onset_times(rng, 400, 1600.0, lambda t: np.full_like(t, 2.0))
    b = bounds(1600.0)
    got = settled_rate(first_matrix(onset, b), np.full(400, 1600.0), b)
    # by hand: members free at 800 s, their onsets in [800, 1600] and their time at risk there
    free = ~(onset < 800.0)
    events = int(((onset >= 800.0) & (onset <= 1600.0))[free].sum())
    hours = float(np.clip(np.where(np.isfinite(onset[free]), onset[free], 1600.0), 800.0, 1600.0).sum() - 800.0 * free.sum()) / HOUR
    assert got.members == int(free.sum()) and got.events == events
    assert got.exposure_hours == pytest.approx(hours, rel=1e-12)
    assert got.rate_per_hour == pytest.approx(events / hours, rel=1e-12)
    low = stats.chi2.ppf(0.025, 2 * events) / (2 * hours)
    high = stats.chi2.ppf(0.975, 2 * events + 2) / (2 * hours)
    assert (got.ci_low, got.ci_high) == pytest.approx((low, high), rel=1e-12)
    assert got.burn_in_s == 800.0 and got.check_from_s == 400.0 and got.settled


def test_the_check_refuses_a_hazard_that_doubles_and_keeps_its_level_on_a_constant_one():
    b = bounds(1600.0)
    rising = [settled_rate(first_matrix(onset_times(np.random.default_rng(s), 600, 1600.0,
                                                    lambda t: np.where(t < 800, 1.0, 2.0)), b),
                           np.full(600, 1600.0), b) for s in range(40)]
    assert sum(not r.settled for r in rising) >= 30  # refused: the late half holds twice the rate
    constant = [settled_rate(first_matrix(onset_times(np.random.default_rng(s), 600, 1600.0,
                                                      lambda t: np.full_like(t, 1.5)), b), np.full(600, 1600.0), b)
                for s in range(400)]
    alarms = sum(not r.settled for r in constant)
    assert alarms <= 30, alarms  # 5 % of 400 is 20; P(Binomial(400, 0.05) > 30) < 1 %


def test_the_disagreement_test_is_the_conditional_binomial_one():
    # 10 onsets in 1 h against 10 in 2 h: under equal rates the first holds 1/3 of 20
    assert disagreement_p_value(10, 1.0, 10, 2.0) == pytest.approx(stats.binomtest(10, 20, 1 / 3).pvalue)
    assert disagreement_p_value(5, 1.0, 10, 2.0) == pytest.approx(1.0)
    assert disagreement_p_value(0, 1.0, 0, 2.0) == 1.0 and disagreement_p_value(3, 0.0, 4, 1.0) == 1.0


def test_the_rule_needs_quarter_boundaries():
    with pytest.raises(ValueError, match="multiple of 4 sub-windows"):
        settled_rate(np.full((3, 6), np.nan), np.full(3, 600.0), bounds(600.0))


def test_a_rate_whose_members_touch_early_is_read_at_a_shorter_horizon():
    levels = (400.0, 800.0, 1600.0)
    onset = onset_times(np.random.default_rng(5), 256, 1600.0, lambda t: np.full_like(t, 20.0))

    def read(v):
        b = bounds(levels[v])
        return settled_rate(first_matrix(onset, b), np.full(256, levels[v]), b)

    level, got = longest_view(read, 2, 256)
    assert level < 2 and got.t_end_s == levels[level]  # at 20/h a quarter are left by 800 s
    assert got.exposure_hours >= 0.5 * max(read(v).exposure_hours for v in range(3))
    slow = onset_times(np.random.default_rng(5), 256, 1600.0, lambda t: np.full_like(t, 0.2))

    def read_slow(v):
        b = bounds(levels[v])
        return settled_rate(first_matrix(slow, b), np.full(256, levels[v]), b)

    assert longest_view(read_slow, 2, 256)[0] == 2  # nobody touches early: the longest is read
    assert longest_view(lambda v: None, 2, 256) == (2, None)


def test_the_path_is_more_members_then_a_longer_horizon_then_nothing():
    assert next_step(64, False, 256, 1600.0, 6400.0) == MORE_MEMBERS
    assert next_step(128, True, 256, 1600.0, 6400.0) == LONGER_HORIZON
    assert next_step(256, False, 256, 1600.0, 6400.0) == LONGER_HORIZON  # no room for more members
    assert next_step(128, True, 256, 6400.0, 6400.0) == GIVE_UP
    # read at a shorter horizon than its members ran to: only more members help
    assert next_step(128, True, 256, 1600.0, 6400.0, shorter=True) == MORE_MEMBERS
    assert next_step(256, True, 256, 1600.0, 6400.0, shorter=True) == GIVE_UP


def _reader(onset):
    def read(event, horizon, members):
        b = bounds(horizon)
        if members > len(onset):
            return None
        return settled_rate(first_matrix(onset[:members], b), np.full(members, horizon), b)
    return read


def test_a_case_whose_hazard_rises_for_an_hour_is_read_after_it():
    levels = (400.0, 800.0, 1600.0, 3200.0, 6400.0)
    # 0.1 per hour at the start rising to 1 per hour at 2400 s: a late half from 800 s reads the rise
    onset = onset_times(np.random.default_rng(11), 2048, 6400.0, lambda t: np.interp(t, [0.0, 2400.0], [0.1, 1.0]))
    rule = settled_precision(_reader(onset), ("contact",), ("contact",), 0.25, 256, 2048, levels, 2)
    assert rule.done and rule.horizon >= 3200.0, rule
    assert "then" in rule.path and rule.readings["contact"].settled
    got = rule.readings["contact"]
    assert got.ci_low <= 1.0 <= got.ci_high


def test_a_case_that_never_settles_says_so_at_the_longest_horizon():
    levels = (400.0, 800.0, 1600.0)
    onset = onset_times(np.random.default_rng(2), 512, 1600.0, lambda t: t / 100.0)  # still climbing at T
    rule = settled_precision(_reader(onset), ("contact",), ("contact",), 0.25, 128, 512, levels, 2)
    assert rule.done and rule.missed == ("contact",)
    assert rule.reason.startswith("not settled by the longest horizon")
    assert "then 256 members" in rule.path  # more members first


def test_a_case_asks_for_what_it_does_not_hold():
    onset = onset_times(np.random.default_rng(2), 64, 1600.0, lambda t: np.full_like(t, 1.0))
    rule = settled_precision(_reader(onset), ("contact",), ("contact",), 0.25, 64, 256, (400.0, 800.0, 1600.0), 2)
    assert not rule.done and (rule.horizon, rule.members) == (1600.0, 128)


@pytest.mark.parametrize("target", [0.0, 1.0, -0.1, math.nan])
def test_a_relative_target_outside_0_1_is_refused(target):
    with pytest.raises(ValueError, match="relative_half_width"):
        settled_precision(lambda *a: None, ("contact",), ("contact",), target, 64, 256, (1600.0,))
