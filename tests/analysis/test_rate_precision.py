"""Sampling until a rate per hour is known to +-X %: on constructed onset times of known
hazard, the rule stops at the first look where the exact Poisson interval (computed here from
scipy's chi-square quantiles, independently of the project's code) is narrow enough, stops early
where more members cannot help, runs to the maximum where no onset happens, and the option is
refused in one line where it makes no sense."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from pydantic import ValidationError
from scipy.stats import chi2

from pipeline.analysis.review.paired import precision_looks
from pipeline.analysis.rates.precision import rate_precision_stop, relative_half_width
from pipeline.study.schema import Precision

HORIZON = 100.0  # s, every member's end
HAZARD = 0.01  # onsets per s (36 per hour)


def _members(n: int, hazard: float = HAZARD, seed: int = 5) -> pd.DataFrame:
    onsets = np.random.default_rng(seed).exponential(1.0 / hazard, n)
    return pd.DataFrame({"onset": np.where(onsets < HORIZON, onsets, np.nan)})


def _exact_interval(events: int, seconds: float, confidence: float = 0.95) -> tuple[float, float, float]:
    """Garwood's interval for a Poisson rate, per hour."""
    a = 1.0 - confidence
    low = chi2.ppf(a / 2, 2 * events) / 2 if events else 0.0
    high = chi2.ppf(1 - a / 2, 2 * events + 2) / 2
    hours = seconds / 3600.0
    return events / hours, low / hours, high / hours


def _rate_of(stationary=True, before=False):
    def rate_of(prefix: pd.DataFrame, event: str) -> dict:
        onset = prefix["onset"].to_numpy()
        events = int(np.isfinite(onset).sum())
        seconds = float(np.where(np.isfinite(onset), onset, HORIZON).sum())
        rate, low, high = _exact_interval(events, seconds)
        return {"rate_per_hour": rate, "ci_low": low, "ci_high": high, "stationary": stationary,
                "all_before_burn_in": before}
    return rate_of


def test_it_stops_at_the_first_look_whose_exact_interval_is_narrow_enough():
    members = _members(4096)
    target, batch, maximum = 0.2, 64, 4096
    decision = rate_precision_stop(members, _rate_of(), ["contact"], target, batch, maximum)
    assert decision.decided and decision.reason == "relative half-width met"
    # the first look meeting it, found here by brute force over the looks
    for n in precision_looks(batch, maximum):
        rate, low, high = _exact_interval(*_events_and_seconds(members.iloc[:n]))
        if (high - low) / (2 * rate) <= target:
            break
    assert decision.replicates_needed == n
    # +-20 % needs about (1.96 / 0.2)^2 = 96 onsets; 36 per hour over at most 100 s each
    events, _ = _events_and_seconds(members.iloc[:n])
    assert 90 <= events <= 130
    assert decision.half_widths["contact"] <= target


def _events_and_seconds(prefix):
    onset = prefix["onset"].to_numpy()
    return int(np.isfinite(onset).sum()), float(np.where(np.isfinite(onset), onset, HORIZON).sum())


def test_a_replay_on_more_members_gives_the_same_stop():
    members = _members(4096)
    first = rate_precision_stop(members.iloc[:1000], _rate_of(), ["contact"], 0.2, 64, 4096)
    again = rate_precision_stop(members, _rate_of(), ["contact"], 0.2, 64, 4096)
    assert first.decided and (first.replicates_needed, first.look) == (again.replicates_needed, again.look)


def test_it_waits_for_the_next_look():
    decision = rate_precision_stop(_members(100), _rate_of(), ["contact"], 0.05, 64, 4096)
    assert not decision.decided and decision.replicates_needed == 128


def test_a_rate_that_is_not_stationary_stops_at_once_and_says_what_helps():
    decision = rate_precision_stop(_members(4096), _rate_of(stationary=False), ["contact"], 0.2, 64, 4096)
    assert decision.decided and decision.replicates_needed == 64
    assert "not stationary by t_end" in decision.reason and "longer t_end" in decision.reason


def test_onsets_before_the_burn_in_stop_at_once():
    decision = rate_precision_stop(_members(4096), _rate_of(before=True), ["contact"], 0.2, 64, 4096)
    assert decision.decided and decision.replicates_needed == 64 and "before the burn-in" in decision.reason


def test_no_onset_at_all_runs_to_the_maximum_and_says_it_missed():
    decision = rate_precision_stop(_members(512, hazard=1e-9), _rate_of(), ["contact"], 0.2, 64, 512)
    assert decision.decided and decision.replicates_needed == 512
    assert decision.reason == "maximum reached (missed: contact)" and decision.missed == ("contact",)
    assert math.isinf(decision.half_widths["contact"])


@pytest.mark.parametrize("rate, low, high, expected", [
    (10.0, 8.0, 12.0, 0.2), (0.0, 0.0, 3.7, math.inf), (math.nan, math.nan, math.nan, math.inf)])
def test_relative_half_width(rate, low, high, expected):
    assert relative_half_width(rate, low, high) == expected


@pytest.mark.parametrize("target", [0.0, 1.0, -0.1])
def test_a_target_outside_zero_one_is_refused(target):
    with pytest.raises(ValueError, match="relative_half_width must lie in"):
        rate_precision_stop(_members(10), _rate_of(), ["contact"], target, 8, 64)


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
