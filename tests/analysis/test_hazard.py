"""Rates per hour after a burn-in (pipeline.analysis.rates.hazard): the Garwood interval against
tabulated values and by the simulated coverage of censored first events after a burn-in, the
hazard table against a brute-force count, the level and power of the stationarity tests (first
events, and over-dispersed per-member counts), the automatic burn-in on a constructed transient,
the rate-ratio interval's coverage and its verdict, and bad inputs refused."""

import math

import numpy as np
import pytest
from scipy import stats

from pipeline.analysis.rates.hazard import (
    SECONDS_PER_HOUR,
    HazardTable,
    auto_burn_in,
    count_trend_p_value,
    exposure_probability,
    first_event_after,
    hazard_trend_p_value,
    poisson_rate_interval,
    rate_ratio_interval,
    segment_hazard,
)
from pipeline.analysis.intervals import verdict

HOUR = SECONDS_PER_HOUR


def rate_verdict(low, high):
    """What a rate ratio's interval says: the one verdict rule, against a ratio of 1."""
    return verdict(low, high, null=1.0)


def recurrent_first_times(rng, n_members, bounds, hazard, hazard_max):
    """(n_members, K) time of the first event in each sub-window of independent Poisson processes
    of intensity ``hazard(t)`` (per second) on [0, T], NaN where none, drawn by thinning a
    homogeneous process of intensity ``hazard_max`` >= hazard(t)."""
    n_windows = bounds.size - 1
    counts = rng.poisson(hazard_max * bounds[-1], size=n_members)
    member = np.repeat(np.arange(n_members), counts)
    times = rng.uniform(0.0, bounds[-1], size=member.size)
    keep = rng.uniform(size=times.size) * hazard_max < hazard(times)
    member, times = member[keep], times[keep]
    window = np.minimum(np.searchsorted(bounds, times, side="right") - 1, n_windows - 1)
    first = np.full(n_members * n_windows, np.inf)
    np.minimum.at(first, member * n_windows + window, times)
    first = first.reshape(n_members, n_windows)
    first[np.isinf(first)] = np.nan
    return first


def constant(rate):
    return lambda t: np.full_like(t, rate)


def hazard_p_value(segment_first, bounds, end_time, start):
    table = segment_hazard(segment_first, bounds, end_time, start)
    return hazard_trend_p_value(table.events, table.exposure)


def omnibus_only_p_value(table):
    """The G test alone (no trend test), as a reference for the trend test's gain in power."""
    kept = table.exposure > 0
    events, exposure = table.events[kept].astype(float), table.exposure[kept]
    expected = events.sum() * exposure / exposure.sum()
    return stats.power_divergence(events, expected, lambda_="log-likelihood").pvalue


# --------------------------------------------------------------------------------------------
# The rate and its interval
# --------------------------------------------------------------------------------------------


def test_garwood_interval_matches_tabulated_values():
    # no event: the upper limit solves exp(-mu) = 0.025, mu = -ln 0.025 = 3.689
    low, high = poisson_rate_interval(0, 2.0)
    assert low == 0.0
    assert high == pytest.approx(-math.log(0.025) / 2.0, rel=1e-9)
    # 90 %: exp(-mu) = 0.05, mu = 2.996
    assert poisson_rate_interval(0, 1.0, 0.90)[1] == pytest.approx(-math.log(0.05), rel=1e-9)
    # five events, 95 %: the tabulated exact limits of a Poisson mean, 1.6235 and 11.6683
    low, high = poisson_rate_interval(5, 1.0)
    assert low == pytest.approx(1.6235, abs=5e-4)
    assert high == pytest.approx(11.6683, abs=5e-4)
    # a rate per unit exposure: twice the exposure halves both limits
    assert poisson_rate_interval(5, 2.0) == pytest.approx((low / 2.0, high / 2.0))
    # an integer-valued float is a count
    assert poisson_rate_interval(5.0, 1.0) == pytest.approx((low, high))


@pytest.mark.parametrize("rate_per_hour, n_members, least_mean_events, most_mean_events, most_coverage", [
    (8.0, 60, 30, 200, 0.975),   # tens of events per replication: near nominal, not much wider
    (0.3, 20, 1, 10, 1.0),       # a few events: Garwood's conservatism shows, coverage well above
])
def test_rate_interval_covers_a_known_hazard_after_a_burn_in(rate_per_hour, n_members, least_mean_events,
                                                             most_mean_events, most_coverage):
    # recurrent events at a constant hazard over a one-hour run in six sub-windows, the burn-in
    # at the second boundary (20 min), members failing at exponential times (mean two runs) and
    # censored there; the first event after the burn-in then has the same constant hazard
    hazard, replications = rate_per_hour / HOUR, 2000
    bounds = np.linspace(0.0, HOUR, 7)
    covered, events = 0, []
    for replication in range(replications):
        rng = np.random.default_rng([11, replication])
        first = recurrent_first_times(rng, n_members, bounds, constant(hazard), hazard)
        end_time = np.minimum(HOUR, rng.exponential(2.0 * HOUR, size=n_members))
        first[first > end_time[:, None]] = np.nan  # the kernel records nothing after a failure
        table = segment_hazard(first, bounds, end_time, 2)
        _, low, high = table.rate_per_hour()
        covered += low <= rate_per_hour <= high
        events.append(table.total_events)
    coverage = covered / replications
    assert least_mean_events <= np.mean(events) <= most_mean_events
    assert 0.94 <= coverage <= most_coverage


def test_rate_per_hour_is_events_over_hours_and_nan_without_exposure():
    table = HazardTable(bounds=np.array([0.0, 1800.0, 3600.0]), events=np.array([3, 1]),
                        exposure=np.array([3600.0, 3600.0]), members=4)
    rate, low, high = table.rate_per_hour()
    assert rate == pytest.approx(2.0)                   # 4 events in 2 member-hours
    assert (low, high) == pytest.approx(poisson_rate_interval(4, 2.0))
    empty = HazardTable(bounds=np.array([0.0, 1.0]), events=np.array([0]), exposure=np.array([0.0]), members=0)
    assert all(math.isnan(v) for v in empty.rate_per_hour())


# --------------------------------------------------------------------------------------------
# The hazard table
# --------------------------------------------------------------------------------------------


def test_first_event_after_takes_the_earliest_from_the_start_on():
    first = np.array([[1.0, np.nan, 25.0],
                      [np.nan, 12.0, 21.0],
                      [np.nan, np.nan, np.nan]])
    np.testing.assert_array_equal(first_event_after(first, 0), [1.0, 12.0, np.nan])
    np.testing.assert_array_equal(first_event_after(first, 1), [25.0, 12.0, np.nan])
    np.testing.assert_array_equal(first_event_after(first, 2), [25.0, 21.0, np.nan])


def test_segment_hazard_hand_worked_example():
    # bounds 0, 10, 20, 30 s, burn-in at 10 s: sub-windows [10, 20) and [20, 30]
    nan = np.nan
    first = np.array([
        [nan, 15.0, nan],    # A: event at 15, observed to 30: 5 s at risk, event in the first
        [nan, nan, nan],     # B: no event, fails at 25: 10 + 5 s at risk
        [nan, nan, 25.0],    # C: event at its failure time 25: still an event; 10 + 5 s
        [5.0, nan, nan],     # D: fails at 8 s, before the burn-in: not at risk at all
        [nan, nan, 30.0],    # E: event at T = 30: counts in the last sub-window; 10 + 10 s
        [5.0, nan, 22.0],    # F: an event before the burn-in, the first after it at 22; 10 + 2 s
    ])
    end_time = np.array([30.0, 25.0, 25.0, 8.0, 30.0, 30.0])
    table = segment_hazard(first, [0.0, 10.0, 20.0, 30.0], end_time, 1)
    np.testing.assert_array_equal(table.bounds, [10.0, 20.0, 30.0])
    np.testing.assert_array_equal(table.events, [1, 3])
    np.testing.assert_allclose(table.exposure, [45.0, 22.0])
    assert table.members == 5
    assert table.total_events == 4 and table.total_exposure == pytest.approx(67.0)


def brute_force_table(first, bounds, end_time, start):
    """Events and exposure after bounds[start], one member and one sub-window at a time."""
    n_windows = bounds.size - 1
    events = np.zeros(n_windows - start, dtype=int)
    exposure = np.zeros(n_windows - start)
    members = 0
    for i in range(first.shape[0]):
        if end_time[i] <= bounds[start]:
            continue
        members += 1
        later = [t for t in first[i, start:] if not math.isnan(t)]
        t1 = min(later) if later else math.inf
        stop = min(t1, end_time[i])
        for j in range(start, n_windows):
            exposure[j - start] += max(0.0, min(bounds[j + 1], stop) - max(bounds[j], bounds[start]))
            holds = bounds[j] <= t1 < bounds[j + 1] or (j == n_windows - 1 and t1 == bounds[-1])
            if holds and t1 <= end_time[i]:
                events[j - start] += 1
    return events, exposure, members


def test_segment_hazard_matches_a_brute_force_count():
    rng = np.random.default_rng(2024)
    bounds = np.cumsum(np.r_[0.0, rng.uniform(50.0, 150.0, size=7)])   # unequal sub-windows
    first = recurrent_first_times(rng, 300, bounds, constant(1.0 / 400.0), 1.0 / 400.0)
    carried = rng.uniform(size=first.shape) < 0.05                     # a state carried over a boundary:
    first[carried] = np.broadcast_to(bounds[:-1], first.shape)[carried]  # first at the sub-window's start
    first[:5, -1] = bounds[-1]                                          # events at T exactly
    end_time = np.where(rng.uniform(size=300) < 0.4, rng.uniform(0.0, bounds[-1], size=300), bounds[-1])
    # members failing exactly at an event's time (the event still counts), and nothing recorded
    # after a failure
    tied = np.flatnonzero(~np.isnan(first[:, 3]))[:10]
    end_time[tied] = first[tied, 3]
    first[first > end_time[:, None]] = np.nan
    for start in range(bounds.size - 1):
        table = segment_hazard(first, bounds, end_time, start)
        events, exposure, members = brute_force_table(first, bounds, end_time, start)
        np.testing.assert_array_equal(table.events, events)
        np.testing.assert_allclose(table.exposure, exposure, rtol=1e-12, atol=1e-9)
        assert table.members == members
        # every member with an event after the start (none recorded after a failure) counts once
        after = first_event_after(first, start)
        assert table.total_events == int(np.sum(~np.isnan(after) & (end_time > bounds[start])))


def test_segment_hazard_refuses_a_time_outside_its_sub_window():
    first = np.array([[5.0, 15.0], [12.0, np.nan]])     # 12 s is not in [0, 10]
    with pytest.raises(ValueError, match=r"segment_first\[1, 0\]"):
        segment_hazard(first, [0.0, 10.0, 20.0], [20.0, 20.0], 0)


# --------------------------------------------------------------------------------------------
# Is the hazard constant after the burn-in?
# --------------------------------------------------------------------------------------------


def test_hazard_trend_test_keeps_its_level_under_a_constant_hazard():
    bounds = np.linspace(0.0, HOUR, 9)
    hazard, n_members, seeds = 2.0 / HOUR, 100, 1000     # about 86 first events per run
    rejected = [hazard_p_value(recurrent_first_times(np.random.default_rng([21, seed]), n_members, bounds,
                                                     constant(hazard), hazard),
                               bounds, np.full(n_members, HOUR), 0) < 0.05
                for seed in range(seeds)]
    assert 0.01 <= np.mean(rejected) <= 0.08


def test_hazard_trend_test_flags_a_slow_transient():
    # hazard rising as lam (1 - exp(-t / tau)), tau a third of the run: no sub-window is flat
    bounds = np.linspace(0.0, HOUR, 9)
    lam, tau = 4.0 / HOUR, HOUR / 3.0

    def rising(t):
        return lam * (1.0 - np.exp(-t / tau))

    flagged = [hazard_p_value(recurrent_first_times(np.random.default_rng([22, seed]), 100, bounds, rising, lam),
                              bounds, np.full(100, HOUR), 0) < 0.05
               for seed in range(200)]
    assert np.mean(flagged) >= 0.90
    # with fewer members the trend test adds power that the omnibus test alone lacks
    combined, omnibus = [], []
    for seed in range(300):
        first = recurrent_first_times(np.random.default_rng([23, seed]), 40, bounds, rising, lam)
        table = segment_hazard(first, bounds, np.full(40, HOUR), 0)
        combined.append(hazard_trend_p_value(table.events, table.exposure) < 0.05)
        omnibus.append(omnibus_only_p_value(table) < 0.05)
    assert np.mean(combined) >= np.mean(omnibus) + 0.05


def test_hazard_trend_p_value_edge_cases():
    assert hazard_trend_p_value([0, 0, 0], [1.0, 2.0, 3.0]) == 1.0          # no event
    assert hazard_trend_p_value([4, 0, 0], [1.0, 0.0, 0.0]) == 1.0          # one sub-window with exposure
    # proportional counts: no evidence at all against a constant rate
    assert hazard_trend_p_value([10, 20, 30], [1.0, 2.0, 3.0]) == pytest.approx(1.0)
    # every event in the last sub-window: the trend's maximum is at infinity, still a p-value
    p = hazard_trend_p_value([0, 0, 0, 40], [10.0, 10.0, 10.0, 10.0])
    assert 0.0 <= p < 1e-10
    # a zero-exposure sub-window in the middle is dropped, not counted as a rate of 0
    assert hazard_trend_p_value([10, 0, 10], [1.0, 0.0, 1.0]) == pytest.approx(1.0)


# --------------------------------------------------------------------------------------------
# The same question for over-dispersed per-member counts
# --------------------------------------------------------------------------------------------


def overdispersed_counts(rng, n_members, n_windows, width, mean_rate, growth=0.0):
    """Impact counts (n_members, n_windows): a member-level random rate (gamma, CV 0.7) and bursts
    (a gamma factor per member and sub-window, CV 0.7: negative-binomial counts), the mean rate
    growing by ``growth`` (a fraction) from the first to the last sub-window."""
    member_rate = rng.gamma(2.0, mean_rate / 2.0, size=(n_members, 1))
    burst = rng.gamma(2.0, 0.5, size=(n_members, n_windows))
    growing = 1.0 + growth * np.arange(n_windows) / (n_windows - 1)
    return rng.poisson(member_rate * burst * growing * width)


def test_count_trend_keeps_its_level_where_a_poisson_test_does_not():
    width, n_members, n_windows, seeds = 600.0, 40, 6, 600     # ~30 impacts per member and sub-window
    replicate, naive = [], []
    for seed in range(seeds):
        counts = overdispersed_counts(np.random.default_rng([31, seed]), n_members, n_windows, width, 0.05)
        replicate.append(count_trend_p_value(counts / width) < 0.05)
        naive.append(hazard_trend_p_value(counts.sum(axis=0), np.full(n_windows, n_members * width)) < 0.05)
    assert np.mean(replicate) <= 0.08
    assert np.mean(naive) >= 0.5
    assert np.mean(naive) >= 5 * np.mean(replicate)


def test_count_trend_detects_a_growing_impact_rate():
    flagged = [count_trend_p_value(overdispersed_counts(np.random.default_rng([32, seed]), 40, 6, 600.0, 0.05,
                                                        growth=1.0) / 600.0) < 0.05
               for seed in range(200)]
    assert np.mean(flagged) >= 0.90


def test_count_trend_degenerate_inputs():
    assert count_trend_p_value(np.zeros((20, 5))) == 1.0
    # each member constant over time, members different: a singular covariance, equal means
    levels = np.random.default_rng(3).gamma(2.0, 1.0, size=(20, 1))
    assert count_trend_p_value(levels * np.ones((1, 5))) == 1.0
    # one sub-window all zeros in every member beside varying ones: still a p-value in [0, 1]
    values = np.random.default_rng(4).gamma(2.0, 1.0, size=(30, 5))
    values[:, 0] = 0.0
    values[:, 1] = 0.0
    p = count_trend_p_value(values)
    assert 0.0 <= p <= 1.0
    # every member alike and growing: the means differ with no sampling variability at all
    assert count_trend_p_value(np.tile(np.arange(5.0), (10, 1))) == 0.0


def test_count_trend_drops_failed_members_and_works_with_few_members():
    rng = np.random.default_rng(5)
    values = rng.gamma(2.0, 1.0, size=(30, 4))
    with_failed = np.vstack([values, [[1.0, np.nan, 2.0, 3.0]], [[np.nan] * 4]])
    assert count_trend_p_value(with_failed) == count_trend_p_value(values)
    # fewer members than sub-windows: no omnibus test, the trend test alone still sees a strong trend
    few = np.arange(8.0) * 10.0 + rng.normal(0.0, 1.0, size=(4, 8))
    assert count_trend_p_value(few) < 0.01


# --------------------------------------------------------------------------------------------
# The burn-in
# --------------------------------------------------------------------------------------------


def test_auto_burn_in_finds_the_end_of_a_transient():
    # two-hour runs in twelve 10-min sub-windows; the hazard is 4 lam0 until t_c = 40 min (the
    # fourth boundary), lam0 = 0.5 per hour after it
    bounds = np.linspace(0.0, 2.0 * HOUR, 13)
    t_c, lam0, n_members = bounds[4], 0.5 / HOUR, 400

    def stepping_down(t):
        return np.where(t < t_c, 4.0 * lam0, lam0)

    found = []
    for seed in range(100):
        first = recurrent_first_times(np.random.default_rng([41, seed]), n_members, bounds, stepping_down, 4 * lam0)
        end_time = np.full(n_members, bounds[-1])
        found.append(auto_burn_in(lambda k, first=first, end_time=end_time: hazard_p_value(first, bounds, end_time, k), 12))
    found = np.array([-1 if k is None else k for k in found])
    assert np.mean(found >= 3) >= 0.9          # at t_c or at most one sub-window before it
    assert np.mean(found <= 6) >= 0.9          # and not far after it
    assert np.median(found) == 4


def test_auto_burn_in_takes_the_first_passing_start_and_looks_no_further():
    p_values = [0.001, 0.01, 0.2, 0.01, 0.9, 0.9, 0.9, 0.9]
    asked = []

    def p_value_at(k):
        asked.append(k)
        return p_values[k]

    assert auto_burn_in(p_value_at, 8) == 2
    assert asked == [0, 1, 2]
    asked.clear()
    # with only four sub-windows required after it, k = 4 is the last start tried
    assert auto_burn_in(lambda k: asked.append(k) or (0.5 if k >= 5 else 0.0), 8) is None
    assert asked == [0, 1, 2, 3, 4]
    assert auto_burn_in(lambda k: math.nan, 6) is None          # an unknown p-value does not pass
    assert auto_burn_in(lambda k: 0.04 if k < 2 else 0.06, 6, min_segments=2, alpha=0.05) == 2


# --------------------------------------------------------------------------------------------
# From a rate to a probability, and two rates compared
# --------------------------------------------------------------------------------------------


def test_exposure_probability():
    assert exposure_probability(8.0, 0.1) == pytest.approx(1.0 - math.exp(-0.8), rel=1e-14)
    assert exposure_probability(0.0, 5.0) == 0.0
    # a rare event: expm1 keeps the digits that 1 - exp would lose
    assert exposure_probability(1e-12, 2.0) == pytest.approx(2e-12, rel=1e-10)
    probabilities = exposure_probability(np.array([0.5, 1.0, 2.0]), np.array([[1.0], [2.0]]))
    assert probabilities.shape == (2, 3)
    np.testing.assert_allclose(probabilities, 1.0 - np.exp(-np.array([[0.5, 1.0, 2.0], [1.0, 2.0, 4.0]])))
    assert math.isnan(exposure_probability(math.nan, 1.0))


@pytest.mark.parametrize("rate_a, rate_b, exposure_a, exposure_b", [
    (3.0, 2.0, 10.0, 15.0),     # about 30 events each
    (0.3, 0.2, 10.0, 15.0),     # about 3 each
])
def test_rate_ratio_interval_covers_for_independent_counts(rate_a, rate_b, exposure_a, exposure_b):
    rng = np.random.default_rng(51)
    ratio, covered, replications = rate_a / rate_b, 0, 2000
    for events_a, events_b in zip(rng.poisson(rate_a * exposure_a, replications),
                                  rng.poisson(rate_b * exposure_b, replications)):
        _, low, high = rate_ratio_interval(events_a, exposure_a, events_b, exposure_b)
        covered += low <= ratio <= high
    assert covered / replications >= 0.94


def test_equal_rates_are_mostly_indistinguishable():
    rng = np.random.default_rng(52)
    verdicts = [rate_verdict(*rate_ratio_interval(a, 20.0, b, 20.0)[1:])
                for a, b in zip(rng.poisson(40.0, 2000), rng.poisson(40.0, 2000))]
    assert verdicts.count("indistinguishable") / len(verdicts) >= 0.94
    # and a threefold rate is seen as riskier
    assert rate_verdict(*rate_ratio_interval(90, 10.0, 30, 10.0)[1:]) == "riskier"
    assert rate_verdict(*rate_ratio_interval(30, 10.0, 90, 10.0)[1:]) == "safer"


def test_rate_ratio_edge_cases_and_verdicts():
    ratio, low, high = rate_ratio_interval(0, 1.0, 0, 1.0)
    assert math.isnan(ratio) and (low, high) == (0.0, math.inf)
    assert rate_verdict(low, high) == "indistinguishable"
    ratio, low, high = rate_ratio_interval(0, 1.0, 5, 1.0)
    assert ratio == 0.0 and low == 0.0 and 0.0 < high < math.inf
    ratio, low, high = rate_ratio_interval(5, 1.0, 0, 1.0)
    assert ratio == math.inf and high == math.inf and 0.0 < low < math.inf
    # the ratio is of rates: equal counts over twice the exposure halve it
    ratio, low, high = rate_ratio_interval(10, 2.0, 10, 1.0)
    assert ratio == pytest.approx(0.5) and low < 0.5 < high
    assert rate_verdict(0.2, 0.9) == "safer"
    assert rate_verdict(1.1, 3.0) == "riskier"
    assert rate_verdict(0.5, 1.0) == "indistinguishable"
    assert rate_verdict(math.nan, 2.0) == "unknown"


# --------------------------------------------------------------------------------------------
# Bad inputs
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("call, name", [
    (lambda: poisson_rate_interval(3, 0.0), "exposure"),
    (lambda: poisson_rate_interval(3, -1.0), "exposure"),
    (lambda: poisson_rate_interval(3, math.nan), "exposure"),
    (lambda: poisson_rate_interval(3, math.inf), "exposure"),
    (lambda: poisson_rate_interval(3, "2.0"), "exposure"),
    (lambda: poisson_rate_interval(-1, 1.0), "events"),
    (lambda: poisson_rate_interval(2.5, 1.0), "events"),
    (lambda: poisson_rate_interval(3, 1.0, 1.5), "confidence"),
    (lambda: poisson_rate_interval(3, 1.0, math.nan), "confidence"),
    (lambda: exposure_probability(1.0, 0.0), "exposure"),
    (lambda: exposure_probability(1.0, math.nan), "exposure"),
    (lambda: exposure_probability(1.0, "ten"), "exposure"),
    (lambda: exposure_probability(1.0, np.array([1.0, -2.0])), "exposure"),
    (lambda: exposure_probability(-1.0, 1.0), "rate_per_hour"),
    (lambda: rate_ratio_interval(3, 0.0, 2, 1.0), "exposure_a"),
    (lambda: rate_ratio_interval(3, 1.0, 2, "x"), "exposure_b"),
    (lambda: rate_ratio_interval(3, 1.0, 2, 1.0, confidence=1.5), "confidence"),
    (lambda: auto_burn_in(lambda k: 1.0, 3), "sub_windows"),
    (lambda: auto_burn_in(lambda k: 1.0, 8, min_segments=1), "min_segments"),
    (lambda: segment_hazard(np.zeros((2, 2)), [0.0, 1.0, 2.0], [2.0, 2.0], 2), "start"),
    (lambda: hazard_trend_p_value([1, 2], [1.0, -1.0]), "exposure"),
    (lambda: count_trend_p_value(np.ones((1, 4))), "per_member"),
])
def test_bad_inputs_are_refused_naming_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


def test_too_few_sub_windows_says_how_many_are_needed():
    with pytest.raises(ValueError, match=r"sub_windows = 3 .* at least 4"):
        auto_burn_in(lambda k: 1.0, 3)
