"""The sequential rpm-limit search: it finds a known logistic boundary and covers it, handles
steps, all-safe/all-unsafe windows, a flat P at the target and NaN outcomes, honours the replay
contract (more data, dict order, requests on the look schedule) and refuses bad inputs."""

import math

import numpy as np
import pytest

from pipeline.analysis.envelope.search import (
    BASIS_ESTIMATE,
    BASIS_INTERVAL,
    BASIS_NO_TRIALS,
    EVALUATED_COLUMNS,
    look_schedule,
    search_boundary,
)
from tests.helpers import rpm_lattice

TARGET = 0.1
BATCH = 256
MAX_REPLICATES = 4096
LATTICE = rpm_lattice(30.0, 70.0, 1.0)

# constructed P(rpm) = 1 / (1 + exp(-(rpm - CENTRE) / SCALE)); it equals TARGET at R_STAR
CENTRE, SCALE = 46.0, 0.8
R_STAR = CENTRE + SCALE * math.log(TARGET / (1.0 - TARGET))  # ~44.24 rev/min

REPETITIONS = 200
MIN_COVERAGE = 0.93  # empirical floor for the nominal 95 % per-point intervals
MAX_ITERATIONS = 1000  # a search of 41 points x 16 looks needs far fewer calls


def logistic(rpm):
    return 1.0 / (1.0 + math.exp(-(rpm - CENTRE) / SCALE))


def drive(probability, rng, lattice=LATTICE, nan_every=0, **kwargs):
    """Run the search to the end against a Bernoulli oracle; returns (result, all outcomes, the
    requests in order). ``nan_every > 0`` makes every such replicate a non-trial (NaN)."""
    kwargs = {"target": TARGET, "batch": BATCH, "max_replicates": MAX_REPLICATES, **kwargs}
    outcomes: dict[float, np.ndarray] = {}
    asked = []
    for _ in range(MAX_ITERATIONS):
        result = search_boundary(lattice, outcomes, **kwargs)
        if result.done:
            return result, outcomes, asked
        for speed, total in sorted(result.requests.items()):
            asked.append((speed, total))
            have = outcomes.get(speed, np.empty(0))
            start = have.size
            new = (rng.random(total - start) < probability(speed)).astype(np.float64)
            if nan_every:
                new[(np.arange(start, total) % nan_every) == nan_every - 1] = np.nan
            outcomes[speed] = np.concatenate([have, new])
    raise AssertionError("the search did not finish")


def step(threshold):
    return lambda rpm: 1.0 if rpm > threshold else 0.0


# ---------------------------------------------------------------- (a) the known logistic boundary

def test_logistic_boundary_found_and_covered():
    limits, covered, spent = [], 0, []
    for rep in range(REPETITIONS):
        result, _, _ = drive(logistic, np.random.default_rng([2024, rep]))
        assert result.done and result.requests == {}
        assert result.rpm_limit == math.floor(R_STAR) or abs(result.rpm_limit - R_STAR) <= 1.0
        assert result.rpm_low < result.rpm_high  # bisection keeps safe points below unsafe ones
        limits.append(result.rpm_limit)
        covered += result.rpm_low <= R_STAR <= result.rpm_high
        spent.append(result.realizations)
    coverage = covered / REPETITIONS
    mean_spent = float(np.mean(spent))
    full_grid = LATTICE.size * MAX_REPLICATES  # every point at max_replicates
    one_batch_grid = LATTICE.size * BATCH  # every point at a single batch
    print(f"\ncoverage {coverage:.3f}, rpm_limit == {math.floor(R_STAR)} in "
          f"{np.mean(np.array(limits) == math.floor(R_STAR)):.3f}, mean realizations {mean_spent:.0f} "
          f"(min {min(spent)}, max {max(spent)}) vs {full_grid} full grid, {one_batch_grid} one batch per point")
    assert coverage >= MIN_COVERAGE
    assert mean_spent < one_batch_grid / 2  # far below even a single batch at every point


def test_logistic_single_run_is_deterministic_and_reads_as_a_table():
    first, _, asked1 = drive(logistic, np.random.default_rng(7))
    second, _, asked2 = drive(logistic, np.random.default_rng(7))
    assert repr(first) == repr(second) and asked1 == asked2
    table = first.table()
    assert list(table.columns) == EVALUATED_COLUMNS and len(table) == len(first.evaluated)
    assert table["replicates"].sum() == first.realizations
    np.testing.assert_allclose(table["p_hat"], table["successes"] / table["trials"])


LOOK_REPETITIONS = 1000  # single-point searches: ~1 s, the error rates to about +-0.01


def test_repeated_looks_inflate_errors_unless_adjusted():
    """At P exactly = target the nominal one-sided error of one look is 2.5 %; testing at all 16
    looks multiplies it, and the Bonferroni adjustment brings it back under that level."""
    lattice = np.array([0.0, 1.0])
    rates = {}
    for adjust in (False, True):
        wrong = {"safe": 0, "unsafe": 0}
        for rep in range(LOOK_REPETITIONS):
            draws = (np.random.default_rng([3, rep]).random(MAX_REPLICATES) < TARGET) * 1.0
            result = search_boundary(lattice, {0.0: draws, 1.0: np.ones(MAX_REPLICATES)}, TARGET,
                                     BATCH, MAX_REPLICATES, adjust_for_looks=adjust)
            point = result.evaluated[0]
            if point.basis == BASIS_INTERVAL:
                wrong[point.classification] += 1
        rates[adjust] = {k: v / LOOK_REPETITIONS for k, v in wrong.items()}
    print(f"\nconfident calls at P = target, plain: {rates[False]}, adjusted: {rates[True]}")
    assert rates[False]["unsafe"] > 0.05 and rates[False]["safe"] > 0.05  # the caveat is real
    assert rates[True]["unsafe"] <= 0.035 and rates[True]["safe"] <= 0.035


def test_adjusted_search_still_finds_the_logistic_boundary():
    spent = []
    for rep in range(50):
        result, _, _ = drive(logistic, np.random.default_rng([2025, rep]), adjust_for_looks=True)
        assert result.look_confidence == pytest.approx(1.0 - 0.05 / len(result.looks))
        assert result.rpm_low <= R_STAR <= result.rpm_high
        spent.append(result.realizations)
    print(f"\nadjusted mean realizations {np.mean(spent):.0f}")
    assert np.mean(spent) < LATTICE.size * BATCH / 2


# ---------------------------------------------------------------- (b) special shapes

def test_step_function_is_found_in_log2_probes():
    result, _, _ = drive(step(47.5), np.random.default_rng(1))
    assert (result.rpm_limit, result.rpm_low, result.rpm_high) == (47.0, 47.0, 48.0)
    # 0 and 1 are decided at the first look; lowest, highest, then bisection of 40 gaps
    assert len(result.evaluated) <= 2 + math.ceil(math.log2(LATTICE.size - 1))
    assert all(p.replicates == BATCH and p.basis == BASIS_INTERVAL for p in result.evaluated)
    assert result.realizations == BATCH * len(result.evaluated)
    assert result.note == ""


def test_the_bracket_walks_to_confident_speeds_around_an_undecided_limit():
    """Outcomes with a share just under the target at 44 and 45 rpm (0.098, spread evenly: no
    look decides them), none below and all above: the bisection ends on 45 by its estimate, and the
    bracket walks down to the first speed decided by its interval (43) and up to 46, instead of
    leaving rpm_low at the window's bottom (30)."""
    def outcomes_at(rpm, n):
        if rpm < 44:
            return np.zeros(n)
        if rpm > 45:
            return np.ones(n)
        k = np.arange(n)  # a share of 0.098 <= target spread evenly: no look decides it
        return (np.floor((k + 1) * 0.098) > np.floor(k * 0.098)).astype(np.float64)

    outcomes = {}
    for _ in range(MAX_ITERATIONS):
        result = search_boundary(LATTICE, outcomes, target=TARGET, batch=BATCH, max_replicates=MAX_REPLICATES)
        if result.done:
            break
        outcomes.update({rpm: outcomes_at(rpm, n) for rpm, n in result.requests.items()})
    assert result.done and result.rpm_limit == 45.0
    assert (result.rpm_low, result.rpm_high) == (43.0, 46.0)
    basis = {p.rpm: p.basis for p in result.evaluated}
    assert basis[45.0] == BASIS_ESTIMATE and basis[44.0] == BASIS_ESTIMATE
    assert basis[43.0] == BASIS_INTERVAL and basis[46.0] == BASIS_INTERVAL


def test_all_safe_window_gives_its_top():
    result, _, _ = drive(lambda rpm: 0.0, np.random.default_rng(2))
    assert result.rpm_limit == 70.0 and result.rpm_low == 70.0 and math.isnan(result.rpm_high)
    assert [p.rpm for p in result.evaluated] == [30.0, 70.0]
    assert "may lie above" in result.note and "rpm_high is NaN" in result.note


def test_all_unsafe_window_gives_nan():
    result, _, _ = drive(lambda rpm: 1.0, np.random.default_rng(3))
    assert math.isnan(result.rpm_limit) and math.isnan(result.rpm_low) and result.rpm_high == 30.0
    assert [p.rpm for p in result.evaluated] == [30.0]
    assert "no safe speed" in result.note


@pytest.mark.parametrize("one_at, expect_limit", [(9, 70.0), (0, math.nan)])
def test_flat_probability_at_target_is_undecided_at_max(one_at, expect_limit):
    # exactly one outcome in ten is 1: the interval always straddles the target; the phase of
    # the 1 decides whether p_hat at 4096 is 409/4096 <= 0.1 (safe) or 410/4096 > 0.1 (unsafe)
    pattern = (np.arange(MAX_REPLICATES) % 10 == one_at).astype(np.float64)
    outcomes = {float(s): pattern for s in LATTICE}
    result = search_boundary(LATTICE, outcomes, TARGET, BATCH, MAX_REPLICATES)
    assert result.done
    assert all(p.basis == BASIS_ESTIMATE and p.replicates == MAX_REPLICATES for p in result.evaluated)
    assert "undecided at max_replicates=4096" in result.note
    assert math.isnan(result.rpm_low) and math.isnan(result.rpm_high)
    if math.isnan(expect_limit):
        assert math.isnan(result.rpm_limit) and len(result.evaluated) == 1
    else:
        assert result.rpm_limit == expect_limit and len(result.evaluated) == 2


def test_nan_outcomes_are_dropped_not_counted():
    plain, _, _ = drive(step(47.5), np.random.default_rng(4))
    holed, outcomes, _ = drive(step(47.5), np.random.default_rng(4), nan_every=4)
    assert holed.rpm_limit == plain.rpm_limit == 47.0
    for point in holed.evaluated:
        assert point.replicates == BATCH and point.trials == BATCH - BATCH // 4
        assert point.successes == (point.trials if point.rpm > 47.5 else 0)
    # a point whose outcomes are all NaN is never a trial: undecided to the end, then unsafe
    result = search_boundary(LATTICE, {30.0: np.full(MAX_REPLICATES, np.nan)}, TARGET, BATCH, MAX_REPLICATES)
    assert result.done and math.isnan(result.rpm_limit)
    assert result.evaluated[0].basis == BASIS_NO_TRIALS and "no valid trial" in result.note


# ---------------------------------------------------------------- (c) the replay contract

def test_more_outcomes_than_requested_change_nothing():
    rng = np.random.default_rng(5)
    result, outcomes, _ = drive(logistic, rng)
    extra = {s: np.concatenate([v, rng.integers(0, 2, 3 * MAX_REPLICATES).astype(np.float64)])
             for s, v in outcomes.items()}
    extra[float(LATTICE[1])] = np.ones(MAX_REPLICATES)  # a point the search never probed
    assert repr(search_boundary(LATTICE, extra, TARGET, BATCH, MAX_REPLICATES)) == repr(result)


def test_decisions_mid_search_do_not_change_with_later_data():
    rng = np.random.default_rng(6)
    outcomes: dict[float, np.ndarray] = {}
    seen = []
    while True:
        result = search_boundary(LATTICE, outcomes, TARGET, BATCH, MAX_REPLICATES)
        seen.append(result.evaluated)
        if result.done:
            break
        (speed, total), = result.requests.items()
        have = outcomes.get(speed, np.empty(0))
        assert total > have.size  # never asks for what it already has
        outcomes[speed] = np.concatenate([have, (rng.random(total - have.size) < logistic(speed)) * 1.0])
    for earlier, later in zip(seen, seen[1:]):
        assert repr(later[:len(earlier)]) == repr(earlier)  # decided points stay as they were


def test_dict_order_does_not_matter():
    result, outcomes, _ = drive(logistic, np.random.default_rng(8))
    keys = list(outcomes)
    for seed in range(3):
        order = np.random.default_rng(seed).permutation(len(keys))
        shuffled = {keys[i]: outcomes[keys[i]] for i in order}
        assert repr(search_boundary(LATTICE, shuffled, TARGET, BATCH, MAX_REPLICATES)) == repr(result)


def test_requests_are_looks_of_the_schedule():
    looks = look_schedule(100, 1050)
    assert looks == (100, 200, 300, 400, 500, 600, 700, 800, 900, 1000, 1050)
    result, _, asked = drive(logistic, np.random.default_rng(9), batch=100, max_replicates=1050)
    assert asked and all(total in looks for _, total in asked)
    assert all(p.replicates in looks for p in result.evaluated)
    assert result.looks == looks


# ---------------------------------------------------------------- the lattice

def test_lattice_values_are_exact():
    assert LATTICE.dtype == np.float64 and LATTICE.size == 41
    assert LATTICE[0] == 30.0 and LATTICE[-1] == 70.0 and np.all(np.diff(LATTICE) == 1.0)
    fine = rpm_lattice(40.0, 41.0, 0.1)
    assert fine.size == 11 and fine[3] == 40.3 and fine[-1] == 41.0


@pytest.mark.parametrize("low, high, resolution, message", [
    (30.0, 70.0, 0.0, "greater than 0"),
    (30.0, 70.0, -1.0, "greater than 0"),
    (70.0, 30.0, 1.0, "must be smaller than high"),
    (30.0, 30.0, 1.0, "must be smaller than high"),
    (30.0, math.inf, 1.0, "finite"),
    (math.nan, 70.0, 1.0, "finite"),
    (30.0, 70.0, 0.7, "whole number"),
])
def test_lattice_refuses_bad_windows(low, high, resolution, message):
    with pytest.raises(ValueError, match=message):  # pydantic's ValidationError is a ValueError
        rpm_lattice(low, high, resolution)


# ---------------------------------------------------------------- (d) bad inputs

@pytest.mark.parametrize("outcomes, kwargs, message", [
    ({30.5: np.zeros(BATCH)}, {}, "not on the lattice"),
    ({30.000000001: np.zeros(BATCH)}, {}, "not on the lattice"),
    ({}, {"target": 0.0}, "target must lie in"),
    ({}, {"target": 1.0}, "target must lie in"),
    ({}, {"target": 1.5}, "target must lie in"),
    ({}, {"batch": 0}, "batch must be >= 1"),
    ({}, {"batch": 2.5}, "batch must be an integer"),
    ({}, {"max_replicates": 100}, "max_replicates must be >= batch"),
    ({}, {"confidence": 1.0}, "confidence must lie in"),
    ({30.0: np.array([0.0, 1.0, 2.0])}, {}, "must be 0, 1 or NaN"),
    ({30.0: np.array([0.0, 0.5])}, {}, "must be 0, 1 or NaN"),
    ({30.0: np.array([0.0, np.inf])}, {}, "must be 0, 1 or NaN"),
    ({30.0: np.zeros((2, 2))}, {}, "must be 1-D"),
    ({"30": np.zeros(2)}, {}, "not a speed"),
])
def test_bad_inputs_are_refused(outcomes, kwargs, message):
    kwargs = {"target": TARGET, "batch": BATCH, "max_replicates": MAX_REPLICATES, **kwargs}
    with pytest.raises(ValueError, match=message):
        search_boundary(LATTICE, outcomes, **kwargs)


@pytest.mark.parametrize("lattice, message", [
    ([30.0], "at least 2"),
    ([30.0, 30.0, 31.0], "strictly increasing"),
    ([30.0, math.nan], "finite"),
])
def test_bad_lattices_are_refused(lattice, message):
    with pytest.raises(ValueError, match=message):
        search_boundary(lattice, {}, TARGET, BATCH, MAX_REPLICATES)


# ---------------------------------------------------------------- (d) the first-depth check

def band(low, high):
    """A constructed curve with one unsafe band of critical speed: P = 1 in [low, high], else 0."""
    return lambda rpm: 1.0 if low <= rpm <= high else 0.0


def test_the_first_depth_check_refuses_to_bisect_a_band_of_critical_speed():
    """P = 1 at 40-42 rpm and 0 elsewhere: the plain bisection sees 30 (safe) and 70 (safe) and
    calls the whole window safe; the checked one looks at every speed once, finds 40 rpm
    confidently unsafe below 43 confidently safe (the first such pair), and gives no limit."""
    plain, _, _ = drive(band(40.0, 42.0), np.random.default_rng(11))
    assert plain.rpm_limit == 70.0, "the unchecked bisection misses the band (why the check exists)"
    checked, outcomes, asked = drive(band(40.0, 42.0), np.random.default_rng(11), check_first_depth=True)
    assert checked.done and math.isnan(checked.rpm_limit)
    assert math.isnan(checked.rpm_low) and math.isnan(checked.rpm_high)
    assert checked.note.startswith("not monotone at first depth: 40 rev/min is confidently unsafe")
    assert "below 43 rev/min, confidently safe" in checked.note and "method: curve" in checked.note
    assert sorted(p.rpm for p in checked.evaluated) == list(LATTICE)
    assert all(p.replicates == BATCH for p in checked.evaluated)
    assert checked.realizations == BATCH * LATTICE.size
    assert asked == [(float(s), BATCH) for s in LATTICE], "one request of the first look at every speed"


def test_a_monotone_curve_passes_the_check_and_bisects_to_the_same_limit():
    """On the logistic (monotone) the checked search reaches the plain search's limit from the
    same outcomes, and holds every lattice speed at least at its first look."""
    plain, outcomes, _ = drive(logistic, np.random.default_rng(12))
    checked, more, _ = drive(logistic, np.random.default_rng(12), check_first_depth=True)
    assert "checked at first depth" in checked.note
    assert sorted(p.rpm for p in checked.evaluated) == list(LATTICE)
    # the same limit from the same dice: replay the plain search on the checked run's outcomes
    replay = search_boundary(LATTICE, more, TARGET, BATCH, MAX_REPLICATES)
    assert replay.done and checked.rpm_limit == replay.rpm_limit
    assert abs(checked.rpm_limit - R_STAR) <= 2.0
    probed = {p.rpm for p in replay.evaluated}
    only_first = [p for p in checked.evaluated if p.rpm not in probed]
    assert all(p.replicates == BATCH for p in only_first)
    assert checked.realizations == replay.realizations + BATCH * len(only_first)
    # the bracket may only tighten: a first-depth point decided by its interval is a valid claim
    assert checked.rpm_low >= replay.rpm_low and checked.rpm_high <= replay.rpm_high


def test_the_check_does_not_flag_noise_at_the_first_look():
    """A flat P just under the target everywhere: no look is confident, so nothing is flagged."""
    result, _, _ = drive(lambda rpm: 0.09, np.random.default_rng(13), check_first_depth=True, max_replicates=512)
    assert not result.note.startswith("not monotone")
