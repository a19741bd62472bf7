"""The onset-rate procedure's power, measured on constructed hazards (``benchmarks/rate_power.py``
draws the onsets and calls the analyze stage's :func:`onset_rate`), not assumed.

What these protect: on a constant hazard the procedure keeps its false alarm (reading "not
stationary") near its 5 % and its interval covers the rate; on a hazard still rising for ten
minutes (the 44 rpm shape: 1.4 to 4.6 per hour over 20-620 s) a rate must either read "not
stationary" or cover the rate it settles at, in at least 95 of 100 seeds. At 120 s it cannot:
the ramp passes the test and the interval misses the late rate, which is why the design review
runs 600 s. At 600 s it can because an automatic burn-in ends by T / 3 (MIN_STATIONARY_SHARE;
without that rule 70 of 100 seeds missed): the last test fails if the rule is weakened.
"""

import pytest

from benchmarks.rate_power import ONSETS, outcomes, settle_outcomes

SEEDS = 100
#: Most outcomes out of 100 seeds that a 5 % rate gives with probability 99 %:
#: P(Binomial(100, 0.05) >= 11) = 1.1 %.
AT_MOST_OF_5_PERCENT = 10


def caught_or_covered(counts: dict[str, int]) -> bool:
    """The requirement: not stationary, or an interval holding the late rate, in >= 95 of 100."""
    return counts["not_stationary"] + counts["covers"] >= 95


@pytest.mark.parametrize("t_end, members", [(120.0, 512), (1200.0, 2048)])
def test_a_constant_hazard_keeps_its_false_alarm_and_its_coverage(t_end, members):
    counts = outcomes("constant", t_end, 12, members, SEEDS)
    assert counts["not_stationary"] <= AT_MOST_OF_5_PERCENT, counts
    # the interval's misses: nominally 5 %; the burn-in chosen from the same data adds a few
    # (measured 0-10 of 100 over the horizons and sizes of benchmarks/rate_power.py)
    assert counts["misses"] <= AT_MOST_OF_5_PERCENT, counts


def test_a_120_s_horizon_cannot_see_a_hazard_rising_for_ten_minutes():
    # the requirement refuses the procedure at today's design-review horizon: the ramp passes the
    # stationarity test and the interval sits below the late rate (measured: 98 of 100 miss)
    counts = outcomes("rising", 120.0, 12, 512, SEEDS)
    assert not caught_or_covered(counts), counts
    assert counts["misses"] >= 90, counts


def test_a_hazard_rising_for_ten_minutes_reads_not_stationary_or_covers_the_late_rate():
    # at the design review's horizon of 600 s the stationary part must cover the last two thirds
    # of the run (MIN_STATIONARY_SHARE): the ramp, still rising at T, reads "not stationary"
    assert caught_or_covered(outcomes("rising", 600.0, 12, 2048, SEEDS))


# ---- the settled rule of the rate members, on the ramps of an edge ------------------------------

#: The share of seeds the settled rule's interval must cover the settled rate in, per ramp.
COVERS_AT_LEAST = 90


@pytest.mark.parametrize("hazard", ["rising to 800 s", "falling to 250 s", "constant"])
@pytest.mark.parametrize("onsets", ONSETS)
def test_the_settled_rule_covers_the_rate_a_ramp_settles_at(hazard, onsets):
    counts = settle_outcomes(hazard, onsets, SEEDS)
    assert counts["covers"] >= COVERS_AT_LEAST, counts
    if hazard == "constant":  # the first check's false alarm stays at its 5 %
        assert counts["alarms"] <= 5, counts


def test_the_automatic_burn_in_misses_the_ramp_the_settled_rule_covers():
    # the refused case: the full runs' rule at 600 s, on the same members, misses the rising ramp
    counts = settle_outcomes("rising to 800 s", 50, SEEDS)
    assert counts["auto_misses"] >= 50 and counts["covers"] >= COVERS_AT_LEAST, counts
