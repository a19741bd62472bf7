"""Sampling to a precision (pipeline.analysis.review.stopping_rule): the schedule of looks, the
stopping rule's prefix property (its decision never depends on replicates beyond the look), its
replay batch by batch, and the coverage of the interval reported at the stop."""

import math

import numpy as np
import pytest
from scipy import stats

from pipeline.analysis.review.stopping_rule import (
    _first_look_meeting,
    precision_looks,
    precision_stop,
    stopping_rule_coverage,
)


# --------------------------------------------------------------------------------------------
# precision_looks / precision_stop / stopping_rule_coverage
# --------------------------------------------------------------------------------------------


def wilson_half_width(successes, trials, confidence=0.95):
    ci = stats.binomtest(successes, trials).proportion_ci(confidence_level=confidence, method="wilson")
    return (ci.high - ci.low) / 2


def test_precision_looks():
    assert precision_looks(100, 300) == (100, 200, 300)
    assert precision_looks(300, 1000) == (300, 600, 900, 1000)
    assert precision_looks(5, 5) == (5,)
    looks = precision_looks(256, 20000)
    assert looks[:3] == (256, 512, 768) and looks[-2:] == (19968, 20000) and len(looks) == 79


@pytest.mark.parametrize("batch, max_replicates", [(0, 10), (10, 9), (2.5, 10), (-1, 10)])
def test_precision_looks_refuses_a_bad_schedule(batch, max_replicates):
    with pytest.raises(ValueError):
        precision_looks(batch, max_replicates)


@pytest.mark.parametrize("p", [0.005, 0.02, 0.1, 0.3, 0.5])
def test_coverage_of_the_interval_at_the_stop(p):
    # 4000 sequential studies per p (binomial standard error of the coverage ~0.0035)
    coverage, mean_n = stopping_rule_coverage(p, half_width=0.02, batch=256, max_replicates=20000, studies=4000,
                                              seed=1, confidence=0.95)
    print(f"stopping-rule coverage p={p}: {coverage:.4f}, mean stopping n {mean_n:.0f}")
    assert coverage >= 0.94
    assert mean_n >= 256
    if p >= 0.1:   # away from 0 the Wilson half-width is about z sqrt(p (1 - p) / n)
        normal_n = stats.norm.ppf(0.975) ** 2 * p * (1 - p) / 0.02**2
        assert abs(mean_n - normal_n) <= 2 * 256


def test_the_simulated_rule_is_the_rule_of_precision_stop_replayed_batch_by_batch():
    p, target, batch, max_replicates = 0.1, 0.03, 64, 2000
    looks = precision_looks(batch, max_replicates)
    rng = np.random.default_rng(21)
    sequences = (rng.random((40, max_replicates)) < p).astype(float)
    successes_at_looks = np.cumsum(sequences, axis=1)[:, np.asarray(looks) - 1].astype(int)
    simulated = np.asarray(looks)[_first_look_meeting(successes_at_looks, looks, target, 0.95)]
    for sequence, expected in zip(sequences, simulated):
        simulated_so_far = batch   # the caller's loop: simulate, ask, simulate what it asks for
        while not (decision := precision_stop({"e": sequence[:simulated_so_far]}, target, batch,
                                               max_replicates)).decided:
            assert decision.replicates_needed > simulated_so_far
            simulated_so_far = decision.replicates_needed
        assert decision.replicates_needed == expected


def test_stops_at_the_first_look_meeting_the_target_for_every_event():
    rng = np.random.default_rng(2)
    outcomes = {"rare": (rng.random(5000) < 0.01).astype(float), "common": (rng.random(5000) < 0.4).astype(float)}
    decision = precision_stop(outcomes, half_width=0.03, batch=200, max_replicates=5000)
    assert decision.decided and decision.reason == "half-width met" and decision.missed == ()
    n = decision.replicates_needed
    assert n == 200 * decision.look
    for event, values in outcomes.items():
        assert decision.half_widths[event] == pytest.approx(wilson_half_width(int(values[:n].sum()), n))
        assert decision.half_widths[event] <= 0.03
    earlier = n - 200
    assert wilson_half_width(int(outcomes["common"][:earlier].sum()), earlier) > 0.03


def test_the_decision_is_deterministic_and_leaves_its_input_alone():
    rng = np.random.default_rng(3)
    outcomes = {"a": (rng.random(3000) < 0.2).astype(float)}
    copy = outcomes["a"].copy()
    first = precision_stop(outcomes, 0.025, 128, 3000)
    assert precision_stop(outcomes, 0.025, 128, 3000) == first
    np.testing.assert_array_equal(outcomes["a"], copy)


def test_more_data_after_a_decided_look_changes_nothing():
    rng = np.random.default_rng(4)
    values = (rng.random(4000) < 0.15).astype(float)
    decision = precision_stop({"a": values}, 0.03, 100, 4000)
    assert decision.decided
    exactly_enough = precision_stop({"a": values[:decision.replicates_needed]}, 0.03, 100, 4000)
    assert exactly_enough == decision
    for seed in range(3):   # anything at all beyond the stop: all events, all non-events, NaN
        tail = np.random.default_rng(seed).choice([0.0, 1.0, np.nan], size=3000)
        longer = np.concatenate([values[:decision.replicates_needed], tail])
        assert precision_stop({"a": longer}, 0.03, 100, 4000) == decision


def test_undecided_while_the_next_look_is_not_simulated_yet():
    short = precision_stop({"a": np.zeros(100)}, 0.02, 256, 20000)
    assert not short.decided and short.replicates_needed == 256 and short.look == 1 and short.half_widths == {}
    # at 256 a 50 % event is far from 0.02, so the run waits for 512
    half = np.tile([0.0, 1.0], 150)
    waiting = precision_stop({"a": half}, 0.02, 256, 20000)
    assert not waiting.decided and waiting.replicates_needed == 512 and waiting.look == 2
    assert waiting.half_widths["a"] == pytest.approx(wilson_half_width(128, 256))


def test_the_maximum_ends_the_run_and_names_the_events_that_missed():
    rng = np.random.default_rng(6)
    outcomes = {"never": np.zeros(1000), "coin": (rng.random(1000) < 0.5).astype(float)}
    decision = precision_stop(outcomes, 0.02, 300, 1000)
    assert decision.decided and decision.replicates_needed == 1000 and decision.look == 4
    assert decision.reason == "maximum reached (missed: coin)" and decision.missed == ("coin",)
    assert decision.half_widths["coin"] > 0.02 >= decision.half_widths["never"]


def test_nan_is_not_a_trial_and_an_event_without_trials_never_meets_the_target():
    values = np.zeros(600)
    values[::2] = np.nan   # 300 trials in 600 replicates
    decision = precision_stop({"a": values}, 0.01, 600, 600)
    assert decision.half_widths["a"] == pytest.approx(wilson_half_width(0, 300))
    never = precision_stop({"a": np.full(600, np.nan)}, 0.2, 200, 600)
    assert never.reason == "maximum reached (missed: a)" and math.isnan(never.half_widths["a"])


@pytest.mark.parametrize("outcomes, half_width, batch, max_replicates, message", [
    ({"a": np.zeros(10)}, 0.0, 5, 10, "half_width"),
    ({"a": np.zeros(10)}, 0.5, 5, 10, "half_width"),
    ({"a": np.zeros(10)}, 0.1, 0, 10, "batch"),
    ({"a": np.zeros(10)}, 0.1, 20, 10, "max_replicates"),
    ({"a": np.array([0.0, 2.0])}, 0.1, 5, 10, "only 0, 1 or NaN"),
    ({"a": np.zeros(10), "b": np.zeros(9)}, 0.1, 5, 10, "same replicates"),
    ({}, 0.1, 5, 10, "at least one event"),
])
def test_precision_stop_refuses_bad_inputs(outcomes, half_width, batch, max_replicates, message):
    with pytest.raises(ValueError, match=message):
        precision_stop(outcomes, half_width, batch, max_replicates)
