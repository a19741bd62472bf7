"""Sampling a case's onset rates until they are known to +-X % (``settled_precision``): on
constructed onset times of known hazard, the rule stops at the first look where the exact Poisson
interval of the late half (computed here from scipy's chi-square quantiles and a count of its own,
independently of the project's code) is narrow enough, asks for the same members when replayed on
more, stops where every member touches before the late half, runs to the maximum where no onset
happens, and the option is refused in one line where it makes no sense. (The settle path is in
tests/analysis/test_settled.py.)"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.stats import chi2

from benchmarks.rate_power import first_matrix
from pipeline.analysis.review.stopping_rule import precision_looks
from pipeline.analysis.rates.precision import relative_half_width, settled_precision
from pipeline.analysis.rates.settled import settled_rate
from pipeline.study.schema import Precision

HORIZON = 1600.0  # s, the members' horizon; the rate is read over [800, 1600] s
HORIZONS = (HORIZON,)
HAZARD = 10.0 / 3600.0  # onsets per s (10 per hour)


def _onsets(n: int, hazard: float = HAZARD, seed: int = 5) -> np.ndarray:
    onsets = np.random.default_rng(seed).exponential(1.0 / hazard, n)
    return np.where(onsets < HORIZON, onsets, np.nan)


def _reader(onsets: np.ndarray):
    def read(event, horizon, members):
        if members > len(onsets):
            return None
        bounds = np.arange(0.0, horizon + 50.0, 100.0)
        return settled_rate(first_matrix(onsets[:members], bounds), np.full(members, horizon), bounds)
    return read


def _late_interval(onsets: np.ndarray, confidence: float = 0.95) -> tuple[float, float, float]:
    """Garwood's interval of the onsets in [800, 1600] s among the members free at 800 s, per hour."""
    free = ~(onsets < 800.0)
    late = onsets[free]
    events = int(np.isfinite(late).sum())
    hours = float((np.where(np.isfinite(late), late, HORIZON) - 800.0).sum()) / 3600.0
    a = 1.0 - confidence
    low = chi2.ppf(a / 2, 2 * events) / (2 * hours) if events else 0.0
    high = chi2.ppf(1 - a / 2, 2 * events + 2) / (2 * hours)
    return events / hours, low, high


def test_it_stops_at_the_first_look_whose_exact_interval_is_narrow_enough():
    onsets = _onsets(4096)
    target, batch, maximum = 0.2, 64, 4096
    decision = settled_precision(_reader(onsets), ("contact",), ("contact",), target, batch, maximum, HORIZONS)
    assert decision.done and decision.reason == "relative half-width met"
    for n in precision_looks(batch, maximum):  # the first look meeting it, by brute force
        rate, low, high = _late_interval(onsets[:n])
        if (high - low) / (2 * rate) <= target:
            break
    assert decision.members == n
    got = decision.readings["contact"]
    assert (got.rate_per_hour, got.ci_low, got.ci_high) == pytest.approx(_late_interval(onsets[:n]), rel=1e-9)


def test_a_replay_on_more_members_gives_the_same_stop():
    onsets = _onsets(4096)
    first = settled_precision(_reader(onsets), ("contact",), ("contact",), 0.2, 64, 4096, HORIZONS)
    held = settled_precision(_reader(onsets[:first.members]), ("contact",), ("contact",), 0.2, 64, 4096, HORIZONS)
    assert (held.members, held.horizon, held.reason) == (first.members, first.horizon, first.reason)


def test_it_waits_for_the_next_look():
    decision = settled_precision(_reader(_onsets(100)), ("contact",), ("contact",), 0.05, 64, 4096, HORIZONS)
    assert not decision.done and decision.members == 128 and "waiting" in decision.reason


def test_onsets_before_the_late_half_stop_at_once():
    onsets = np.full(128, 10.0)  # every member touches at 10 s
    decision = settled_precision(_reader(onsets), ("contact",), ("contact",), 0.2, 64, 4096, HORIZONS)
    assert decision.done and decision.members == 64 and "before the burn-in" in decision.reason


def test_no_onset_at_all_runs_to_the_maximum_and_says_it_missed():
    decision = settled_precision(_reader(_onsets(512, hazard=1e-12)), ("contact",), ("contact",), 0.2, 64, 512,
                                 HORIZONS)
    assert decision.done and decision.members == 512
    assert decision.reason == "maximum reached (missed: contact)" and decision.missed == ("contact",)
    assert math.isinf(decision.half_widths["contact"])


@pytest.mark.parametrize("rate, low, high, expected", [
    (10.0, 8.0, 12.0, 0.2), (0.0, 0.0, 3.7, math.inf), (math.nan, math.nan, math.nan, math.inf)])
def test_relative_half_width(rate, low, high, expected):
    assert relative_half_width(rate, low, high) == expected


@pytest.mark.parametrize("target", [0.0, 1.0, -0.1])
def test_a_target_outside_zero_one_is_refused(target):
    with pytest.raises(ValueError, match="relative_half_width must lie in"):
        settled_precision(_reader(_onsets(10)), ("contact",), ("contact",), target, 8, 64, HORIZONS)


@pytest.mark.parametrize("options, needle", [
    (dict(max_replicates=64, batch=32), "give half_width"),
    (dict(relative_half_width=1.5, max_replicates=64, batch=32), "relative_half_width"),
    (dict(relative_half_width=0.2, rate_events=["impacts"], max_replicates=64, batch=32), "rate_events"),
    (dict(relative_half_width="0.2", max_replicates=64, batch=32), "relative_half_width"),
])
def test_the_schema_refuses_a_rate_precision_that_makes_no_sense(options, needle):
    with pytest.raises(ValidationError) as error:
        Precision(**options)
    assert needle in str(error.value)


def test_the_schema_takes_a_rate_target_alone_or_beside_a_probability_target():
    assert Precision(relative_half_width=0.2, max_replicates=64, batch=32).half_width is None
    both = Precision(half_width=0.05, relative_half_width=0.2, max_replicates=64, batch=32)
    assert both.rate_events == ("contact",)
